"""Frames per second of the S1 tactile trackers, each method alone and together.

Frames are decoded before timing: a real GelSight Mini clip at 320x240 (when
``shared/data`` is beside the project, or ``--clip DIR``) and a synthetic pin array at
640x480 (S1's webcam size class). Each setting runs over the same frames with one OpenCV
thread; the ratio is against the ``--paper`` preset (S1 as written: every search from the
reference position, no forward-backward check, no re-detection, no contrast
normalising) running all three methods.

    python benchmarks/tactile_speed.py [--frames 300] [--clip DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import cv2

from gripsight.config import TactileParams, preset_config
from gripsight.frames import Frame
from gripsight.sources import open_source
from gripsight.synthetic.tactile import SyntheticTactileSource, TactileScene
from gripsight.tactile.tracker import TactileTracker

CLIP = (
    Path(__file__).resolve().parents[2]
    / "shared"
    / "data"
    / "tactile"
    / "gelsight"
    / "plastic_cup"
    / "exp_num_1_camera_0"
)


def frames_of(source: object, count: int) -> list[Frame]:
    out: list[Frame] = []
    for frame in source:  # type: ignore[attr-defined]
        out.append(frame)
        if len(out) >= count:
            break
    return out


def fps(frames: list[Frame], params: TactileParams, methods: tuple[str, ...]) -> float:
    tracker = TactileTracker(params, methods=methods)
    start = time.perf_counter()
    for frame in frames:
        tracker.update(frame)
    return len(frames) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--clip", type=Path, default=CLIP)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    sets = {}
    if args.clip.is_dir():
        sets[f"GelSight clip {args.clip.name}, 320x240"] = frames_of(
            open_source(args.clip), args.frames
        )
    scene = TactileScene(frames=args.frames, size_px=(480, 640), pitch_px=32.0, radius_px=6.0)
    sets["synthetic pin array, 640x480"] = frames_of(SyntheticTactileSource(scene), args.frames)
    paper = preset_config("paper").tactile
    default = TactileParams()
    binary = dataclasses.replace(
        default, preprocess=dataclasses.replace(default.preprocess, binary=True)
    )
    settings = [
        ("--paper, lk+blob+brightness", paper, ("lk", "blob", "brightness")),
        ("default, lk+blob+brightness", default, ("lk", "blob", "brightness")),
        ("default, lk", default, ("lk",)),
        ("default, blob", default, ("blob",)),
        ("default, brightness", default, ("brightness",)),
        ("binary, lk+blob+brightness", binary, ("lk", "blob", "brightness")),
    ]
    for name, frames in sets.items():
        print(f"\n{name}: {len(frames)} frames, one OpenCV thread")
        print(f"{'setting':<32}{'fps':>9}{'ms/frame':>10}{'x paper':>9}")
        base = None
        for label, params, methods in settings:
            rate = fps(frames, params, methods)
            base = base or rate
            print(f"{label:<32}{rate:>9.1f}{1000 / rate:>10.2f}{rate / base:>9.2f}")


if __name__ == "__main__":
    main()
