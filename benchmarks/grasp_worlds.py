"""Grasp-monitor accuracy on simulated head views of several worlds, side by side.

Each ``NAME=DIR`` is a ``gripsight simulate DIR --camera head --world W`` dataset. Every
head trial runs through the monitor as ``gripsight evaluate DIR/head --task grasp`` does
(gripper colour from each trial's ``calibration/``, its intrinsics, the monitor's
hysteresis), once per setting: the default (the finger readings of ``gripper.csv``
decide, ``grasp.closure.mode = "decide"``), the readings and the camera both needed
(``"confirm"``), the camera alone (``"ignore"``: the previous default), the camera alone
without the missing-depth contact (``grasp.hole_min_width_m = 0``, its baseline), and the
camera alone with the colour isolation. Name the roles in NAME (which set chose the settings,
which are held out):

    python benchmarks/grasp_worlds.py "A21 (tune)=simA" "B25 (held out)=simB"

Prints per-frame accuracy, recall on held frames and frames called held that are not.
"""

from __future__ import annotations

import argparse
import dataclasses

import cv2
from _head_sets import head_sets  # benchmarks/_head_sets.py, beside this script

from gripsight.config import ClosureParams, GraspParams
from gripsight.evaluation.execute import Skipped
from gripsight.evaluation.grasp import GraspRun, grasp_confusion, run_grasp_sequence

_CAMERA = dataclasses.replace(
    GraspParams(), closure=dataclasses.replace(ClosureParams(), mode="ignore")
)
SETTINGS = {
    "default (readings)": GraspParams(),
    "confirm": dataclasses.replace(
        GraspParams(), closure=dataclasses.replace(ClosureParams(), mode="confirm")
    ),
    "camera only": _CAMERA,
    "camera, no holes": dataclasses.replace(_CAMERA, hole_min_width_m=0.0),
    "camera, colour": dataclasses.replace(_CAMERA, gripper_isolation="colour"),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", nargs="+", metavar="NAME=DIR")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    sets = head_sets(parser, args.datasets)
    print(f"{'data':<22}{'setting':<22}{'frames':>8}{'accuracy':>10}{'recall':>9}"
          f"{'false held':>14}")
    for name, trials in sets:
        for setting, params in SETTINGS.items():
            runs: list[GraspRun] = []
            for trial in trials:
                run = run_grasp_sequence(trial, trial.name, params, single_thread=True)
                if not isinstance(run, Skipped):
                    runs.append(run)
            c = grasp_confusion(runs)
            not_held = c.tn + c.fp
            print(f"{name:<22}{setting:<22}{c.total:>8}{100 * c.accuracy:>9.1f}%"
                  f"{100 * c.recall:>8.1f}%{f'{c.fp} of {not_held}':>14}")


if __name__ == "__main__":
    main()
