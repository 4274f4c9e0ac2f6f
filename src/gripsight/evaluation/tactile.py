"""Tactile tracking against robot ground truth, over a dataset (S1 §2.2.2, §3).

Each sequence is tracked once (:class:`~gripsight.tactile.TactileTracker`, every method)
and its signals (``lk_dx_px``, ``lk_dy_px``, ``lk_median_dx_px``, ``lk_median_dy_px``,
``blob_dx_px``, ``blob_dy_px``, ``brightness``) are compared with the robot's
trajectory, read from ``trajectory.csv`` beside the sequence's ``sequence.json``
(columns ``stamp_s,x_m,y_m,z_m,qx,qy,qz,qw``, on the clock of the frames' ``stamp_s``;
see :mod:`gripsight.evaluation.trajectory`). The trajectory is turned into pillow-frame
signals (``rx_deg ... tz_m``), resampled onto the frame times, and every configured
``estimate:truth`` pair is scored with Spearman's correlation at lag 0 and at the best
lag within ``max_lag_s``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import Config, TactileParams, config_to_dict
from gripsight.errors import GripsightError, InputError
from gripsight.evaluation.slip import Skipped
from gripsight.evaluation.trajectory import (
    SIGNAL_NAMES,
    Correlation,
    correlate_signals,
    read_trajectory,
    resample_signal,
    trajectory_signals,
)
from gripsight.events import TactileEvent

__all__ = [
    "TRAJECTORY_FILE",
    "ESTIMATE_NAMES",
    "TactileRun",
    "tactile_signals",
    "correlate_pairs",
    "run_tactile_task",
    "summarise_tactile",
]

#: The robot trajectory's file name in a sequence folder.
TRAJECTORY_FILE = "trajectory.csv"
#: The tracked signals a pair may name.
ESTIMATE_NAMES = (
    "lk_dx_px",
    "lk_dy_px",
    "lk_median_dx_px",
    "lk_median_dy_px",
    "blob_dx_px",
    "blob_dy_px",
    "brightness",
)


def tactile_signals(events: Sequence[TactileEvent]) -> dict[str, NDArray[np.float64]]:
    """The events' signals as arrays (NaN where a frame had none), with ``stamp_s``."""
    out: dict[str, NDArray[np.float64]] = {
        "stamp_s": np.array([e.stamp_s for e in events], dtype=np.float64)
    }
    for name in ESTIMATE_NAMES:
        values = [getattr(e, name) for e in events]
        out[name] = np.array([np.nan if v is None else v for v in values], dtype=np.float64)
    return out


def _parse_pairs(pairs: Sequence[str]) -> list[tuple[str, str]]:
    parsed = []
    for pair in pairs:
        estimate, _, truth = pair.partition(":")
        if estimate.removeprefix("-") not in ESTIMATE_NAMES:
            raise InputError(
                f"tactile.evaluation.pairs: {pair!r}: expected an estimate among "
                f"{', '.join(ESTIMATE_NAMES)}, got {estimate!r}"
            )
        if truth not in SIGNAL_NAMES:
            raise InputError(
                f"tactile.evaluation.pairs: {pair!r}: expected a truth among "
                f"{', '.join(SIGNAL_NAMES)}, got {truth!r}"
            )
        parsed.append((estimate, truth))
    return parsed


def correlate_pairs(
    estimates: dict[str, NDArray[np.float64]],
    truth: dict[str, NDArray[np.float64]],
    *,
    pairs: Sequence[str],
    sample_rate_hz: float,
    max_lag_s: float,
) -> dict[str, Correlation]:
    """Spearman's correlation of each ``estimate:truth`` pair, both sampled per frame.

    An estimate written ``-name`` is negated (one expected to fall as the truth rises),
    so that the best lag is where it agrees best.

    References
    ----------
    S1 §3: Spearman's correlation of LK and blob x displacement against the rotation
    about the pillow's y axis, and of brightness against the z translation.
    """
    out = {}
    for estimate, name in _parse_pairs(pairs):
        values = estimates[estimate.removeprefix("-")]
        out[f"{estimate}:{name}"] = correlate_signals(
            -values if estimate.startswith("-") else values,
            truth[name],
            sample_rate_hz=sample_rate_hz,
            max_lag_s=max_lag_s,
        )
    return out


@dataclass(frozen=True)
class TactileRun:
    """One sequence tracked and scored against its trajectory.

    Parameters
    ----------
    sequence, path : str
    fps : float
    frames : int
    correlations : dict of str to Correlation
        Per ``estimate:truth`` pair.
    lk_points_initial, lk_points_final : int
        Lucas-Kanade corners on the reference frame and on the last frame.
    lk_points_lost, lk_points_added : int
        Corners dropped and re-detected over the sequence.
    seconds : float
    stamps_s : tuple of float
        Frame times.
    signals : dict of str to tuple of float
        The estimates and the resampled truths the pairs name, per frame (NaN where
        missing), for plots.
    """

    sequence: str
    path: str
    fps: float
    frames: int
    correlations: dict[str, Correlation]
    lk_points_initial: int
    lk_points_final: int
    lk_points_lost: int
    lk_points_added: int
    seconds: float
    stamps_s: tuple[float, ...] = ()
    signals: dict[str, tuple[float, ...]] = field(default_factory=dict)


def run_tactile_task(
    path: str | Path, name: str, params: TactileParams, *, single_thread: bool = False
) -> TactileRun | Skipped:
    """Track one sequence and score it against its ``trajectory.csv`` (a dataset runner)."""
    from gripsight.sources.sequence import SequenceSource
    from gripsight.tactile.tracker import TactileTracker

    if single_thread:
        cv2.setNumThreads(1)
    start = time.perf_counter()
    trajectory_path = Path(path) / TRAJECTORY_FILE
    if not trajectory_path.is_file():
        return Skipped(name, f"no {TRAJECTORY_FILE} beside sequence.json")
    evaluation = params.evaluation
    try:
        trajectory = read_trajectory(trajectory_path)
        truth_at_samples = trajectory_signals(
            trajectory,
            euler_sequence=evaluation.euler_sequence,
            frame_rotation=np.reshape(evaluation.frame_rotation, (3, 3)),
        )
        source = SequenceSource(path)
        fps = source.info.fps
        tracker = TactileTracker(params)
        events: list[TactileEvent] = []
        lost = added = 0
        initial = 0
        for frame in source:
            analysis = tracker.analyse(frame)
            events.append(analysis.event)
            if analysis.lk is not None:
                lost += analysis.lk.lost
                added += analysis.lk.added
                if frame.index == tracker.reference_index:
                    initial = len(analysis.lk)
        if not events:
            return Skipped(name, "no frames")
        estimates = tactile_signals(events)
        truth = {
            key: resample_signal(trajectory.stamps_s, values, estimates["stamp_s"])
            for key, values in truth_at_samples.items()
        }
        correlations = correlate_pairs(
            estimates,
            truth,
            pairs=evaluation.pairs,
            sample_rate_hz=fps,
            max_lag_s=evaluation.max_lag_s,
        )
    except (GripsightError, cv2.error, OSError) as err:
        return Skipped(name, str(err))
    named = {n for pair in evaluation.pairs for n in pair.removeprefix("-").split(":")}
    signals = {n: tuple(map(float, {**estimates, **truth}[n])) for n in sorted(named)}
    return TactileRun(
        sequence=name,
        path=str(path),
        fps=fps,
        frames=len(events),
        correlations=correlations,
        lk_points_initial=initial,
        lk_points_final=events[-1].lk_points or 0,
        lk_points_lost=lost,
        lk_points_added=added,
        seconds=time.perf_counter() - start,
        stamps_s=tuple(map(float, estimates["stamp_s"])),
        signals=signals,
    )


def _mean(values: list[float]) -> float | None:
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def summarise_tactile(
    runs: Sequence[TactileRun], skipped: Sequence[Skipped], config: Config, *, seconds: float
) -> dict[str, Any]:
    """The evaluation as a JSON-ready dict.

    Keys: ``task`` (``"tactile"``), ``sequences``, ``skipped``, ``pairs`` (per pair the
    mean over sequences of ``rho``, ``rho_at_best_lag`` and ``best_lag_s``; S1 §3
    reports averaged correlations), ``per_sequence``, ``config``, ``seconds``,
    ``frames``.
    """
    runs = sorted(runs, key=lambda r: r.sequence)
    pairs: dict[str, dict[str, Any]] = {}
    for pair in config.tactile.evaluation.pairs:
        scored = [r.correlations[pair] for r in runs if pair in r.correlations]
        pairs[pair] = {
            "sequences": sum(1 for c in scored if np.isfinite(c.rho)),
            "rho": _mean([c.rho for c in scored]),
            "rho_at_best_lag": _mean([c.rho_at_best_lag for c in scored]),
            "best_lag_s": _mean([c.best_lag_s for c in scored]),
        }
    return {
        "task": "tactile",
        "sequences": len(runs),
        "skipped": [{"sequence": s.sequence, "reason": s.reason} for s in skipped],
        "pairs": pairs,
        "per_sequence": [
            {
                "sequence": r.sequence,
                "frames": r.frames,
                "lk_points_initial": r.lk_points_initial,
                "lk_points_final": r.lk_points_final,
                "lk_points_lost": r.lk_points_lost,
                "lk_points_added": r.lk_points_added,
                "correlations": {k: c.to_dict() for k, c in r.correlations.items()},
            }
            for r in runs
        ],
        "config": config_to_dict(config),
        "seconds": seconds,
        "frames": sum(r.frames for r in runs),
    }
