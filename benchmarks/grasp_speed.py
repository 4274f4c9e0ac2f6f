"""Milliseconds per 640x480 RGB-D frame of the S2 grasp monitor, against S2's 160 ms.

Frames of the synthetic head-camera scene (held, fingertips resting on the table with
nothing held, and after a drop) are rendered before timing; each is judged ``--repeat``
times with one OpenCV thread and with every core. Also times the monitor with
``full_frame_masks`` (the Lab mask and raw contact points over the whole image, for
pictures) and, per stage, what the monitor spends its time on.

    python benchmarks/grasp_speed.py [--repeat 50] [--sequence DIR ...]

``--sequence`` also times every ``--every``-th frame of recorded head-camera sequences
(e.g. ``gripsight simulate OUT --camera head`` trials), with the gripper colour from
their ``calibration/`` folders and their intrinsics, one OpenCV thread, for each gripper
isolation: the default ``both`` (S2's arm contour, then the colour where it finds no
gripper), ``colour`` alone and S2's ``arm`` alone.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import cv2
import numpy as np

import gripsight.grasp.monitor as monitor_module
from gripsight.config import GraspParams
from gripsight.frames import Frame, Intrinsics
from gripsight.grasp.monitor import assess_grasp
from gripsight.synthetic.head import HeadScene, render_head_view

#: S2 §4: 160 ms per 640x480 image.
PAPER_MS = 160.0

SCENES = {
    "held": (HeadScene(seed=1, grasp_frame=0), 5),
    "on the table, empty": (HeadScene(seed=2, grasp_frame=None, rest_on_table=True), 5),
    "after a drop": (HeadScene(seed=3, grasp_frame=0, drop_frame=3), 8),
}

#: Functions the monitor calls, timed as stages.
STAGES = ("gripper_colour_by_table", "depth_edges", "arm_contour", "isolate_gripper",
          "find_gripper_by_colour", "objects_between_fingers", "contact_points",
          "count_contacts", "measure_contact", "measure_hole_contact", "_l_shift")


@contextmanager
def stage_timers() -> Iterator[dict[str, float]]:
    """Seconds in each of :data:`STAGES` while the block runs."""
    spent = dict.fromkeys(STAGES, 0.0)
    originals = {name: getattr(monitor_module, name) for name in STAGES}

    def timed(name: str, original: Any) -> Any:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - t0
        return wrapper

    for name, original in originals.items():
        setattr(monitor_module, name, timed(name, original))
    try:
        yield spent
    finally:
        for name, original in originals.items():
            setattr(monitor_module, name, original)


def time_frame(frame: Frame, params: GraspParams, repeat: int) -> tuple[float, float, bool]:
    """Median and minimum ms per call, and the verdict."""
    times = []
    held = False
    for _ in range(repeat):
        t0 = time.perf_counter()
        held = assess_grasp(frame.colour, frame.depth, params=params).held
        times.append(time.perf_counter() - t0)
    return 1000 * float(np.median(times)), 1000 * min(times), held


def time_sequences(folders: list[str], every: int, repeat: int) -> None:
    """Median, 90th percentile and largest ms per frame over recorded sequences, for each
    gripper isolation: the default ``both``, ``colour`` and S2's ``arm`` (each on every
    second pixel, ``grasp.pixel_step``), the default on every pixel, the baseline, and
    the default without the missing-depth contact (``grasp.hole_min_width_m = 0``)."""
    from gripsight.evaluation.grasp import sequence_lab_range
    from gripsight.sources.sequence import SequenceSource

    cv2.setNumThreads(1)
    print(f"\nrecorded sequences, every {every}th frame, fastest of {repeat} calls, one thread")
    print(f"{'sequence':<28}{'isolation':<14}{'frames':>7}{'median ms':>11}{'p90 ms':>8}"
          f"{'max ms':>8}")
    everything: dict[str, list[float]] = {
        "both": [], "both/1px": [], "both/no-holes": [], "colour": [], "arm": []
    }
    for folder in folders:
        params = GraspParams()
        lab = sequence_lab_range(folder, params)
        if lab is not None:
            params = dataclasses.replace(params, gripper_lab=lab)
        source = SequenceSource(folder)
        intrinsics: Intrinsics | None = source.info.intrinsics
        frames = [frame for frame in source if frame.index % every == 0]
        for isolation in everything:
            name, _, variant = isolation.partition("/")
            chosen = dataclasses.replace(params, gripper_isolation=name)
            if variant == "1px":
                chosen = dataclasses.replace(chosen, pixel_step=1)
            elif variant == "no-holes":
                chosen = dataclasses.replace(chosen, hole_min_width_m=0.0)
            times = []
            for frame in frames:
                calls = []
                for _ in range(repeat):
                    t0 = time.perf_counter()
                    assess_grasp(frame.colour, frame.depth, params=chosen, intrinsics=intrinsics)
                    calls.append(time.perf_counter() - t0)
                times.append(1000 * min(calls))
            everything[isolation] += times
            print(f"{str(folder)[-27:]:<27} {isolation:<14}{len(times):>7}"
                  f"{np.median(times):>11.2f}{np.percentile(times, 90):>8.2f}{max(times):>8.2f}")
    if everything["arm"]:
        base = float(np.median(everything["both/1px"]))
        for isolation, times in everything.items():
            print(f"{'all':<28}{isolation:<14}{len(times):>7}{np.median(times):>11.2f}"
                  f"{np.percentile(times, 90):>8.2f}{max(times):>8.2f}"
                  f"   median {np.median(times) / base:.2f} x both/1px")
        print("both/1px: the default isolation on every pixel (grasp.pixel_step = 1); "
              "both/no-holes: without the missing-depth contact (grasp.hole_min_width_m = 0)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=50)
    parser.add_argument("--sequence", nargs="*", default=[], metavar="DIR")
    parser.add_argument("--every", type=int, default=10)
    parser.add_argument("--skip-scenes", action="store_true",
                        help="time only the --sequence frames")
    args = parser.parse_args()
    if args.skip_scenes:
        time_sequences(args.sequence, args.every, args.repeat)
        return
    frames = {name: render_head_view(scene, i).frame for name, (scene, i) in SCENES.items()}
    default = GraspParams()
    settings = {"default (both)": default,
                "colour": dataclasses.replace(default, gripper_isolation="colour"),
                "arm (S2)": dataclasses.replace(default, gripper_isolation="arm"),
                "full_frame_masks": dataclasses.replace(default, full_frame_masks=True)}
    cores = cv2.getNumThreads()
    print(f"640x480 frames, {args.repeat} calls each; S2 reports {PAPER_MS:.0f} ms per image")
    print(f"{'scene':<22}{'setting':<18}{'threads':>8}{'median ms':>11}{'min ms':>8}"
          f"{'x S2':>7}{'held':>6}")
    for threads in dict.fromkeys((1, cores)):
        cv2.setNumThreads(threads)
        for scene, frame in frames.items():
            for name, params in settings.items():
                median, least, held = time_frame(frame, params, args.repeat)
                print(f"{scene:<22}{name:<18}{threads:>8}{median:>11.2f}{least:>8.2f}"
                      f"{PAPER_MS / median:>7.0f}{held!s:>6}")
    cv2.setNumThreads(1)
    print("\nms per frame by stage (default, one thread, all scenes)")
    with stage_timers() as spent:
        for frame in frames.values():
            for _ in range(args.repeat):
                assess_grasp(frame.colour, frame.depth, params=default)
    calls = args.repeat * len(frames)
    for name in STAGES:
        print(f"  {name:<26}{1000 * spent[name] / calls:>7.2f}")
    if args.sequence:
        time_sequences(args.sequence, args.every, args.repeat)
    cv2.setNumThreads(cores)


if __name__ == "__main__":
    main()
