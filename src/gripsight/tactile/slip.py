"""Slip from a tactile marker field: the markers' coherent motion over a short window.

An object that slides over the skin drags the markers inside the contact with it, all
the same way; one that is held and shaken moves them too, but back and forth. The score
of a frame is the length of the median displacement of the tracked markers (the
Lucas-Kanade corners of :mod:`gripsight.tactile.lk`) over the last ``window_frames``
frames: the coherent speed of the marker field, in pixels per window. It is reported as
the ``magnitude_px`` of a :class:`~gripsight.events.SlipEvent`, so the slip evaluation
(per-frame scores, exact threshold search) runs on tactile sequences unchanged: a
sequence slips when any frame's score exceeds ``threshold_px``.

This is *gripsight*'s, not S1's: S1 tracks a pillow's motion and has no slip. What it
gives on real GelSight clips is measured in ``docs/tactile.md``.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import NDArray

from gripsight.config import TactileParams
from gripsight.events import SlipEvent
from gripsight.frames import Frame
from gripsight.tactile.lk import PointTracks
from gripsight.tactile.tracker import TactileTracker

__all__ = ["coherent_motion", "TactileSlipDetector", "MIN_COMMON_POINTS"]

#: Fewer markers seen in both frames than this: the frame is not judged (*gripsight*).
MIN_COMMON_POINTS = 5


def coherent_motion(earlier: PointTracks, later: PointTracks) -> tuple[float, float, int] | None:
    """Median displacement of the points tracked in both ``earlier`` and ``later``.

    Returns
    -------
    (magnitude_px, direction_deg, points) or None
        The length and direction (image coordinates, 0 = +x, 90 = +y) of the median
        displacement, and how many points it is over; None when fewer than
        :data:`MIN_COMMON_POINTS` points are in both.
    """
    _, a, b = np.intersect1d(earlier.ids, later.ids, assume_unique=True, return_indices=True)
    if len(a) < MIN_COMMON_POINTS:
        return None
    moved: NDArray[np.float64] = (later.current_xy[b] - earlier.current_xy[a]).astype(np.float64)
    dx, dy = np.median(moved, axis=0)
    return math.hypot(dx, dy), math.degrees(math.atan2(dy, dx)), len(a)


class TactileSlipDetector:
    """Per-frame slip scores of a tactile stream (see the module docstring).

    Parameters
    ----------
    params : TactileParams
        Preprocessing, Lucas-Kanade settings and ``slip`` (window and threshold).
    """

    def __init__(self, params: TactileParams = TactileParams()) -> None:
        self.params = params
        self._tracker = TactileTracker(params, methods=("lk",))
        self.reset()

    def reset(self) -> None:
        """Start a new stream."""
        self._tracker.reset()
        self._history: deque[PointTracks] = deque(maxlen=self.params.slip.window_frames + 1)

    def update(self, frame: Frame) -> SlipEvent:
        """Score ``frame``; ``magnitude_px`` is the coherent marker motion over the window."""
        analysis = self._tracker.analyse(frame)
        if analysis.lk is None:
            return SlipEvent.invalid(
                frame.index, frame.stamp_s, analysis.event.reason or "no points"
            )
        self._history.append(analysis.lk)
        if len(self._history) <= self.params.slip.window_frames:
            return SlipEvent.invalid(frame.index, frame.stamp_s, "first frames")
        motion = coherent_motion(self._history[0], self._history[-1])
        if motion is None:
            return SlipEvent.invalid(frame.index, frame.stamp_s, "too few markers")
        magnitude, direction, _ = motion
        fired = magnitude > self.params.slip.threshold_px
        return SlipEvent(
            frame=frame.index,
            stamp_s=frame.stamp_s,
            slip=fired,
            magnitude_px=magnitude,
            direction_deg=direction,
            layer=self.params.slip.window_frames if fired else None,
            valid=True,
        )
