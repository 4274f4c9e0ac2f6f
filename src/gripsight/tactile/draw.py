"""Pictures of the tactile trackers: the tracked points and their displacements (S1 Fig. 8)."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.tactile.tracker import TactileAnalysis

__all__ = ["draw_tactile"]

_LK_RGB = (255, 220, 0)  # corners and their tracks
_BLOB_RGB = (0, 200, 255)  # matched markers
_TEXT_RGB = (255, 255, 255)


def draw_tactile(
    colour: NDArray[np.uint8], analysis: TactileAnalysis, *, gain: float = 1.0
) -> NDArray[np.uint8]:
    """A new image: ``colour`` with the tracked points and their displacements drawn.

    Lucas-Kanade corners are dots with a line back to where they were in the reference
    frame (S1 Fig. 8: "the highlight dots represent the pins as corners ... the
    displacement of these corners is tracked and displayed"); matched blobs are circles.
    The first line of text gives the mean (LK) or median (blob) displacement.

    Parameters
    ----------
    colour : ndarray, shape (H, W, 3), uint8
        The frame, RGB.
    analysis : TactileAnalysis
    gain : float
        Lines are drawn ``gain`` times their length, to make small displacements visible.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
    """
    out = np.ascontiguousarray(colour.copy())
    scale = max(1, round(out.shape[1] / 320))
    if analysis.blob is not None:
        for x, y in analysis.blob.current_xy:
            cv2.circle(out, (int(round(x)), int(round(y))), 4 * scale, _BLOB_RGB, 1, cv2.LINE_AA)
    if analysis.lk is not None:
        for (x0, y0), (x1, y1) in zip(
            analysis.lk.reference_xy, analysis.lk.current_xy, strict=True
        ):
            tail = (int(round(x1 - gain * (x1 - x0))), int(round(y1 - gain * (y1 - y0))))
            head = (int(round(x1)), int(round(y1)))
            cv2.line(out, tail, head, _LK_RGB, 1, cv2.LINE_AA)
            cv2.circle(out, head, scale + 1, _LK_RGB, -1, cv2.LINE_AA)
    event = analysis.event
    parts = [f"frame {event.frame}"]
    if event.lk_dx_px is not None:
        parts.append(
            f"LK dx {event.lk_dx_px:+.2f} dy {event.lk_dy_px:+.2f} px ({event.lk_points} pts)"
        )
    if event.blob_dx_px is not None:
        parts.append(
            f"blob dx {event.blob_dx_px:+.2f} dy {event.blob_dy_px:+.2f} px ({event.blob_points})"
        )
    if event.brightness is not None:
        parts.append(f"brightness {event.brightness:.1f}")
    if not event.valid and event.reason:
        parts.append(event.reason)
    for i, text in enumerate(parts):
        y = (14 + 14 * i) * scale
        cv2.putText(
            out, text, (4, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4 * scale, (0, 0, 0), 3, cv2.LINE_AA
        )
        cv2.putText(
            out, text, (4, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4 * scale, _TEXT_RGB, 1, cv2.LINE_AA
        )
    return out
