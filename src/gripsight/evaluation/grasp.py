"""Grasp-status evaluation: the S2 monitor's per-frame ``held`` against ``labels.csv``.

S2 §4 scores the held / not-held verdict per image against manual labels (97.5 % over
1000 images). Here every frame of a sequence with a ``held`` label is one case.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2

from gripsight.config import Config, GraspParams, LabRange, config_to_dict
from gripsight.errors import GripsightError
from gripsight.evaluation.metrics import Confusion
from gripsight.evaluation.slip import Skipped
from gripsight.grasp.monitor import GraspMonitor

__all__ = ["GraspRun", "GraspTask", "run_grasp_sequence", "run_grasp_task",
           "grasp_confusion", "summarise_grasp", "sequence_lab_range"]


@dataclass(frozen=True)
class GraspRun:
    """One sequence through the grasp monitor: per labelled frame, label and verdict.

    ``labels`` and ``predicted`` are aligned, over the frames that carry a ``held``
    label; a frame the monitor could not judge counts as predicted not held and is
    counted in ``invalid``.
    """

    sequence: str
    path: str
    frames: int
    labels: tuple[bool, ...]
    predicted: tuple[bool, ...]
    invalid: int
    calibration: str
    monitor_seconds: float

    @property
    def confusion(self) -> Confusion:
        """Per-frame confusion matrix (positive = held)."""
        return Confusion.from_pairs(zip(self.labels, self.predicted, strict=True))

    @property
    def ms_per_frame(self) -> float:
        """Milliseconds per frame in the monitor."""
        return 1000.0 * self.monitor_seconds / self.frames if self.frames else 0.0


def sequence_lab_range(folder: str | Path, params: GraspParams) -> LabRange | None:
    """The gripper colour calibrated from ``folder/calibration/``, or None without one."""
    from gripsight.sources.calibration import calibrate_folder

    calibration = Path(folder) / "calibration"
    if not calibration.is_dir():
        return None
    lab_range, _, _ = calibrate_folder(calibration, params=params.calibration)
    return lab_range


@dataclass(frozen=True)
class GraspTask:
    """What :func:`run_grasp_task` runs on each sequence of a dataset.

    Parameters
    ----------
    params : GraspParams
    use_sequence_calibration : bool
        Calibrate from each sequence's ``calibration/`` folder when it has one (False
        when the user gave a calibration file for all sequences).
    require_calibration : bool
        Skip a sequence that has no ``calibration/`` folder rather than use
        ``params.gripper_lab`` (True when that range is only the built-in default).
    """

    params: GraspParams
    use_sequence_calibration: bool = True
    require_calibration: bool = False


def run_grasp_task(
    path: str | Path, name: str, task: GraspTask, *, single_thread: bool = False
) -> GraspRun | Skipped:
    """:func:`run_grasp_sequence` with a :class:`GraspTask` (the dataset runner's form)."""
    if task.require_calibration and not (Path(path) / "calibration").is_dir():
        return Skipped(name, "no gripper colour: the sequence has no calibration/ folder "
                             "(give --calibration gripper.toml from gripsight grasp calibrate)")
    return run_grasp_sequence(path, name, task.params, single_thread=single_thread,
                              use_sequence_calibration=task.use_sequence_calibration)


def run_grasp_sequence(
    path: str | Path,
    name: str,
    params: GraspParams,
    *,
    single_thread: bool = False,
    use_sequence_calibration: bool = True,
) -> GraspRun | Skipped:
    """Run the grasp monitor over one sequence and keep each labelled frame's verdict.

    Parameters
    ----------
    path : path
        Sequence folder.
    name : str
        Its name in the dataset.
    params : GraspParams
    single_thread : bool
        Run OpenCV on one thread (in worker processes).
    use_sequence_calibration : bool
        Calibrate the gripper colour from the sequence's own ``calibration/`` folder
        when it has one (else ``params.gripper_lab`` is used).

    Returns
    -------
    GraspRun or Skipped
        Skipped when the sequence cannot be read or no frame has a ``held`` label.
    """
    from gripsight.sources.sequence import SequenceSource

    if single_thread:
        cv2.setNumThreads(1)
    try:
        calibration = "configuration"
        if use_sequence_calibration:
            own = sequence_lab_range(path, params)
            if own is not None:
                params = dataclasses.replace(params, gripper_lab=own)
                calibration = "calibration/"
        source = SequenceSource(path)
        monitor = GraspMonitor(params, intrinsics=source.info.intrinsics)
        labels: list[bool] = []
        predicted: list[bool] = []
        frames = invalid = 0
        spent = 0.0
        for frame in source:
            t0 = time.perf_counter()
            event = monitor.update(frame)
            spent += time.perf_counter() - t0
            frames += 1
            if "held" not in frame.labels:
                continue
            labels.append(bool(frame.labels["held"]))
            predicted.append(event.valid and event.held)
            invalid += not event.valid
    except (GripsightError, cv2.error, OSError) as err:
        return Skipped(name, str(err))
    if not labels:
        return Skipped(name, "labels.csv has no held column")
    return GraspRun(name, str(path), frames, tuple(labels), tuple(predicted), invalid,
                    calibration, spent)


def grasp_confusion(runs: Sequence[GraspRun]) -> Confusion:
    """Per-frame confusion matrix over every run."""
    return Confusion.from_pairs(
        pair for run in runs for pair in zip(run.labels, run.predicted, strict=True)
    )


def summarise_grasp(
    runs: Sequence[GraspRun], skipped: Sequence[Skipped], config: Config, *, seconds: float
) -> dict[str, Any]:
    """The JSON summary of a grasp evaluation (``"task": "grasp"``)."""
    overall = grasp_confusion(runs)
    frames = sum(r.frames for r in runs)
    spent = sum(r.monitor_seconds for r in runs)
    return {
        "task": "grasp",
        "sequences": len(runs),
        "frames": frames,
        "labelled_frames": overall.total,
        "invalid_frames": sum(r.invalid for r in runs),
        "seconds": seconds,
        "ms_per_frame": 1000.0 * spent / frames if frames else 0.0,
        "overall": overall.to_dict(),
        "per_sequence": [
            {"sequence": r.sequence, "frames": r.frames, "labelled_frames": len(r.labels),
             "invalid_frames": r.invalid, "calibration": r.calibration,
             "ms_per_frame": r.ms_per_frame, **r.confusion.to_dict()}
            for r in runs
        ],
        "skipped": [{"sequence": s.sequence, "reason": s.reason} for s in skipped],
        "config": config_to_dict(config),
    }
