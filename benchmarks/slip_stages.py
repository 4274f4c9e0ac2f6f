"""Cost of each S0 stage per 640x480 frame, and detector fps, on the built-in sample.

Prints a table: milliseconds per frame for every stage of the default pipeline, then the
frames per second of the whole detector with the default configuration (flow inside the
object's bounding box) against the paper-literal full-frame flow, in the same run.

    python benchmarks/slip_stages.py [--frames 150] [--threads N]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections import defaultdict

import cv2
import numpy as np

from gripsight.config import FingerParams, FlowParams, SlipParams
from gripsight.slip.background import FingerModel, mask_outside_fingers, remove_background
from gripsight.slip.detector import SlipDetector, mask_box
from gripsight.slip.flow import compute_flow, to_grey
from gripsight.slip.masks import clean_mask, ellipse_mask, fit_object_ellipse
from gripsight.slip.voting import flow_direction, vote_slip
from gripsight.sources.synthetic import SyntheticGraspSource, demo_scene, finger_calibration


def mask_pair(
    previous: np.ndarray, current: np.ndarray, m: np.ndarray, box: tuple[int, int, int, int]
) -> tuple[np.ndarray, np.ndarray]:
    x, y, w, h = box
    return (np.where(m, previous[y : y + h, x : x + w], 0).astype(np.uint8),
            np.where(m, current[y : y + h, x : x + w], 0).astype(np.uint8))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--threads", type=int, default=None, help="cv2.setNumThreads")
    args = parser.parse_args()
    if args.threads is not None:
        cv2.setNumThreads(args.threads)

    scene = dataclasses.replace(demo_scene(), frames=args.frames)
    left, right = finger_calibration(scene)
    params = dataclasses.replace(
        SlipParams(), fingers=FingerParams(left_closure_to_x_px=left, right_closure_to_x_px=right)
    )
    frames = list(SyntheticGraspSource(scene))  # rendered up front: not timed
    fingers = FingerModel.from_params(params.fingers)

    cost: dict[str, float] = defaultdict(float)
    greys: list[np.ndarray] = []

    def timed(name: str, fn, *a, **k):  # type: ignore[no-untyped-def]
        t0 = time.perf_counter()
        out = fn(*a, **k)
        cost[name] += time.perf_counter() - t0
        return out

    for frame in frames:
        grey = timed("grey", to_grey, frame.colour)
        near = timed("depth mask", remove_background, frame.depth, params=params.background)
        assert frame.gripper is not None
        x = timed("finger mask", mask_outside_fingers, near,
                  *fingers.positions_px(frame.gripper))
        cleaned = timed("morphology", clean_mask, x, params=params.morphology)
        ellipse = timed("contour + ellipse", fit_object_ellipse, cleaned, params=params.ellipse)
        mask = timed("ellipse mask", ellipse_mask, ellipse, cleaned.shape)
        bx, by, bw, bh = timed("crop box", mask_box, mask, params=params.flow)
        m = mask[by : by + bh, bx : bx + bw]
        for d in params.layers:
            if d > len(greys):
                continue
            prev = greys[-d]
            a = timed("mask frames", mask_pair, prev, grey, m, (bx, by, bw, bh))
            flow = timed("farneback (x4 layers)", compute_flow, a[0], a[1], params=params.flow)
            dx, dy = flow[..., 0][m], flow[..., 1][m]
            mag = timed("magnitude", np.hypot, dx, dy)
            timed("vote", vote_slip, mag, majority=params.majority)
            timed("direction", flow_direction, dx, dy, mag, max_pixels=params.direction_pixels)
        greys.append(grey)
        greys = greys[-max(params.layers):]

    n = len(frames)
    print(f"S0 stages per {scene.width}x{scene.height} frame, {n} frames, "
          f"cv2 threads = {cv2.getNumThreads()}")
    print(f"{'stage':<24}{'ms/frame':>10}")
    for name, seconds in cost.items():
        print(f"{name:<24}{1000 * seconds / n:>10.2f}")
    print(f"{'sum':<24}{1000 * sum(cost.values()) / n:>10.2f}")

    print()
    print(f"{'detector':<34}{'fps':>8}{'ms/frame':>10}{'slip frames':>13}")
    results = {}
    for label, flow in (
        ("paper-literal (full-frame flow)", FlowParams(crop_to_mask=False)),
        ("default (flow in object box)", FlowParams()),
    ):
        p = dataclasses.replace(params, flow=flow)
        detector = SlipDetector(p)
        t0 = time.perf_counter()
        events = [detector.update(f) for f in frames]
        seconds = time.perf_counter() - t0
        results[label] = seconds
        print(f"{label:<34}{n / seconds:>8.1f}{1000 * seconds / n:>10.1f}"
              f"{sum(e.slip for e in events):>13}")
    base, new = results.values()
    print(f"{'speed-up of the default':<34}{base / new:>8.2f}x")


if __name__ == "__main__":
    main()
