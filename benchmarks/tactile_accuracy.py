"""Shear recovered from synthetic TacTip-like presses and videos, against plain OpenCV.

Each set is written by :class:`~gripsight.synthetic.tactile.TacTipSource`:
several hundred bright pins on a hexagonal array in a circular window (blur, light
falling off to the rim, noise), moved by a known shear of up to 0.45 of the pitch with a
small rotation and press dilation. ``presses``: every frame an independent press at its
own shear (frame 0, without one, the reference); ``video``: a smooth shear over time;
``video-skip``: the same with 60 % of the frames left out. For each tracker the
tracked ``(dx, dy)`` of every frame after the reference is compared with the known
shear: Spearman's rho per axis (scipy.stats.spearmanr) and the mean distance in pixels
and in pitches.

Trackers: gripsight's default (``lk``: ``dx_px`` the mean over the points kept, and
``median_dx_px``), ``--paper`` (S1 as written, its mean), ``blob`` (median), and the
plain OpenCV baseline: ``goodFeaturesToTrack(ref, 300, 0.01, 5)``,
``calcOpticalFlowPyrLK(ref, img, p0, None)`` with OpenCV's defaults, the median
displacement, every frame straight from the reference.

    python benchmarks/tactile_accuracy.py [--seeds 3 4] [--pitches 6 12 24] [--frames 60]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.stats import spearmanr

from gripsight.config import TactileParams, preset_config
from gripsight.frames import Frame
from gripsight.sources import open_source
from gripsight.synthetic.tactile import TacTipScene, TacTipSource
from gripsight.tactile.preprocess import to_grey
from gripsight.tactile.tracker import TactileTracker

GELSIGHT = Path(__file__).resolve().parents[2] / "shared" / "data" / "tactile" / "gelsight"

Shear = NDArray[np.float64]


def baseline(frames: list[Frame]) -> Shear:
    """Plain OpenCV: corners of the reference, pyramidal LK from it, median displacement."""
    ref = to_grey(frames[0].colour)
    p0 = cv2.goodFeaturesToTrack(ref, 300, 0.01, 5)
    out = np.full((len(frames), 2), np.nan)
    for i, frame in enumerate(frames):
        p1, status, _ = cv2.calcOpticalFlowPyrLK(ref, to_grey(frame.colour), p0, None)
        ok = status.reshape(-1) == 1
        if ok.any():
            out[i] = np.median((p1 - p0).reshape(-1, 2)[ok], axis=0)
    return out


def gripsight(
    params: TactileParams, method: str, columns: tuple[str, str]
) -> Callable[[list[Frame]], Shear]:
    def run(frames: list[Frame]) -> Shear:
        tracker = TactileTracker(params, methods=(method,))
        out = np.full((len(frames), 2), np.nan)
        for i, frame in enumerate(frames):
            event = tracker.update(frame)
            x, y = (getattr(event, c) for c in columns)
            if x is not None and y is not None:
                out[i] = (x, y)
        return out

    return run


def trackers() -> dict[str, Callable[[list[Frame]], Shear]]:
    default = TactileParams()
    paper = preset_config("paper").tactile
    return {
        "default lk mean": gripsight(default, "lk", ("lk_dx_px", "lk_dy_px")),
        "default lk median": gripsight(default, "lk", ("lk_median_dx_px", "lk_median_dy_px")),
        "--paper lk mean": gripsight(paper, "lk", ("lk_dx_px", "lk_dy_px")),
        "default blob": gripsight(default, "blob", ("blob_dx_px", "blob_dy_px")),
        "OpenCV baseline": baseline,
    }


def score(estimate: Shear, truth: Shear, pitch: float) -> tuple[float, float, float, float]:
    e, t = estimate[1:], truth[1:]
    ok = np.all(np.isfinite(e), axis=1)
    if ok.sum() < 3:
        return float("nan"), float("nan"), float("nan"), float("nan")
    rho_x = float(spearmanr(e[ok, 0], t[ok, 0]).statistic)
    rho_y = float(spearmanr(e[ok, 1], t[ok, 1]).statistic)
    # a frame without a measurement counts as an error of the whole shear
    error = np.where(ok, np.linalg.norm(e - t, axis=1), np.linalg.norm(t, axis=1))
    return rho_x, rho_y, float(error.mean()), float(error.mean() / pitch)


def sets(seeds: list[int], pitches: list[float], frames: int) -> list[tuple[str, TacTipScene]]:
    out = []
    for pitch in pitches:
        for seed in seeds:
            common = dict(frames=frames, pitch_px=pitch, seed=seed)
            out.append((f"presses p{pitch:g} s{seed}", TacTipScene(mode="presses", **common)))
            out.append((f"video p{pitch:g} s{seed}", TacTipScene(mode="video", **common)))
            out.append(
                (
                    f"video-skip p{pitch:g} s{seed}",
                    TacTipScene(mode="video", skip_probability=0.6, **common),
                )
            )
    return out


def gelsight_fps(limit: int) -> None:
    clips = sorted(p.parent for p in GELSIGHT.glob("*/*/sequence.json"))[:limit]
    if not clips:
        return
    print(f"\nGelSight Mini clips ({len(clips)}, 320x240), frames per second, one OpenCV thread")
    default, paper = TactileParams(), preset_config("paper").tactile
    for label, params, method in (
        ("default lk", default, "lk"),
        ("--paper lk", paper, "lk"),
        ("default blob", default, "blob"),
    ):
        rates = []
        for clip in clips:
            frames = list(open_source(clip))
            tracker = TactileTracker(params, methods=(method,))
            start = time.perf_counter()
            for frame in frames:
                tracker.update(frame)
            rates.append(len(frames) / (time.perf_counter() - start))
        print(f"{label:<16} median {np.median(rates):7.1f} fps (min {min(rates):.1f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[3, 4])
    parser.add_argument("--pitches", type=float, nargs="+", default=[6.0, 12.0, 24.0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--gelsight-clips", type=int, default=8)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    methods = trackers()
    print(f"{'set':<22}{'tracker':<20}{'rho x':>7}{'rho y':>7}{'err px':>8}{'err/pitch':>10}")
    totals: dict[str, list[float]] = {name: [] for name in methods}
    for name, scene in sets(args.seeds, args.pitches, args.frames):
        source = TacTipSource(scene)
        frames = list(source)
        truth = source.motion[:, :2]
        for label, run in methods.items():
            rx, ry, err, rel = score(run(frames), truth, scene.pitch_px)
            totals[label].append(rel)
            print(f"{name:<22}{label:<20}{rx:>7.3f}{ry:>7.3f}{err:>8.3f}{rel:>10.3f}")
    print("\nmean error / pitch over all sets")
    for label, values in totals.items():
        print(f"{label:<20}{np.mean(values):.4f}")
    if args.gelsight_clips > 0:
        gelsight_fps(args.gelsight_clips)


if __name__ == "__main__":
    main()
