"""Speed of the slip detector against the paper-literal pipeline, and accuracy of both.

One run times, on the same 640x480 RGB-D sequence (the built-in sample scene, 300 frames
by default, rendered before timing), the paper-literal pipeline (``--paper``: full-frame
Farneback, four layers) and gripsight's flow settings, with one OpenCV thread and with
every core. It prints fps, milliseconds per frame in each stage, the ratio to the
paper-literal run and the traced memory peak. With ``--dataset`` it also scores every
setting on that labelled dataset at the configured threshold and, with a second dataset
``--tune``, at thresholds fitted on one set and scored on the other (cross-validated), so
a speed-up cannot hide a loss.

    python benchmarks/slip_speed.py [--frames 300] [--tune DIR] [--dataset DIR] [--workers 2]

    python examples/synthetic_dataset.py /tmp/tune --sequences 32 --size 640x480 --seed 1
    python examples/synthetic_dataset.py /tmp/test --sequences 32 --size 640x480 --seed 2
    python benchmarks/slip_speed.py --tune /tmp/tune --dataset /tmp/test

``--vote-only`` prints only the cost of one layer's vote and direction on a full 640x480
mask, with ``slip.vote_pixels`` sampling and with every pixel.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import tracemalloc
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import gripsight.slip.detector as detector_module
from gripsight.config import FingerParams, FlowParams, SlipParams, load_config, preset_config
from gripsight.evaluation.execute import find_sequences, run_dataset
from gripsight.evaluation.slip import confusions, optimize_threshold
from gripsight.frames import Frame
from gripsight.slip.detector import SlipDetector
from gripsight.slip.voting import sample_pixels, vote_and_direction
from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene, finger_calibration

PAPER = "paper-literal (--paper)"


def settings() -> dict[str, SlipParams]:
    """Every setting timed, by name; the first is the baseline."""
    default = SlipParams()
    farneback = dataclasses.replace(default, flow=FlowParams(method="farneback"),
                                    early_stop=False)

    def flow(**kwargs: Any) -> SlipParams:
        kwargs.setdefault("method", "farneback")
        return dataclasses.replace(farneback, flow=FlowParams(**kwargs))

    return {
        PAPER: preset_config("paper").slip,
        "farneback in the box": farneback,
        "farneback, box, scale 0.5": flow(scale=0.5),
        "dis ultrafast, box": flow(method="dis", dis_preset="ultrafast"),
        "dis ultrafast, box, scale 0.5": flow(method="dis", dis_preset="ultrafast", scale=0.5),
        "dis fast, box": flow(method="dis", dis_preset="fast"),
        "dis medium, box, scale 0.5": flow(method="dis", dis_preset="medium", scale=0.5),
        "default (gripsight)": default,
        "default, early_stop": dataclasses.replace(default, early_stop=True),
    }


#: Settings the accuracy table leaves out: evaluation runs every layer whatever
#: early_stop says, so its accuracy is the default's.
TIMING_ONLY = ("default, early_stop",)


#: Module-level functions of the detector timed as stages, in pipeline order.
STAGES = {
    "grey": "to_grey",
    "object mask": "find_object",
    "resize": "shrink",
    "flow": "compute_flow",
    "vote+direction": "vote_and_direction",
}


@contextmanager
def stage_timers() -> Iterator[dict[str, float]]:
    """Seconds spent in each of :data:`STAGES` (and in masking) while the block runs."""
    spent = dict.fromkeys([*STAGES, "masking"], 0.0)
    originals: list[tuple[Any, str, Any]] = []

    def wrap(owner: Any, attr: str, stage: str) -> None:
        original = getattr(owner, attr)

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                spent[stage] += time.perf_counter() - t0

        originals.append((owner, attr, original))
        setattr(owner, attr, timed)

    for stage, name in STAGES.items():
        wrap(detector_module, name, stage)
    wrap(detector_module._Region, "masked", "masking")
    try:
        yield spent
    finally:
        for owner, attr, original in originals:
            setattr(owner, attr, original)


def time_detector(frames: list[Frame], params: SlipParams) -> tuple[float, dict[str, float], int]:
    """Seconds in total, seconds per stage, and slip frames, over ``frames``."""
    with stage_timers() as spent:
        detector = SlipDetector(params)
        t0 = time.perf_counter()
        slips = sum(detector.update(f).slip for f in frames)
        total = time.perf_counter() - t0
    return total, dict(spent), slips


def traced_peak_mb(frames: list[Frame], params: SlipParams) -> float:
    """Peak of Python-traced allocations (numpy and OpenCV arrays) over the run, in MiB."""
    detector = SlipDetector(params)
    tracemalloc.start()
    try:
        for f in frames:
            detector.update(f)
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def with_fingers(params: SlipParams, fingers: FingerParams) -> SlipParams:
    return dataclasses.replace(params, fingers=fingers)


def timing_table(frames: list[Frame], fingers: FingerParams,
                 chosen: dict[str, SlipParams]) -> None:
    cores = cv2.getNumThreads()
    stage_names = [*STAGES, "masking"]
    head = f"{'setting':<28}{'thr':>4}{'fps':>7}{'ms':>7}" + "".join(
        f"{s[:9]:>10}" for s in stage_names) + f"{'rest':>7}{'x paper':>9}{'slips':>7}"
    print(head)
    for threads in dict.fromkeys((1, cores)):
        cv2.setNumThreads(threads)
        baseline = None
        for name, params in chosen.items():
            total, spent, slips = time_detector(frames, with_fingers(params, fingers))
            baseline = baseline or total
            n = len(frames)
            rest = total - sum(spent.values())
            print(f"{name:<28}{threads:>4}{n / total:>7.1f}{1000 * total / n:>7.1f}"
                  + "".join(f"{1000 * spent[s] / n:>10.2f}" for s in stage_names)
                  + f"{1000 * rest / n:>7.2f}{baseline / total:>9.2f}{slips:>7}")
    cv2.setNumThreads(cores)


def accuracy_table(dataset: Path, tune: Path | None, chosen: dict[str, SlipParams],
                   workers: int) -> None:
    """Sequence-level accuracy of each setting (S0's measure).

    With two datasets A (``--tune``) and B (``--dataset``): the threshold that maximises
    accuracy on A is scored on B and the one fitted on B on A; ``cross-val`` is the mean
    of the two, an estimate that never sees its own test set. ``best`` is the in-sample
    optimum over A and B together.
    """
    test = find_sequences(dataset)
    fit = find_sequences(tune) if tune is not None else []
    print(f"\naccuracy: {dataset} ({len(test)} sequences)"
          + (f" and {tune} ({len(fit)} sequences)" if tune is not None else ""))
    print(f"{'setting':<28}{'thr px':>8}{'acc B':>8}{'prec B':>8}{'rec B':>8}"
          f"{'A->B':>8}{'B->A':>8}{'cross-val':>10}{'best px':>9}{'best':>8}{'seconds':>9}")
    for name, params in chosen.items():
        if name in TIMING_ONLY:
            continue
        t0 = time.perf_counter()
        runs_b = run_dataset(test, params, workers=workers).runs
        runs_a = run_dataset(fit, params, workers=workers).runs if fit else []
        seconds = time.perf_counter() - t0
        at = confusions(runs_b, params.threshold_px)["overall"]
        line = (f"{name:<28}{params.threshold_px:>8.3f}{100 * at.accuracy:>7.1f}%"
                f"{100 * at.precision:>7.1f}%{100 * at.recall:>7.1f}%")
        if runs_a:
            a_px, _ = optimize_threshold(runs_a, "accuracy")
            b_px, _ = optimize_threshold(runs_b, "accuracy")
            a_to_b = confusions(runs_b, a_px)["overall"].accuracy
            b_to_a = confusions(runs_a, b_px)["overall"].accuracy
            line += (f"{100 * a_to_b:>7.1f}%{100 * b_to_a:>7.1f}%"
                     f"{100 * (a_to_b + b_to_a) / 2:>9.1f}%")
        else:
            line += f"{'-':>8}{'-':>8}{'-':>10}"
        best_px, best = optimize_threshold([*runs_a, *runs_b], "accuracy")
        print(line + f"{best_px:>9.3f}{100 * best:>7.1f}%{seconds:>9.1f}", flush=True)


def vote_table(repeats: int = 30) -> None:
    """ms of one layer's gather, vote and direction on a full 640x480 mask."""
    rng = np.random.default_rng(5)
    flow = rng.normal(0.0, 1.0, (480, 640, 2)).astype(np.float32)
    flow[240:] += np.array([0.5, 2.5], np.float32)  # the lower half slips
    every = np.flatnonzero(np.ones((480, 640), bool))
    pairs = flow.reshape(-1).view(np.complex64)
    print(f"vote + direction on a {every.size}-pixel mask, ms per layer "
          f"(median of {repeats})")
    print(f"  {'pixels':>8} {'ms':>7} {'magnitude_px':>13} {'direction_deg':>14}")
    for budget in (SlipParams().vote_pixels, 0):
        index = sample_pixels(every, vote_pixels=budget)
        population = every.size if index.size < every.size else None
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            inside = pairs[index].view(np.float32).reshape(-1, 2)
            vote, direction = vote_and_direction(inside, population=population)
            times.append(time.perf_counter() - start)
        assert direction is not None
        print(f"  {index.size:>8} {1e3 * float(np.median(times)):>7.2f} "
              f"{vote.magnitude_px:>13.3f} {direction.direction_deg:>14.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300,
                        help="frames of the timing sequence (more than 95, its slip onset)")
    parser.add_argument("--dataset", type=Path, help="labelled dataset for the accuracy table")
    parser.add_argument("--tune", type=Path,
                        help="second labelled dataset, for cross-validated thresholds")
    parser.add_argument("--config", type=Path,
                        help="configuration file for the accuracy runs, e.g. the dataset's "
                        "finger calibration (examples/synthetic_dataset.py writes one)")
    parser.add_argument("--no-timing", action="store_true", help="only the accuracy table")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--vote-only", action="store_true",
                        help="only the vote's cost on a full-frame mask, sampled and not")
    parser.add_argument("--only", metavar="NAME", action="append", default=[],
                        help="run only the settings whose name contains NAME (repeatable; "
                        "the paper-literal baseline is always timed, and scored only when "
                        "NAME matches it)")
    args = parser.parse_args()
    vote_table()
    if args.vote_only:
        return
    print()

    chosen = {name: p for name, p in settings().items()
              if name == PAPER or not args.only or any(o in name for o in args.only)}
    if not args.no_timing:
        scene = dataclasses.replace(demo_scene(), frames=args.frames)
        left, right = finger_calibration(scene)
        fingers = FingerParams(left_closure_to_x_px=left, right_closure_to_x_px=right)
        frames = list(SyntheticGraspSource(scene))
        print(f"{len(frames)} frames of {scene.width}x{scene.height}, layers "
              f"{list(SlipParams().layers)}, slip from frame {scene.slip_onset_frame}; "
              f"ms per frame by stage")
        timing_table(frames, fingers, chosen)

        print("\ntraced memory peak of the default detector (MiB)")
        default = with_fingers(SlipParams(), fingers)
        for n in sorted({min(100, len(frames)), len(frames)}):
            print(f"  after {n:>4} frames: {traced_peak_mb(frames[:n], default):.1f}")

    if args.dataset is None:
        print("\n(no --dataset: accuracy not measured)")
        return
    if args.only and not any(o in PAPER for o in args.only):
        chosen.pop(PAPER)
    if args.config is not None:
        base = load_config(args.config).slip
        chosen = {name: dataclasses.replace(p, fingers=base.fingers)
                  for name, p in chosen.items()}
        print(f"\nfinger calibration from {args.config}")
    accuracy_table(args.dataset, args.tune, chosen, args.workers)


if __name__ == "__main__":
    main()
