"""Speed of the slip detector against the paper-literal pipeline, and accuracy of both.

One run times, on the same 640x480 RGB-D sequence (the built-in sample scene, 300
frames), the paper-literal pipeline (full-frame Farneback, four layers) and several
gripsight flow settings, on one thread and on every core. It prints fps, milliseconds per
frame (flow and the rest), the ratio to the paper-literal run, and, with --dataset, the
accuracy of each setting on that labelled dataset (at the configured threshold and at its
accuracy-optimal threshold), so that a speed-up cannot hide a loss.

    python benchmarks/slip_speed.py [--frames 300] [--dataset DIR] [--workers 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import cv2

import gripsight.slip.detector as detector_module
from gripsight.config import FingerParams, FlowParams, SlipParams
from gripsight.evaluation.execute import find_sequences, run_dataset
from gripsight.evaluation.slip import confusions, optimize_threshold
from gripsight.slip.detector import SlipDetector
from gripsight.sources.synthetic import SyntheticGraspSource, demo_scene, finger_calibration

SETTINGS: dict[str, FlowParams] = {
    "paper-literal (full frame)": FlowParams(crop_to_mask=False),
    "default (farneback, box)": FlowParams(),
    "farneback, box, scale 0.5": FlowParams(scale=0.5),
    "dis ultrafast, box": FlowParams(method="dis", dis_preset="ultrafast"),
    "dis fast, box": FlowParams(method="dis", dis_preset="fast"),
    "dis medium, box": FlowParams(method="dis", dis_preset="medium"),
    "dis medium, box, scale 0.5": FlowParams(method="dis", dis_preset="medium", scale=0.5),
}


def time_detector(frames: list, params: SlipParams) -> tuple[float, float, int]:  # type: ignore[type-arg]
    """Seconds in total and in flow, and slip frames, over ``frames``."""
    flow_seconds = 0.0
    original = detector_module.compute_flow

    def timed_flow(*args, **kwargs):  # type: ignore[no-untyped-def]
        nonlocal flow_seconds
        t0 = time.perf_counter()
        out = original(*args, **kwargs)
        flow_seconds += time.perf_counter() - t0
        return out

    detector_module.compute_flow = timed_flow  # type: ignore[assignment]
    try:
        detector = SlipDetector(params)
        t0 = time.perf_counter()
        slips = sum(detector.update(f).slip for f in frames)
        total = time.perf_counter() - t0
    finally:
        detector_module.compute_flow = original  # type: ignore[assignment]
    return total, flow_seconds, slips


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--dataset", type=Path, help="labelled dataset for the accuracy columns")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()

    scene = dataclasses.replace(demo_scene(), frames=args.frames)
    left, right = finger_calibration(scene)
    base = dataclasses.replace(
        SlipParams(), fingers=FingerParams(left_closure_to_x_px=left, right_closure_to_x_px=right)
    )
    frames = list(SyntheticGraspSource(scene))  # rendered before timing
    cores = cv2.getNumThreads()
    print(f"{args.frames} frames of {scene.width}x{scene.height}, layers {list(base.layers)}")
    header = f"{'setting':<30}{'threads':>8}{'fps':>8}{'ms/frame':>10}{'flow ms':>9}" \
             f"{'other ms':>10}{'x paper':>9}{'slip frames':>13}"
    print(header)
    for threads in (1, cores):
        cv2.setNumThreads(threads)
        baseline = None
        for name, flow in SETTINGS.items():
            total, flow_s, slips = time_detector(frames, dataclasses.replace(base, flow=flow))
            baseline = baseline or total
            n = len(frames)
            print(f"{name:<30}{threads:>8}{n / total:>8.1f}{1000 * total / n:>10.1f}"
                  f"{1000 * flow_s / n:>9.1f}{1000 * (total - flow_s) / n:>10.1f}"
                  f"{baseline / total:>9.2f}{slips:>13}")
    cv2.setNumThreads(cores)

    if args.dataset is None:
        print("\n(no --dataset: accuracy not measured)")
        return
    sequences = find_sequences(args.dataset)
    print(f"\naccuracy on {args.dataset} ({len(sequences)} sequences)")
    print(f"{'setting':<30}{'acc @1px':>10}{'recall @1px':>13}{'best acc':>10}{'at px':>8}"
          f"{'seconds':>9}")
    for name, flow in SETTINGS.items():
        t0 = time.perf_counter()
        results = run_dataset(sequences, dataclasses.replace(SlipParams(), flow=flow),
                              workers=args.workers)
        seconds = time.perf_counter() - t0
        at_default = confusions(results.runs, SlipParams().threshold_px)["overall"]
        threshold, best = optimize_threshold(results.runs, "accuracy")
        print(f"{name:<30}{100 * at_default.accuracy:>9.1f}%{100 * at_default.recall:>12.1f}%"
              f"{100 * best:>9.1f}%{threshold:>8.3f}{seconds:>9.1f}")


if __name__ == "__main__":
    main()
