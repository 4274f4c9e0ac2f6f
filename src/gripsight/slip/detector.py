"""The S0 slip detector: per-frame analysis as pure functions, and a streaming holder."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import FlowParams, SlipParams
from gripsight.errors import InputError
from gripsight.events import SlipEvent
from gripsight.frames import CameraPlacement, Frame
from gripsight.slip.background import FingerModel, mask_outside_fingers, remove_background
from gripsight.slip.flow import compute_flow, to_grey
from gripsight.slip.masks import Ellipse, clean_mask, ellipse_mask, fit_object_ellipse
from gripsight.slip.stabilise import Stabiliser
from gripsight.slip.temporal import StreamingLowpass
from gripsight.slip.voting import (
    Direction,
    Vote,
    is_horizontal,
    sample_pixels,
    vote_and_direction,
)

__all__ = [
    "ObjectMask",
    "LayerResult",
    "SlipAnalysis",
    "find_object",
    "mask_box",
    "analyse_layer",
    "SlipDetector",
]

Box = tuple[int, int, int, int]

#: OpenCV's DIS optical flow refuses images narrower or lower than this (pixels).
DIS_MIN_SIDE_PX = 12


@dataclass(frozen=True, kw_only=True)
class ObjectMask:
    """Where the grasped object is on one frame.

    ``mask`` is None and ``reason`` says why when no object is found. ``ellipse`` is
    None too when the mask was given by another stage (``object_mask``).
    """

    ellipse: Ellipse | None
    mask: NDArray[np.bool_] | None
    finger_x_px: tuple[float | None, float | None]
    reason: str | None = None


def find_object(
    frame: Frame, *, params: SlipParams = SlipParams(), fingers: FingerModel | None = None
) -> ObjectMask:
    """Depth background removal, finger mask, morphology and ellipse (S0 §2.2).

    Parameters
    ----------
    frame : Frame
        A frame without depth is judged on the whole image when
        ``params.background.missing_depth == "whole-frame"`` (the default), else gives
        ``reason="no depth"``.
    params : SlipParams
    fingers : FingerModel or None
        Built from ``params.fingers`` when None. The finger mask is skipped without
        calibration or without gripper readings on the frame.

    Returns
    -------
    ObjectMask
        ``reason="no depth readings"`` when the depth image holds no reading at all (every
        pixel 0 or NaN: it carries no information, so it is not judged, even with
        ``no_reading_as_near``), ``"nothing within range: ..."`` when no reading is
        nearer than ``max_depth_m`` and no pixel counts as near.
    """
    if frame.depth is not None:
        near = remove_background(frame.depth, params=params.background)
        empty = _empty_depth(frame.depth, near, params.background.max_depth_m)
        if empty is not None:
            return ObjectMask(ellipse=None, mask=None, finger_x_px=(None, None), reason=empty)
    elif params.background.missing_depth == "whole-frame":
        near = np.ones(frame.colour.shape[:2], dtype=bool)
    else:
        return ObjectMask(ellipse=None, mask=None, finger_x_px=(None, None), reason="no depth")
    model = fingers if fingers is not None else FingerModel.from_params(params.fingers)
    finger_x: tuple[float | None, float | None] = (None, None)
    if model.calibrated and frame.gripper is not None:
        finger_x = model.positions_px(frame.gripper)
        near = mask_outside_fingers(near, *finger_x)
    cleaned = clean_mask(near, params=params.morphology)
    ellipse = fit_object_ellipse(cleaned, params=params.ellipse)
    if ellipse is None:
        return ObjectMask(ellipse=None, mask=None, finger_x_px=finger_x, reason="no object pixels")
    mask = ellipse_mask(ellipse, cleaned.shape)
    if not mask.any():
        return ObjectMask(ellipse=None, mask=None, finger_x_px=finger_x, reason="no object pixels")
    return ObjectMask(ellipse=ellipse, mask=mask, finger_x_px=finger_x)


def _empty_depth(
    depth_m: NDArray[np.float32], near: NDArray[np.bool_], max_depth_m: float
) -> str | None:
    """Why a depth image gives nothing to judge, or None when it does."""
    if near.any() and not near.all():
        return None  # some near, some not: there are readings
    with np.errstate(invalid="ignore"):
        if not np.any(depth_m > 0):  # False for NaN: no reading
            return "no depth readings"
    if not near.any():
        return f"nothing within range: no depth reading nearer than {max_depth_m:g} m"
    return None


def mask_box(mask: NDArray[np.bool_], *, params: FlowParams = FlowParams()) -> Box:
    """The region flow is computed on: the mask's bounding box grown by the margin.

    The full frame when ``params.crop_to_mask`` is false. Returns ``(x, y, w, h)``.
    """
    height, width = mask.shape
    if not params.crop_to_mask:
        return 0, 0, width, height
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    m = params.crop_margin_px
    x0, x1 = max(0, int(cols[0]) - m), min(width, int(cols[-1]) + 1 + m)
    y0, y1 = max(0, int(rows[0]) - m), min(height, int(rows[-1]) + 1 + m)
    return x0, y0, x1 - x0, y1 - y0


def analyse_layer(
    previous: NDArray[np.uint8],
    current: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    *,
    params: SlipParams = SlipParams(),
    box: Box | None = None,
) -> tuple[Vote, Direction | None, NDArray[np.float32]]:
    """Flow between two grey frames under one mask, its majority vote and its direction.

    Both frames are masked with the same (the current frame's) mask, as in S0 §2.2.

    Parameters
    ----------
    previous, current : ndarray, shape (H, W), uint8
        Grey frames.
    mask : ndarray, shape (H, W), bool
        Object mask of the current frame.
    params : SlipParams
    box : (x, y, w, h) or None
        Region to compute flow on (see :func:`mask_box`); the full frame when None.

    Returns
    -------
    vote : Vote
    direction : Direction or None
    flow : ndarray, shape (h, w, 2), float32
        Flow inside ``box``, zero outside the mask.

    References
    ----------
    S0 §2.3, Algorithms 1 and 2.
    """
    scale = params.flow.scale
    if scale != 1.0:
        previous, current = shrink(previous, scale), shrink(current, scale)
        mask = shrink_mask(mask, scale)
        if box is not None:
            box = mask_box(mask, params=params.flow)
    x, y, w, h = box if box is not None else (0, 0, mask.shape[1], mask.shape[0])
    region = _Region.of(mask[y : y + h, x : x + w], (x, y, w, h), params.vote_pixels)
    vote, direction, flow = _vote_on_flow(
        region.masked(previous), region.masked(current), region, params
    )
    return vote, direction, _full_size_flow(flow, region, params.flow.scale)


def shrink(grey: NDArray[np.uint8], scale: float) -> NDArray[np.uint8]:
    """``grey`` resized by ``scale`` (area averaging); itself when ``scale`` is 1."""
    if scale == 1.0:
        return grey
    size = (max(1, round(grey.shape[1] * scale)), max(1, round(grey.shape[0] * scale)))
    return np.asarray(cv2.resize(grey, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)


def shrink_mask(mask: NDArray[np.bool_], scale: float) -> NDArray[np.bool_]:
    """``mask`` resized by ``scale`` (nearest neighbour); itself when ``scale`` is 1."""
    if scale == 1.0:
        return mask
    size = (max(1, round(mask.shape[1] * scale)), max(1, round(mask.shape[0] * scale)))
    small = cv2.resize(mask.view(np.uint8), size, interpolation=cv2.INTER_NEAREST)
    return np.asarray(small, dtype=bool)


@dataclass(frozen=True)
class _Region:
    """The flow region of one frame, shared by every layer: box, mask in it, its pixels.

    ``index`` holds the flat indices (in the box) of the pixels that vote: every mask
    pixel, or ``vote_pixels`` of them on a regular stride (:func:`sample_pixels`);
    ``pixels`` counts the mask's pixels.
    """

    box: Box
    mask: NDArray[np.bool_]
    mask_u8: NDArray[np.uint8]
    index: NDArray[np.intp]
    pixels: int

    @classmethod
    def of(cls, mask: NDArray[np.bool_], box: Box, vote_pixels: int) -> _Region:
        every = np.flatnonzero(mask)
        index = sample_pixels(every, vote_pixels=vote_pixels)
        return cls(box, mask, mask.view(np.uint8), index, int(every.size))

    def masked(self, grey: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """``grey`` cut to the box, zero outside the mask."""
        x, y, w, h = self.box
        return np.asarray(
            cv2.bitwise_and(grey[y : y + h, x : x + w], self.mask_u8 * np.uint8(255)),
            dtype=np.uint8,
        )


def _vote_on_flow(
    prev: NDArray[np.uint8], curr: NDArray[np.uint8], region: _Region, params: SlipParams
) -> tuple[Vote, Direction | None, NDArray[np.float32]]:
    """Vote and direction of the flow from ``prev`` to ``curr`` (both cut and masked).

    The flow is returned as computed: at the working scale, not zeroed outside the mask
    (see :func:`_full_size_flow`).
    """
    flow = compute_flow(prev, curr, params=params.flow)
    # Gather (dx, dy) pairs as one 8-byte item each: far cheaper than row indexing.
    inside = flow.reshape(-1).view(np.complex64)[region.index].view(np.float32).reshape(-1, 2)
    if params.flow.scale != 1.0:
        inside *= np.float32(1.0 / params.flow.scale)  # in full-size pixels
    vote, direction = vote_and_direction(
        inside,
        majority=params.majority,
        min_magnitude_px=params.min_magnitude_px,
        max_pixels=params.direction_pixels,
        population=region.pixels if region.index.size < region.pixels else None,
    )
    return vote, direction, flow


def _full_size_flow(
    flow: NDArray[np.float32], region: _Region, scale: float
) -> NDArray[np.float32]:
    """``flow`` in full-size pixels and zero outside the mask."""
    if scale != 1.0:
        flow *= np.float32(1.0 / scale)
    return np.asarray(cv2.bitwise_and(flow, flow, mask=region.mask_u8), dtype=np.float32)


def _grow_box(box: Box, min_side_px: int, shape: tuple[int, int]) -> Box:
    """``box`` widened (and heightened) to ``min_side_px`` where the image allows."""
    x, y, w, h = box
    height, width = shape
    if w < min_side_px:
        w = min(min_side_px, width)
        x = max(0, min(x, width - w))
    if h < min_side_px:
        h = min(min_side_px, height)
        y = max(0, min(y, height - h))
    return x, y, w, h


def _given_object(mask: NDArray[np.bool_], shape: tuple[int, ...]) -> ObjectMask:
    if mask.shape != shape or mask.dtype != np.bool_:
        raise InputError(
            f"object_mask: expected a bool array of shape {shape} like the frame, "
            f"got {mask.dtype} {mask.shape}"
        )
    if not mask.any():
        return ObjectMask(
            ellipse=None, mask=None, finger_x_px=(None, None), reason="no object pixels"
        )
    return ObjectMask(ellipse=None, mask=mask, finger_x_px=(None, None))


@dataclass(frozen=True, kw_only=True)
class LayerResult:
    """One temporal layer on one frame.

    ``magnitude_px`` is the vote's magnitude after the Butterworth filter (layers beyond
    the first, S0 §2.3.5); ``raw_magnitude_px`` before it.
    """

    distance: int
    raw_magnitude_px: float
    magnitude_px: float
    voters: int
    direction: Direction | None
    horizontal: bool
    fired: bool


@dataclass(frozen=True, kw_only=True)
class SlipAnalysis:
    """Everything the detector saw on one frame: the event and what led to it."""

    event: SlipEvent
    object: ObjectMask | None
    layers: tuple[LayerResult, ...]
    #: Flow of the decisive layer (or the first layer) inside ``flow_box``, in full-size
    #: pixels; ``flow_box`` is on the frames resized by ``flow_scale``.
    flow: NDArray[np.float32] | None
    flow_box: Box | None
    flow_scale: float = 1.0


class SlipDetector:
    """Streaming S0 slip detector: feed frames in order, get one :class:`SlipEvent` each.

    Holds only state: the last ``max(layers)`` grey frames, one low-pass filter per extra
    layer, and the stabiliser for an external camera. All computation is in the pure
    functions of this package. A frame of another size than the one before starts the
    stream again (as :meth:`reset`): its event is not valid, with the reason "frame size
    changed from WxH to WxH".

    Parameters
    ----------
    params : SlipParams
    camera : {"eye-in-hand", "external"}
        With ``params.stabilise.mode == "auto"``, an external camera is stabilised on the
        gripper by template matching (S0 §2.4).

    Examples
    --------
    >>> detector = SlipDetector()
    >>> for frame in source:            # doctest: +SKIP
    ...     event = detector.update(frame)
    """

    def __init__(
        self, params: SlipParams = SlipParams(), *, camera: CameraPlacement = "eye-in-hand"
    ) -> None:
        self.params = params
        self._fingers = FingerModel.from_params(params.fingers)
        mode = params.stabilise.mode
        stabilise = mode == "on" or (mode == "auto" and camera == "external")
        self._stabiliser = Stabiliser(params.stabilise) if stabilise else None
        self._history: deque[NDArray[np.uint8]] = deque(maxlen=max(params.layers))
        self._filters = {d: StreamingLowpass(params.filter) for d in params.layers if d > 1}
        self._last_input: dict[int, float] = {}
        self._size: tuple[int, int] | None = None

    def reset(self) -> None:
        """Forget every past frame (call between grasps)."""
        self._size = None
        self._history.clear()
        self._reset_filters()
        if self._stabiliser is not None:
            self._stabiliser.reset()

    def _reset_filters(self) -> None:
        for f in self._filters.values():
            f.reset()
        self._last_input.clear()

    def _hold_filter(self, distance: int) -> None:
        """Step a skipped layer's filter with its last input, so it keeps time."""
        lowpass = self._filters.get(distance)
        if lowpass is not None and self.params.filter.enabled and distance in self._last_input:
            lowpass.step(self._last_input[distance])

    def update(self, frame: Frame, *, object_mask: NDArray[np.bool_] | None = None) -> SlipEvent:
        """Judge ``frame`` against the frames before it (see :meth:`analyse`)."""
        return self.analyse(frame, object_mask=object_mask).event

    def analyse(
        self, frame: Frame, *, object_mask: NDArray[np.bool_] | None = None
    ) -> SlipAnalysis:
        """Like :meth:`update`, also returning the masks, per-layer results and flow.

        Parameters
        ----------
        frame : Frame
        object_mask : ndarray, shape (H, W), bool, or None
            Where the object is, found by another stage (the grasp monitor's object
            between the fingers, for a head camera); replaces S0's depth, finger and
            ellipse masks for this frame. None: S0's masks (S0 §2.2).
        """
        params = self.params
        # A frame of another size cannot be compared with the ones before it: the
        # stream starts again from this frame.
        size = (frame.height, frame.width)
        first = "first frame"
        if self._size is not None and size != self._size:
            first = (
                f"frame size changed from {self._size[1]}x{self._size[0]} to {size[1]}x{size[0]}"
            )
            self.reset()
        self._size = size
        grey = to_grey(frame.colour)
        if self._stabiliser is not None:
            frame, grey = self._stabiliser.update(frame, grey)
        scale = params.flow.scale
        grey = shrink(grey, scale)  # flow runs at this size; history keeps it
        history = list(self._history)
        self._history.append(grey)
        if object_mask is None:
            obj = find_object(frame, params=params, fingers=self._fingers)
        else:
            obj = _given_object(object_mask, frame.colour.shape[:2])
        if not history:
            return self._invalid(frame, first, obj)
        if obj.mask is None:
            self._reset_filters()
            return self._invalid(frame, obj.reason or "no object pixels", obj)
        mask = shrink_mask(obj.mask, scale)
        if not mask.any():
            self._reset_filters()
            return self._invalid(frame, "no object pixels", obj)
        box = mask_box(mask, params=params.flow)
        if params.flow.method == "dis":
            box = _grow_box(box, DIS_MIN_SIDE_PX, (int(mask.shape[0]), int(mask.shape[1])))
            if min(box[2], box[3]) < DIS_MIN_SIDE_PX:
                self._reset_filters()
                return self._invalid(
                    frame,
                    f"frame too small for DIS flow ({grey.shape[1]}x{grey.shape[0]} px, "
                    f"needs {DIS_MIN_SIDE_PX}x{DIS_MIN_SIDE_PX})",
                    obj,
                )
        x, y, w, h = box
        region = _Region.of(mask[y : y + h, x : x + w], box, params.vote_pixels)
        current = region.masked(grey)  # once per frame, shared by every layer
        layers: list[LayerResult] = []
        flows: dict[int, NDArray[np.float32]] = {}
        for distance in params.layers:
            if distance > len(history):
                continue
            if params.early_stop and layers and layers[-1].fired:
                self._hold_filter(distance)
                continue
            vote, direction, flow = _vote_on_flow(
                region.masked(history[-distance]), current, region, params
            )
            flows[distance] = flow
            magnitude = vote.magnitude_px
            lowpass = self._filters.get(distance)
            if lowpass is not None and params.filter.enabled:
                self._last_input[distance] = magnitude
                magnitude = float(lowpass.step(magnitude)[0])
            horizontal = direction is not None and is_horizontal(
                direction.axis_deg if params.horizontal_test == "axis" else direction.direction_deg,
                params.horizontal_band_deg,
            )
            fired = (
                vote.voters > 0
                and direction is not None
                and not horizontal
                and magnitude > params.threshold_px
            )
            layers.append(
                LayerResult(
                    distance=distance,
                    raw_magnitude_px=vote.magnitude_px,
                    magnitude_px=magnitude,
                    voters=vote.voters,
                    direction=direction,
                    horizontal=horizontal,
                    fired=fired,
                )
            )
        eligible = [r for r in layers if r.direction is not None and not r.horizontal]
        strongest = max(layers, key=lambda r: r.magnitude_px)
        decisive = max(eligible, key=lambda r: r.magnitude_px) if eligible else strongest
        slip = bool(eligible) and decisive.fired
        event = SlipEvent(
            frame=frame.index,
            stamp_s=frame.stamp_s,
            slip=slip,
            magnitude_px=decisive.magnitude_px if eligible else 0.0,
            direction_deg=(
                None if decisive.direction is None else decisive.direction.direction_deg
            ),
            layer=decisive.distance if slip else None,
            valid=True,
        )
        flow = _full_size_flow(flows[decisive.distance], region, scale)
        return SlipAnalysis(
            event=event, object=obj, layers=tuple(layers), flow=flow, flow_box=box, flow_scale=scale
        )

    def _invalid(self, frame: Frame, reason: str, obj: ObjectMask | None) -> SlipAnalysis:
        return SlipAnalysis(
            event=SlipEvent.invalid(frame.index, frame.stamp_s, reason),
            object=obj,
            layers=(),
            flow=None,
            flow_box=None,
        )
