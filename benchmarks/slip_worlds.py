"""Slip detection on simulated worlds it was and was not tuned on, and its speed.

The default wrist-camera detector (``slip.method = "reference"``) had its settings chosen
on world A (``gripsight simulate --world A``). This script scores it, at the configured
settings and with nothing re-fitted, on world A (in-sample), on world B (held out:
other looks, another depth-sensor model) and on the preset world (held out, never used for
choosing anything), next to S0's temporal layers (``slip.method = "layers"``, with
gripsight's flow settings), and times both detectors and the paper-literal pipeline on
640x480 wrist frames held in memory, on one core.

    gripsight simulate /tmp/worldA --world A --trials 32 --seed 1 --workers 2
    gripsight simulate /tmp/worldB --world B --trials 32 --seed 2 --workers 2
    gripsight simulate /tmp/preset --world preset --trials 32 --seed 3 --workers 2
    python benchmarks/slip_worlds.py --tune /tmp/worldA --report /tmp/worldB \\
        --preset /tmp/preset --workers 2

``--looked-at`` and ``--report`` take several datasets each (rows named by folder).

No finger calibration is used: each trial of A and B has its own camera pose, and a user's
recordings come without one.

Columns: *acc*, *rec*: sequence-level accuracy and recall (S0's measure; a sequence slips
when a valid frame from the grasp start on fires); *plain*: accuracy on untextured and
transparent objects; *early*: held sequences with a slip frame three or more frames after
the grasp closed (the grasp start: the closure's first plateau); *delay*: median frames
from the labelled onset to the first slip frame.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import cv2
import numpy as np

from gripsight.config import SlipParams, preset_config
from gripsight.evaluation.execute import find_sequences, run_dataset
from gripsight.evaluation.slip import SequenceRun, confusions, predict
from gripsight.slip.detector import SlipDetector
from gripsight.slip.reference import ReferenceSlipDetector
from gripsight.sources.sequence import SequenceSource


def world_of(root: Path, otherwise: str) -> str:
    """The world a ``gripsight simulate`` dataset was drawn from (its first trial's
    ``simulation.json``), or ``otherwise`` where it does not say."""
    found = sorted((root / "wrist").glob("*/simulation.json"))
    try:
        return str(json.loads(found[0].read_text())["simulation"]["world"])
    except (IndexError, OSError, ValueError, KeyError, TypeError):
        return otherwise


def methods() -> dict[str, tuple[SlipParams, float]]:
    """Each detector scored, with its configured threshold."""
    default = SlipParams()
    layers = dataclasses.replace(default, method="layers")
    return {
        "default (reference)": (default, default.reference.threshold_mm),
        "S0 layers (slip.method=layers)": (layers, layers.threshold_px),
    }


def scores(runs: list[SequenceRun], threshold: float) -> dict[str, float | int | None]:
    """The columns of one row."""
    groups = confusions(runs, threshold)
    early = 0
    delays: list[int] = []
    for run in runs:
        fired = np.flatnonzero(np.nan_to_num(np.asarray(run.scores_px), nan=-1.0) > threshold)
        if not run.label_slip and (fired >= run.grasp_start_frame + 3).any():
            early += 1
        if run.label_slip and run.onset_frame is not None:
            _, first = predict(run, threshold)
            after = fired[fired >= run.onset_frame]
            if first is not None and after.size:
                delays.append(int(after[0]) - run.onset_frame)
    held = sum(1 for r in runs if not r.label_slip)
    return {
        "n": len(runs),
        "acc": groups["overall"].accuracy,
        "rec": groups["overall"].recall,
        "plain": groups["untextured"].accuracy,
        "early": early,
        "held": held,
        "delay": float(np.median(delays)) if delays else None,
    }


def accuracy_table(worlds: dict[str, Path], workers: int) -> None:
    print(
        f"{'world':<30}{'method':<32}{'n':>4}{'acc':>8}{'rec':>8}{'plain':>8}"
        f"{'early':>9}{'delay':>7}"
    )
    for world, root in worlds.items():
        sequences = find_sequences(root)
        for name, (params, threshold) in methods().items():
            results = run_dataset(sequences, params, workers=workers)
            s = scores(results.runs, threshold)
            delay = "-" if s["delay"] is None else f"{s['delay']:.0f}"
            print(
                f"{world:<30}{name:<32}{s['n']:>4}{100 * s['acc']:>7.1f}%"
                f"{100 * s['rec']:>7.1f}%{100 * s['plain']:>7.1f}%"
                f"{s['early']:>4} of {s['held']:<2}{delay:>5}"
            )
            for skipped in results.skipped:
                print(f"    skipped {skipped.sequence}: {skipped.reason}")


def speed_table(sequence: Path, paper_frames: int) -> None:
    cv2.setNumThreads(1)
    source = SequenceSource(sequence)
    frames = list(source)
    info = source.info

    def fps(make: object, n: int) -> float:
        detector = make()  # type: ignore[operator]
        start = time.perf_counter()
        for frame in frames[:n]:
            detector.update(frame)
        return n / (time.perf_counter() - start)

    default = fps(
        lambda: ReferenceSlipDetector(SlipParams(), intrinsics=info.intrinsics), len(frames)
    )
    layers = fps(
        lambda: SlipDetector(dataclasses.replace(SlipParams(), method="layers")), len(frames)
    )
    paper = fps(lambda: SlipDetector(preset_config("paper").slip), min(paper_frames, len(frames)))
    print(
        f"\nspeed on {sequence} ({info.width}x{info.height}, {len(frames)} frames in "
        "memory, one OpenCV thread)"
    )
    print(f"{'detector':<34}{'fps':>8}{'ms/frame':>10}{'x paper':>9}")
    for name, value in (
        ("paper-literal (--paper)", paper),
        ("S0 layers (gripsight flow)", layers),
        ("default (reference)", default),
    ):
        print(f"{name:<34}{value:>8.1f}{1000 / value:>10.2f}{value / paper:>9.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tune", type=Path, required=True, help="world A (settings chosen here)")
    parser.add_argument(
        "--report",
        type=Path,
        required=True,
        nargs="+",
        help="world B datasets that played no part in choosing (held out)",
    )
    parser.add_argument(
        "--looked-at",
        type=Path,
        default=[],
        nargs="+",
        help="world B datasets whose failures were studied while the "
        "method was built (reported, but not held out)",
    )
    parser.add_argument("--preset", type=Path, required=True, help="preset world (held out)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--speed-sequence",
        type=Path,
        default=None,
        help="a 640x480 wrist trial to time (default: the first of --report)",
    )
    parser.add_argument(
        "--paper-frames",
        type=int,
        default=30,
        help="frames the slow paper-literal pipeline is timed on",
    )
    parser.add_argument("--skip-accuracy", action="store_true")
    args = parser.parse_args()
    worlds = {f"{world_of(args.tune, 'A')} {args.tune.name} (tuned)": args.tune / "wrist"}
    for root in args.looked_at:
        worlds[f"{world_of(root, 'B')} {root.name} (looked at)"] = root / "wrist"
    for root in args.report:
        worlds[f"{world_of(root, 'B')} {root.name} (held out)"] = root / "wrist"
    preset = world_of(args.preset, "preset")
    worlds[f"{preset} {args.preset.name} (held out)"] = args.preset / "wrist"
    for root in worlds.values():
        if not root.is_dir():
            parser.exit(
                2,
                f"slip_worlds.py: {root}: no such folder (a gripsight simulate "
                "dataset holds wrist/)\n",
            )
    if not args.skip_accuracy:
        accuracy_table(worlds, args.workers)
    sequence = args.speed_sequence or find_sequences(args.report[0] / "wrist")[0][0]
    speed_table(sequence, args.paper_frames)


if __name__ == "__main__":
    main()
