"""Sequence-level evaluation of the slip detector on a labelled dataset (S0 §2.4, §3).

Each sequence is run once through the detector and reduced to its per-frame decision
statistic (``SlipEvent.magnitude_px``, NaN for frames that cannot be judged). Because a
frame fires exactly when that statistic exceeds ``threshold_px``, every threshold can then
be scored, and the best one found, without recomputing flow.

A sequence is predicted to slip when any valid frame from the grasp start on fires. The
grasp start is the closure's first plateau: the first frame, once the mean finger closure
of ``gripper.csv`` has risen, from which it stays still for a few frames (the fingers
have closed on the object). A later closure, when the fingers close on nothing after a
drop, does not move it. Without gripper readings, or when the closure never rises, it is
frame 0; see :func:`grasp_start_frame` for the exact rule and its fallback.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

import cv2
import numpy as np

from gripsight.config import Config, SlipParams, TactileParams, config_to_dict
from gripsight.errors import GripsightError
from gripsight.evaluation.execute import Skipped
from gripsight.evaluation.metrics import Confusion, Objective, objective_value
from gripsight.events import SlipEvent
from gripsight.frames import Frame
from gripsight.slip.reference import slip_detector_for
from gripsight.sources.base import SourceInfo

__all__ = [
    "SequenceRun",
    "Skipped",
    "grasp_start_frame",
    "run_sequence",
    "run_tactile_sequence",
    "SlipDetectorName",
    "predict",
    "confusions",
    "candidate_thresholds",
    "optimize_threshold",
    "summarise",
    "GRASP_CLOSED_FRACTION",
    "threshold_key",
]

#: Fallback for a closure that never settles: the grasp counts as closed once the mean
#: closure has risen by this fraction of its total rise over the sequence (*gripsight*).
GRASP_CLOSED_FRACTION = 0.95
#: A closure that changes by less than this over the whole sequence never closed.
_MIN_CLOSURE_RISE = 0.01
#: The closure has settled when it stays within this fraction of its rise so far ...
_PLATEAU_TOLERANCE = 0.02
#: ... over this many readings after the candidate frame (*gripsight*: 0.1 s at 30 fps).
_PLATEAU_FRAMES = 3


@dataclass(frozen=True)
class SequenceRun:
    """One sequence run through the detector, reduced to what evaluation needs.

    Parameters
    ----------
    sequence : str
        Name: the path relative to the dataset folder.
    label_slip : bool or None
        ``sequence.json`` ``label.slip``.
    onset_frame : int or None
        ``label.onset_frame``.
    textured : bool or None
        ``object.textured`` (False when the object is transparent), None when unknown.
    fps : float
    grasp_start_frame : int
        First frame whose verdict counts (see the module docstring).
    scores_px : tuple of float
        Per-frame ``magnitude_px``; NaN where the frame was not valid.
    seconds : float
        Wall time spent on this sequence (reading included).
    """

    sequence: str
    path: str
    label_slip: bool | None
    onset_frame: int | None
    textured: bool | None
    fps: float
    grasp_start_frame: int
    scores_px: tuple[float, ...]
    seconds: float

    @property
    def frames(self) -> int:
        """Number of frames read."""
        return len(self.scores_px)

    def counted_scores(self) -> np.ndarray:
        """Scores from the grasp start on (NaN where not valid)."""
        return np.asarray(self.scores_px[self.grasp_start_frame :], dtype=np.float64)

    @property
    def max_magnitude_px(self) -> float | None:
        """Largest valid score from the grasp start on; None when no frame was valid."""
        scores = self.counted_scores()
        finite = scores[np.isfinite(scores)]
        return float(finite.max()) if finite.size else None


def grasp_start_frame(closures: Sequence[float | None]) -> int:
    """First frame at which the fingers have closed on the object: the first plateau.

    Frame ``i`` (with a reading ``c[i]``) starts the plateau when

    1. the closure has risen: ``c[i] - min(c[:i + 1]) >= 0.01``, and
    2. it then stays still: ``c[i]`` and the next ``_PLATEAU_FRAMES`` (3) readings lie
       within ``_PLATEAU_TOLERANCE`` (2 %) of that rise of each other (max - min).

    The first such frame is returned. Frames without a reading are skipped, so the
    window counts readings, not frames. A plateau is confirmed 3 readings after the frame
    it returns (the latency, 0.1 s at 30 fps); the evaluation reads whole sequences, so
    this only matters near a sequence's end. A later rise (the fingers closing on nothing
    after the object dropped) does not move the grasp start.

    Parameters
    ----------
    closures : sequence of float or None
        Mean finger closure per frame in [0, 1], None where unknown.

    Returns
    -------
    int
        The first plateau's frame; 0 without readings or when the closure never rises by
        0.01. A closure that rises but never settles (no plateau, e.g. it keeps moving
        to the last frame) falls back to the first frame whose closure reaches
        ``GRASP_CLOSED_FRACTION`` (95 %) of the rise from the sequence's lowest to its
        highest closure.

    Examples
    --------
    Closed at 0.6 on frame 3, then closed further after a drop: frame 3, not frame 9.

    >>> grasp_start_frame([0.0, 0.2, 0.4, 0.6, 0.6, 0.6, 0.6, 0.6, 0.8, 1.0, 1.0])
    3
    >>> grasp_start_frame([None, None])
    0
    """
    known = [(i, c) for i, c in enumerate(closures) if c is not None]
    if not known:
        return 0
    values = [c for _, c in known]
    low, high = min(values), max(values)
    if high - low < _MIN_CLOSURE_RISE:
        return 0
    lowest_so_far = values[0]
    for k, (i, c) in enumerate(known):
        lowest_so_far = min(lowest_so_far, c)
        rise = c - lowest_so_far
        window = values[k : k + _PLATEAU_FRAMES + 1]
        if (
            rise >= _MIN_CLOSURE_RISE
            and len(window) == _PLATEAU_FRAMES + 1
            and max(window) - min(window) <= _PLATEAU_TOLERANCE * rise
        ):
            return i
    level = low + GRASP_CLOSED_FRACTION * (high - low)
    return next(i for i, c in known if c >= level)


def run_sequence(
    path: str | Path, name: str, params: SlipParams, *, single_thread: bool = False
) -> SequenceRun | Skipped:
    """Run the detector over one sequence folder and keep its per-frame statistics.

    A top-level function of picklable arguments, so it runs the same in this process, a
    process pool or a Dask worker. Unreadable data is returned as :class:`Skipped`.

    Every layer is run on every frame (``params.early_stop`` is turned off): a frame's
    score is then the largest magnitude over its layers, which is what makes scoring any
    other threshold exact. Early stopping reports the first layer that fires at the
    configured threshold instead, which would bias every other threshold.
    """
    params = dataclasses.replace(params, early_stop=False)

    def make(info: SourceInfo) -> _Detector:
        if params.method == "reference" and info.camera != "eye-in-hand":
            raise _NotScorable(
                f'{info.camera} camera: slip.method = "reference" is for wrist cameras;'
                " evaluate with --set slip.method=layers"
            )
        return slip_detector_for(
            params, camera=info.camera, intrinsics=info.intrinsics, has_depth=info.has_depth
        )

    return _score_sequence(path, name, make, single_thread)


class _NotScorable(GripsightError):
    """A sequence this detector does not judge."""


def run_tactile_sequence(
    path: str | Path, name: str, params: TactileParams, *, single_thread: bool = False
) -> SequenceRun | Skipped:
    """:func:`run_sequence` with the tactile marker-field detector.

    The per-frame score is :class:`~gripsight.tactile.slip.TactileSlipDetector`'s slip
    probability; thresholds are ``params.slip.threshold_px`` (a probability).
    """
    from gripsight.tactile.slip import TactileSlipDetector

    return _score_sequence(path, name, lambda info: TactileSlipDetector(params), single_thread)


class _Detector(Protocol):
    def update(self, frame: Frame) -> SlipEvent: ...


def _score_sequence(
    path: str | Path,
    name: str,
    make_detector: Callable[[SourceInfo], _Detector],
    single_thread: bool,
) -> SequenceRun | Skipped:
    from gripsight.sources.sequence import SequenceSource

    if single_thread:
        cv2.setNumThreads(1)
    start = time.perf_counter()
    try:
        source = SequenceSource(path)
        info = source.info
        detector = make_detector(info)
        scores: list[float] = []
        closures: list[float | None] = []
        for frame in source:
            event = detector.update(frame)
            scores.append(_score(event))
            g = frame.gripper
            closures.append(None if g is None else g.closure)
    except (GripsightError, cv2.error, OSError) as err:
        return Skipped(name, str(err))
    if info.label.slip is None:
        return Skipped(name, "sequence.json has no label.slip")
    if not scores:
        return Skipped(name, "no frames")
    textured = info.object.textured
    if info.object.transparent:
        textured = False
    return SequenceRun(
        sequence=name,
        path=str(path),
        label_slip=info.label.slip,
        onset_frame=info.label.onset_frame,
        textured=textured,
        fps=info.fps,
        grasp_start_frame=grasp_start_frame(closures),
        scores_px=tuple(scores),
        seconds=time.perf_counter() - start,
    )


def _score(event: SlipEvent) -> float:
    """The per-frame decision statistic: ``displacement_mm`` for the wrist-camera
    detector, ``magnitude_px`` for S0's layers and the tactile detector; NaN when the
    frame is not valid."""
    if not event.valid:
        return math.nan
    value = event.displacement_mm if event.displacement_mm is not None else event.magnitude_px
    return math.nan if value is None else float(value)


def predict(run: SequenceRun, threshold_px: float) -> tuple[bool, int | None]:
    """``(predicted slip, first slip frame)`` of ``run`` at ``threshold_px``."""
    scores = run.counted_scores()
    with np.errstate(invalid="ignore"):
        fired = np.flatnonzero(scores > threshold_px)
    if fired.size == 0:
        return False, None
    return True, int(fired[0]) + run.grasp_start_frame


def confusions(runs: Iterable[SequenceRun], threshold_px: float) -> dict[str, Confusion]:
    """Confusion matrices ``{"overall", "textured", "untextured"}`` at ``threshold_px``."""
    groups: dict[str, list[tuple[bool, bool]]] = {"overall": [], "textured": [], "untextured": []}
    for run in runs:
        assert run.label_slip is not None
        pair = (run.label_slip, predict(run, threshold_px)[0])
        groups["overall"].append(pair)
        if run.textured is True:
            groups["textured"].append(pair)
        elif run.textured is False:
            groups["untextured"].append(pair)
    return {k: Confusion.from_pairs(v) for k, v in groups.items()}


def candidate_thresholds(runs: Sequence[SequenceRun]) -> list[float]:
    """Every threshold that gives a different set of predictions, as midpoints.

    A sequence fires when its largest counted score exceeds the threshold, so the
    predictions change only at those maxima: one candidate below the smallest, one between
    each pair of neighbours, one above the largest.
    """
    maxima = sorted({m for r in runs if (m := r.max_magnitude_px) is not None})
    if not maxima:
        return [0.0]
    out = [maxima[0] / 2.0]
    out += [(a + b) / 2.0 for a, b in zip(maxima, maxima[1:], strict=False)]
    out.append(maxima[-1] * 1.01 + 1e-6)
    return out


def optimize_threshold(runs: Sequence[SequenceRun], objective: Objective) -> tuple[float, float]:
    """The threshold that maximises ``objective`` over all sequences, and its value.

    Ties go to the lowest threshold (the one that misses fewer slips).

    References
    ----------
    S0 §3, Tables 1 (accuracy) and 2 (recall weighted 2:1 over accuracy).
    """
    best_value, best_threshold = -1.0, 0.0
    for threshold in candidate_thresholds(runs):
        value = objective_value(confusions(runs, threshold)["overall"], objective)
        if value > best_value + 1e-12:
            best_value, best_threshold = value, threshold
    return best_threshold, best_value


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p90": None}
    arr = np.asarray(values, dtype=np.float64)
    return {"median": float(np.median(arr)), "p90": float(np.percentile(arr, 90))}


#: ``s0``: the RGB-D slip detector (S0); ``tactile``: the tactile marker-field detector.
SlipDetectorName = Literal["s0", "tactile"]


def threshold_of(config: Config, detector: SlipDetectorName) -> float:
    """The configured threshold of ``detector``: ``tactile.slip.threshold_px``, or for
    the RGB-D detector ``slip.reference.threshold_mm`` (``slip.method = "reference"``)
    or ``slip.threshold_px`` (S0's layers)."""
    if detector == "tactile":
        return config.tactile.slip.threshold_px
    if config.slip.method == "reference":
        return config.slip.reference.threshold_mm
    return config.slip.threshold_px


def threshold_key(config: Config, detector: SlipDetectorName) -> str:
    """The configuration key of ``detector``'s threshold (its unit is in the name)."""
    if detector == "tactile":
        return "tactile.slip.threshold_px"
    if config.slip.method == "reference":
        return "slip.reference.threshold_mm"
    return "slip.threshold_px"


def with_threshold(config: Config, detector: SlipDetectorName, threshold_px: float) -> Config:
    """``config`` with ``detector``'s threshold set to ``threshold_px``."""
    if detector == "tactile":
        tactile = config.tactile
        slip = dataclasses.replace(tactile.slip, threshold_px=threshold_px)
        return dataclasses.replace(config, tactile=dataclasses.replace(tactile, slip=slip))
    if config.slip.method == "reference":
        reference = dataclasses.replace(config.slip.reference, threshold_mm=threshold_px)
        return dataclasses.replace(
            config, slip=dataclasses.replace(config.slip, reference=reference)
        )
    return dataclasses.replace(
        config, slip=dataclasses.replace(config.slip, threshold_px=threshold_px)
    )


def summarise(
    runs: Sequence[SequenceRun],
    skipped: Sequence[Skipped],
    config: Config,
    *,
    seconds: float,
    threshold_px: float | None = None,
    detector: SlipDetectorName = "s0",
) -> dict[str, Any]:
    """The evaluation as a JSON-ready dict with stable names.

    Keys: ``task, detector, sequences, skipped, threshold_px, overall, textured,
    untextured, delay_frames, delay_s, false_alarms_before_onset, per_sequence, config,
    seconds, frames``. ``threshold_px`` defaults to the detector's configured threshold
    (``slip.threshold_px``, or ``tactile.slip.threshold_px``).
    """
    threshold = threshold_of(config, detector) if threshold_px is None else threshold_px
    if threshold != threshold_of(config, detector):
        config = with_threshold(config, detector, threshold)
    runs = sorted(runs, key=lambda r: r.sequence)
    groups = confusions(runs, threshold)
    delays_frames: list[float] = []
    delays_s: list[float] = []
    early_sequences = early_frames = 0
    per_sequence = []
    for run in runs:
        predicted, first = predict(run, threshold)
        per_sequence.append(
            {
                "sequence": run.sequence,
                "label": run.label_slip,
                "predicted": predicted,
                "first_slip_frame": first,
                "max_magnitude_px": run.max_magnitude_px,
            }
        )
        if run.label_slip and run.onset_frame is not None:
            scores = np.asarray(run.scores_px, dtype=np.float64)
            start = max(run.grasp_start_frame, 0)
            with np.errstate(invalid="ignore"):
                fired = scores > threshold
            before = fired[start : run.onset_frame]
            if before.any():
                early_sequences += 1
                early_frames += int(before.sum())
            after = np.flatnonzero(fired[run.onset_frame :])
            if after.size:
                delays_frames.append(float(after[0]))
                delays_s.append(float(after[0]) / run.fps)
    return {
        "task": "slip",
        "detector": detector,
        "sequences": len(runs),
        "skipped": [{"sequence": s.sequence, "reason": s.reason} for s in skipped],
        "threshold_px": threshold,
        "threshold_key": threshold_key(config, detector),
        "overall": groups["overall"].to_dict(),
        "textured": groups["textured"].to_dict(),
        "untextured": groups["untextured"].to_dict(),
        "delay_frames": _stats(delays_frames),
        "delay_s": _stats(delays_s),
        "false_alarms_before_onset": {"sequences": early_sequences, "frames": early_frames},
        "per_sequence": per_sequence,
        "config": config_to_dict(config),
        "seconds": seconds,
        "frames": sum(r.frames for r in runs),
    }
