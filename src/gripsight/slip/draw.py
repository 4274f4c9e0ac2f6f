"""Pictures of what the slip detector sees (S0 Fig. 6). Drawing returns new images."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.frames import Frame
from gripsight.slip.detector import SlipAnalysis

__all__ = ["flow_to_hsv", "draw_slip"]

_RED = (230, 40, 40)
_GREEN = (40, 200, 60)
_YELLOW = (240, 210, 40)
_GREY = (160, 160, 160)


def flow_to_hsv(flow: NDArray[np.float32], *, max_magnitude_px: float | None = None) -> NDArray[
    np.uint8
]:
    """Colour-code a flow field: hue = direction, value = magnitude (S0 Fig. 6).

    Hue follows OpenCV's convention: 0° (right) red, 90° (down) green, 180° (left) cyan,
    270° (up) blue-violet. Returns an RGB ``(H, W, 3)`` uint8 image.
    """
    magnitude, angle = cv2.cartToPolar(flow[..., 0], flow[..., 1], angleInDegrees=True)
    scale = max_magnitude_px or float(np.percentile(magnitude, 99)) or 1.0
    hsv = np.zeros((*flow.shape[:2], 3), dtype=np.uint8)
    hsv[..., 0] = (angle / 2.0).astype(np.uint8)
    hsv[..., 1] = 255
    hsv[..., 2] = np.clip(magnitude / scale * 255.0, 0, 255).astype(np.uint8)
    return np.asarray(cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB), dtype=np.uint8)


def draw_slip(frame: Frame, analysis: SlipAnalysis, *, threshold_px: float) -> NDArray[np.uint8]:
    """Side by side: the frame with the object ellipse and slip arrow, and the flow panel.

    Returns an RGB ``(H, 2W, 3)`` uint8 image; ``frame`` is not changed.
    """
    left = frame.colour.copy()
    height, width = left.shape[:2]
    event = analysis.event
    obj = analysis.object
    if obj is not None:
        for x in obj.finger_x_px:
            if x is not None:
                cv2.line(left, (round(x), 0), (round(x), height - 1), _GREY, 1)
        if obj.ellipse is not None:
            colour = _RED if event.slip else _GREEN
            cv2.ellipse(left, obj.ellipse.as_cv(), colour, 2)
    if event.slip and event.direction_deg is not None and obj is not None and obj.mask is not None:
        # From the centre of the visible object (a half-dome's centre is on the border).
        ys, xs = np.nonzero(obj.mask)
        cx, cy = float(xs.mean()), float(ys.mean())
        length = min(width, height) * 0.2
        rad = np.radians(event.direction_deg)
        tip = (round(cx + length * np.cos(rad)), round(cy + length * np.sin(rad)))
        cv2.arrowedLine(left, (round(cx), round(cy)), tip, _RED, 4, tipLength=0.25)
    label = "SLIP" if event.slip else ("no slip" if event.valid else event.reason or "")
    text = f"#{event.frame} {label}"
    if event.magnitude_px is not None:
        text += f"  {event.magnitude_px:.2f}/{threshold_px:.2f} px"
    if event.layer is not None:
        text += f"  layer {event.layer}"
    cv2.rectangle(left, (0, 0), (width, 28), (0, 0, 0), -1)
    cv2.putText(left, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, _YELLOW, 1, cv2.LINE_AA)

    right = np.zeros_like(left)
    if analysis.flow is not None and analysis.flow_box is not None:
        panel = flow_to_hsv(analysis.flow, max_magnitude_px=max(2.0 * threshold_px, 1e-3))
        x, y, w, h = (round(v / analysis.flow_scale) for v in analysis.flow_box)
        w, h = min(w, width - x), min(h, height - y)
        if panel.shape[:2] != (h, w):
            panel = np.asarray(cv2.resize(panel, (w, h), interpolation=cv2.INTER_NEAREST))
        right[y : y + h, x : x + w] = panel
    cv2.putText(
        right, "flow: hue = direction, brightness = magnitude", (8, 20),
        cv2.FONT_HERSHEY_SIMPLEX, 0.5, (220, 220, 220), 1, cv2.LINE_AA,
    )
    return np.hstack((left, right))
