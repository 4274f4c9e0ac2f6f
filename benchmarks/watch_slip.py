"""`gripsight watch` slipping on simulated head views, trial by trial, against the labels.

Each ``NAME=DIR`` is a ``gripsight simulate DIR --camera head --world W`` dataset. Every
head trial runs through :func:`gripsight.watch`, as ``gripsight watch`` does (gripper
colour from each trial's ``calibration/``, its intrinsics, its finger readings).
A trial reads "slip" when a frame from the first held one on is ``slipping``; a frame is
put down to the finger readings when its ``reason`` says the grip gave way, else to the
camera (the S0 detector, stabilised, on the object the monitor found). Three settings: the
defaults (on a head camera the readings alone: ``slip.watch_external = false``), the
camera's cue counted beside them (``slip.watch_external = true``), and the camera's cue
alone (that, with ``grasp.closure.give_way_change = 0``). Name the roles in NAME:

    python benchmarks/watch_slip.py "A21 (tune)=simA" "B61 (held out)=simB"

Prints, per dataset and setting: slips found of those labelled (and by which cue), how
many of those found first read slipping 5 or more frames before their labelled onset (a
false alarm that a slip then followed: a grip that gives way is felt a frame or two before
the object has moved the labels' 2 mm), stable trials that read slip, and the median
frames from the labelled onset to the first slipping frame.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
from _head_sets import head_sets  # benchmarks/_head_sets.py, beside this script

import gripsight
from gripsight.config import Config

_GIVE_WAY = "grip gave way"
#: A slip found this many frames or more before its labelled onset is counted apart.
EARLY_FRAMES = 5


def _with_camera(config: Config) -> Config:
    return dataclasses.replace(config, slip=dataclasses.replace(config.slip, watch_external=True))


def _camera_alone(config: Config) -> Config:
    closure = dataclasses.replace(config.grasp.closure, give_way_change=0.0)
    grasp = dataclasses.replace(config.grasp, closure=closure)
    return dataclasses.replace(_with_camera(config), grasp=grasp)


def run_trial(folder: Path, config: Config) -> tuple[int | None, str | None]:
    """The first slipping frame from the first held one on, and its cue."""
    held_once = False
    for event in gripsight.watch(folder, config):
        held_once = held_once or bool(event.held)
        if held_once and event.state == "slipping":
            cue = "readings" if event.reason and _GIVE_WAY in event.reason else "camera"
            return event.frame, cue
    return None, None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", nargs="+", metavar="NAME=DIR")
    parser.add_argument("--default-only", action="store_true",
                        help="the defaults only (skip the runs that count the camera's cue)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    settings = {"default": Config(), "with camera cue": _with_camera(Config()),
                "camera cue only": _camera_alone(Config())}
    if args.default_only:
        settings = {"default": settings["default"]}
    sets = head_sets(parser, args.datasets)
    print(f"{'data':<26}{'setting':<18}{'slips found':>14}{'by readings':>13}"
          f"{'by camera':>11}{'5+ early':>10}{'stable firing':>15}{'delay':>7}")
    for name, trials in sets:
        for setting, config in settings.items():
            found = slips = stable = false = early = 0
            cues = {"readings": 0, "camera": 0}
            delays: list[int] = []
            for trial in trials:
                label = json.loads((trial / "sequence.json").read_text())["label"]
                first, cue = run_trial(trial, config)
                if label["slip"]:
                    slips += 1
                    if first is not None:
                        found += 1
                        cues[cue or "camera"] += 1
                        if label.get("onset_frame") is not None:
                            delays.append(first - int(label["onset_frame"]))
                            early += first <= int(label["onset_frame"]) - EARLY_FRAMES
                else:
                    stable += 1
                    false += first is not None
            delay = f"{np.median(delays):.0f}" if delays else "-"
            print(f"{name:<26}{setting:<18}{f'{found} of {slips}':>14}"
                  f"{cues['readings']:>13}{cues['camera']:>11}{early:>10}"
                  f"{f'{false} of {stable}':>15}{delay:>7}", flush=True)


if __name__ == "__main__":
    main()
