"""Stabilisation of an external camera on the gripper by template matching (S0 §2.4)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import StabiliseParams
from gripsight.errors import InputError
from gripsight.frames import Frame
from gripsight.slip.temporal import StreamingLowpass

__all__ = ["template_box", "match_template", "shift_image", "Stabiliser"]


def template_box(
    shape: tuple[int, int], *, params: StabiliseParams = StabiliseParams()
) -> tuple[int, int, int, int]:
    """The template ``(x, y, width, height)`` on the first frame, clipped to the image.

    ``params.template_box_px`` when given, else a square of ``params.template_size_px``
    centred horizontally at the image bottom (where a head camera sees the arm enter).
    """
    height, width = shape
    if params.template_box_px:
        x, y, w, h = (int(v) for v in params.template_box_px)
    else:
        w = h = min(params.template_size_px, width, height)
        x, y = (width - w) // 2, height - h
    if w <= 0 or h <= 0 or x < 0 or y < 0 or x + w > width or y + h > height:
        raise InputError(
            f"slip.stabilise.template_box_px: expected a box inside the {width}x{height} "
            f"image, got [{x}, {y}, {w}, {h}]"
        )
    return x, y, w, h


def match_template(
    grey: NDArray[np.uint8],
    template: NDArray[np.uint8],
    around_xy: tuple[int, int],
    *,
    search_margin_px: int,
) -> tuple[int, int, float]:
    """Where ``template`` best matches ``grey`` near ``around_xy`` (its last top-left).

    Returns
    -------
    (x, y, score) : (int, int, float)
        Top-left corner of the best match in pixels and its normalised correlation.
    """
    th, tw = template.shape
    height, width = grey.shape
    x0 = max(0, around_xy[0] - search_margin_px)
    y0 = max(0, around_xy[1] - search_margin_px)
    x1 = min(width, around_xy[0] + tw + search_margin_px)
    y1 = min(height, around_xy[1] + th + search_margin_px)
    window = grey[y0:y1, x0:x1]
    scores = cv2.matchTemplate(window, template, cv2.TM_CCOEFF_NORMED)
    _, best, _, (bx, by) = cv2.minMaxLoc(scores)
    return x0 + int(bx), y0 + int(by), float(best)


def shift_image(
    image: NDArray[np.generic], dx_px: float, dy_px: float, *, nearest: bool = False
) -> NDArray[np.generic]:
    """Translate ``image`` by ``(dx_px, dy_px)``; uncovered pixels become 0 (NaN for float)."""
    matrix = np.array([[1.0, 0.0, dx_px], [0.0, 1.0, dy_px]], dtype=np.float64)
    border = float("nan") if np.issubdtype(image.dtype, np.floating) else 0.0
    flags = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
    out = cv2.warpAffine(
        np.asarray(image),
        matrix,
        (image.shape[1], image.shape[0]),
        flags=flags,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=border,
    )
    return np.asarray(out, dtype=image.dtype)


@dataclass(frozen=True)
class StabiliserState:
    """Where the gripper template is now relative to the first frame, in pixels."""

    offset_px: tuple[float, float]
    raw_offset_px: tuple[int, int]
    score: float


class Stabiliser:
    """Keeps the gripper still in the image: tracks a template of it and shifts frames back.

    The template is cut from the first frame. Each frame's match offset is low-pass
    filtered (S0 §2.4: second-order Butterworth, 10 Hz at 1000 Hz) to remove the
    one-pixel rounding jitter of template matching, then the frame is shifted by minus
    that offset.
    """

    def __init__(self, params: StabiliseParams = StabiliseParams()) -> None:
        self.params = params
        self._filter = StreamingLowpass(params.filter, channels=2)
        self._template: NDArray[np.uint8] | None = None
        self._origin: tuple[int, int] = (0, 0)
        self._last: tuple[int, int] = (0, 0)
        self.state: StabiliserState | None = None

    def reset(self) -> None:
        """Forget the template; the next frame becomes the reference."""
        self._filter.reset()
        self._template = None
        self.state = None

    def update(self, frame: Frame, grey: NDArray[np.uint8]) -> tuple[Frame, NDArray[np.uint8]]:
        """Return the stabilised frame and its grey image."""
        if self._template is None:
            x, y, w, h = template_box(grey.shape[:2], params=self.params)
            self._template = grey[y : y + h, x : x + w].copy()
            self._origin = self._last = (x, y)
        x, y, score = match_template(
            grey, self._template, self._last, search_margin_px=self.params.search_margin_px
        )
        self._last = (x, y)
        raw = (x - self._origin[0], y - self._origin[1])
        dx, dy = raw
        if self.params.filter.enabled:
            dx, dy = self._filter.step(np.array(raw, dtype=np.float64))
        self.state = StabiliserState((float(dx), float(dy)), raw, score)
        if dx == 0.0 and dy == 0.0:
            return frame, grey
        colour = shift_image(frame.colour, -dx, -dy)
        depth = None
        if frame.depth is not None:
            depth = shift_image(frame.depth, -dx, -dy, nearest=True)
        moved = Frame(
            colour=np.asarray(colour, dtype=np.uint8),
            depth=None if depth is None else np.asarray(depth, dtype=np.float32),
            stamp_s=frame.stamp_s,
            index=frame.index,
            gripper=frame.gripper,
            labels=frame.labels,
        )
        return moved, np.asarray(shift_image(grey, -dx, -dy), dtype=np.uint8)
