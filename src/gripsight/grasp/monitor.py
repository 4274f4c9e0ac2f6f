"""The S2 grasp-status monitor: is the gripper holding an object? One pure step, one holder.

:func:`assess_grasp` runs S2 Algorithm 1 on one RGB-D frame; :class:`GraspMonitor`
feeds it frames in order and turns the results into :class:`GraspEvent` records.

Pipeline (S2 §3, Fig. 8):

1. RGB to Lab; pixels in the gripper's Lab range (:mod:`~gripsight.grasp.segment`);
2. depth edges and raw contact points (:mod:`~gripsight.grasp.edges`);
3. the contours that start at the image bottom (the arm), the Lab components on them
   (the gripper), the objects contained between the fingers and the contact points
   between the gripper and those objects (:mod:`~gripsight.grasp.contacts`); where
   no gripper is on those contours (``gripper_isolation = "both"``), or always
   (``"colour"``), the gripper is the largest gripper-coloured region
   (:func:`~gripsight.grasp.contacts.find_gripper_by_colour`);
4. the contact measured in metres along the gripper's boundary, where the object is at
   the gripper's depth (:func:`~gripsight.grasp.contacts.measure_contact`);
   ``held`` when it is at least ``min_contact_length_m`` (``contact_rule = "length"``)
   or, as S2, when at least ``min_contact_points`` contact pixels were found
   (``"points"``); with rule ``"length"``, where nothing with depth touches the
   gripper, a region of missing depth at least ``hole_min_width_m`` wide between the
   fingers is measured as an object at the gripper's depth (a transparent object,
   :func:`~gripsight.grasp.contacts.measure_hole_contact`);
5. a colour check: how far the gripper's median L lies from the middle of the
   calibrated L range;
6. :class:`GraspMonitor` only: the gripper's finger readings, where the frames have
   them (:mod:`~gripsight.grasp.closure`, ``grasp.closure.mode``: by default they
   decide, and the camera's verdict is reported beside them), then hysteresis over
   frames (``enter_frames``, ``leave_frames``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import GraspParams
from gripsight.errors import InputError
from gripsight.events import GraspEvent
from gripsight.frames import Frame, Intrinsics
from gripsight.grasp.closure import closure_of, fingers_on_object
from gripsight.grasp.contacts import (
    FingerObjects,
    Segmented,
    arm_contour,
    count_contacts,
    find_gripper_by_colour,
    grow_box,
    grow_to_follow,
    isolate_gripper,
    measure_contact,
    measure_hole_contact,
    objects_between_fingers,
    part_reaches_cut,
    reaches_cut,
)
from gripsight.grasp.edges import Box, any_depth, contact_points, depth_edges
from gripsight.grasp.segment import (
    check_colour,
    gripper_colour_by_table,
    segment_gripper_colour,
)

__all__ = ["GraspStatus", "GraspAnalysis", "assess_grasp", "at_frame_size", "GraspMonitor"]

BoolImage = NDArray[np.bool_]

_DEFAULT = GraspParams()


@dataclass(frozen=True, eq=False, kw_only=True)
class GraspStatus:
    """S2's verdict on one RGB-D frame, with the images that led to it.

    Every mask is bool, at the resolution the monitor worked on: every
    ``pixel_step``-th pixel of every ``pixel_step``-th row of the frame
    (:func:`at_frame_size` scales one to the frame's size); a mask is None when the
    frame stopped before it was computed (``valid`` is then False and ``reason`` says
    why).

    Parameters
    ----------
    held : bool
        The verdict: from :func:`assess_grasp`, this frame's own (``raw_held``); from
        :class:`GraspMonitor`, after hysteresis. False when not valid.
    contact_points : int
        Contact points between the gripper and the objects contained between its
        fingers (pixels at the monitor's resolution).
    gripper_pixels : int
        Pixels of the isolated gripper (at the monitor's resolution).
    valid : bool
    reason : str or None
        ``"no depth"``, ``"no depth readings"``, ``"no arm contour"`` or
        ``"no gripper pixels"`` when not valid; on a valid frame ``"gripper colour off
        calibration"`` when the colour check fails, else None.
    raw_held : bool
        This frame's own verdict. From :func:`assess_grasp`, the camera's:
        ``contact_length_m >= min_contact_length_m`` (rule ``"length"``) or
        ``contact_points >= min_contact_points`` (``"points"``); from
        :class:`GraspMonitor`, joined with the finger readings by
        ``grasp.closure.mode``.
    vision_held : bool
        The camera's own verdict on this frame (False when the camera could not judge
        it), whatever decided ``raw_held``.
    closure_held : bool or None
        :class:`GraspMonitor` only: the finger readings' verdict
        (:func:`~gripsight.grasp.closure.fingers_on_object`); None when the frame has no
        gripper reading or ``grasp.closure.mode = "ignore"``.
    contact_length_m : float
        Length of the gripper's boundary touching a contained object at the gripper's
        depth, metres.
    l_shift : float
        Median L of the gripper pixels less the middle of the calibrated L range, as a
        fraction of the range's half width (0 = as calibrated, +-1 = at a bound); NaN
        without gripper pixels.
    colour_ok : bool
        ``abs(l_shift) <= max_l_shift_fraction``.
    lab_mask : ndarray or None
        Gripper-coloured pixels (S2's ``LAB_segmented``), distractors included.
    edges : ndarray or None
        Depth edges, missing-depth borders included (``Edge_detection``).
    arm : ndarray or None
        Depth contours that start at the image bottom (``Arm_detection``).
    contact_map : ndarray or None
        Raw contact points between any two objects (S2 Fig. 6).
    gripper : ndarray or None
        The isolated gripper: Lab components on the arm contour.
    between : ndarray or None
        The gripper's convex hull less the gripper.
    objects : ndarray or None
        Objects contained between the fingers.
    contacts : ndarray or None
        The counted contact points.
    contact_boundary : ndarray or None
        The measured gripper boundary (:func:`~gripsight.grasp.contacts.measure_contact`).
    holes : ndarray or None
        Where the verdict rests on missing depth between the fingers (a transparent
        object, :func:`~gripsight.grasp.contacts.measure_hole_contact`): those regions;
        None otherwise. ``objects`` and ``contact_points`` hold only what has depth.
    pixel_step : int
        ``grasp.pixel_step``: the masks' pixel ``(i, j)`` is the frame's
        ``(i * pixel_step, j * pixel_step)``.

    References
    ----------
    S2 §3, Algorithm 1, Fig. 8 and 10.
    """

    held: bool
    contact_points: int
    gripper_pixels: int
    valid: bool
    reason: str | None = None
    raw_held: bool = False
    vision_held: bool = False
    closure_held: bool | None = None
    contact_length_m: float = 0.0
    l_shift: float = math.nan
    colour_ok: bool = True
    lab_mask: BoolImage | None = None
    edges: BoolImage | None = None
    arm: BoolImage | None = None
    contact_map: BoolImage | None = None
    gripper: BoolImage | None = None
    between: BoolImage | None = None
    objects: BoolImage | None = None
    contacts: BoolImage | None = None
    contact_boundary: BoolImage | None = None
    holes: BoolImage | None = None
    pixel_step: int = 1

    def event(self, frame: int, stamp_s: float) -> GraspEvent:
        """This status as the per-frame record of frame number ``frame``."""
        return GraspEvent(
            frame=frame,
            stamp_s=stamp_s,
            held=self.held,
            contact_points=self.contact_points,
            gripper_pixels=self.gripper_pixels,
            valid=self.valid,
            reason=self.reason,
        )


@dataclass(frozen=True, eq=False)
class GraspAnalysis:
    """The event of one frame and the status behind it.

    ``event.held`` and ``status.held`` are the verdict after hysteresis;
    ``status.raw_held`` is the frame's own, ``status.colour_ok`` / ``status.l_shift``
    the colour check.
    """

    event: GraspEvent
    status: GraspStatus

    @property
    def raw_held(self) -> bool:
        """This frame's own verdict, before hysteresis."""
        return self.status.raw_held

    @property
    def colour_ok(self) -> bool:
        """Whether the gripper's colour still looks like the calibration."""
        return self.status.colour_ok


def focal_length_px(width_px: int, intrinsics: Intrinsics | None, hfov_deg: float) -> float:
    """``intrinsics.fx``, or the focal length of a ``hfov_deg`` camera ``width_px`` wide.

    Examples
    --------
    >>> round(focal_length_px(640, None, 90.0), 1)
    320.0
    """
    if intrinsics is not None:
        return float(intrinsics.fx) * width_px / intrinsics.width
    return width_px / (2.0 * math.tan(math.radians(hfov_deg) / 2.0))


def _check_depth(depth: object, shape: tuple[int, ...]) -> NDArray[np.float32]:
    if not isinstance(depth, np.ndarray) or not np.issubdtype(depth.dtype, np.floating):
        got = getattr(depth, "dtype", type(depth).__name__)
        raise InputError(f"depth: expected a float array in metres, got {got}")
    if depth.shape != shape:
        raise InputError(f"depth: expected shape {shape} like colour, got {depth.shape}")
    return np.asarray(depth, dtype=np.float32)


def assess_grasp(
    colour: NDArray[np.uint8],
    depth: NDArray[np.floating] | None,
    *,
    params: GraspParams = _DEFAULT,
    intrinsics: Intrinsics | None = None,
) -> GraspStatus:
    """Is the gripper holding an object? S2 Algorithm 1 on one RGB-D frame.

    Parameters
    ----------
    colour : ndarray, shape (H, W, 3), uint8
        RGB image from a camera that sees the gripper, the arm entering from the image
        bottom (a robot's head camera).
    depth : ndarray, shape (H, W), float, or None
        Depth in metres registered to ``colour``; NaN or 0 where there is no reading.
        None: the frame is not valid (``reason="no depth"``).
    params : GraspParams
    intrinsics : Intrinsics or None
        The camera's, for contact lengths in metres (``fx``, scaled to the frame's
        width); None: a camera of ``params.assumed_hfov_deg``.

    Returns
    -------
    GraspStatus
        With ``params.full_frame_masks`` false, ``lab_mask`` and ``contact_map`` hold
        only the parts inside the arm contour's and the gripper's bounding boxes. With
        ``params.pixel_step`` above 1, the frame's every ``pixel_step``-th pixel of every
        ``pixel_step``-th row was judged, and the masks are at that resolution.

    Raises
    ------
    InputError
        ``colour`` is not ``(H, W, 3)`` uint8, or ``depth`` is not a float array of
        shape ``(H, W)``.

    References
    ----------
    S2 §3, Algorithm 1 and Fig. 8.

    Examples
    --------
    >>> from gripsight.synthetic.head import HeadScene, render_head_view
    >>> frame = render_head_view(HeadScene(grasp_frame=0), 0).frame
    >>> assess_grasp(frame.colour, frame.depth).held
    True
    """
    colour = check_colour(colour)
    if depth is None:
        return GraspStatus(
            held=False, contact_points=0, gripper_pixels=0, valid=False, reason="no depth"
        )
    depth32 = _check_depth(depth, colour.shape[:2])
    step = params.pixel_step
    if step == 1:
        return _assess(colour, depth32, params, intrinsics)
    status = _assess(
        np.ascontiguousarray(colour[::step, ::step]),
        np.ascontiguousarray(depth32[::step, ::step]),
        _at_step(params),
        intrinsics,
    )
    return replace(status, pixel_step=step)


def _at_step(params: GraspParams) -> GraspParams:
    """``params`` for the frame's every ``pixel_step``-th pixel: its pixel lengths
    divided by the step, its pixel counts by the step squared."""
    step = params.pixel_step
    area = step * step
    return replace(
        params,
        pixel_step=1,
        contact_radius_px=max(1, round(params.contact_radius_px / step)),
        bottom_margin_px=params.bottom_margin_px // step,
        min_object_pixels=max(1, math.ceil(params.min_object_pixels / area)),
        min_gripper_pixels=max(1, math.ceil(params.min_gripper_pixels / area)),
        search_step_px=max(1, params.search_step_px // step),
    )


def at_frame_size(mask: BoolImage, pixel_step: int, shape: tuple[int, ...]) -> BoolImage:
    """A mask of :class:`GraspStatus` (every ``pixel_step``-th pixel) at the frame's size.

    Each pixel stands for the ``pixel_step`` x ``pixel_step`` square it was sampled
    from.

    Parameters
    ----------
    mask : ndarray, shape (ceil(H / pixel_step), ceil(W / pixel_step)), bool
    pixel_step : int
        ``GraspStatus.pixel_step``.
    shape : tuple
        The frame's shape; its first two entries are ``(H, W)``.

    Returns
    -------
    ndarray, shape (H, W), bool

    Examples
    --------
    >>> m = np.array([[True, False], [False, False]])
    >>> at_frame_size(m, 2, (3, 4)).astype(int).tolist()
    [[1, 1, 0, 0], [1, 1, 0, 0], [0, 0, 0, 0]]
    """
    height, width = shape[:2]
    if pixel_step == 1:
        if mask.shape != (height, width):
            raise InputError(f"mask: expected shape {(height, width)}, got {mask.shape}")
        return mask
    expected = (-(-height // pixel_step), -(-width // pixel_step))
    if mask.shape != expected:
        raise InputError(
            f"mask: expected shape {expected} (every {pixel_step}th pixel of {(height, width)}), "
            f"got {mask.shape}"
        )
    big = cv2.resize(
        mask.view(np.uint8),
        (expected[1] * pixel_step, expected[0] * pixel_step),
        interpolation=cv2.INTER_NEAREST,
    )
    out: BoolImage = np.ascontiguousarray(np.asarray(big, dtype=np.uint8)[:height, :width]).view(
        np.bool_
    )
    return out


def _assess(
    colour: NDArray[np.uint8],
    depth32: NDArray[np.float32],
    params: GraspParams,
    intrinsics: Intrinsics | None,
) -> GraspStatus:
    """:func:`assess_grasp` on every pixel of checked images."""
    if params.gripper_isolation == "colour":
        return _assess_by_colour(colour, depth32, params, intrinsics)
    full = params.full_frame_masks
    normalised = params.calibration.chroma_normalised
    # For pictures, the whole frame's colour at once (mask and lightness).
    whole = (
        gripper_colour_by_table(colour, lab_range=params.gripper_lab, chroma_normalised=normalised)
        if full
        else None
    )
    lab_full = whole[0] if whole is not None else None
    cues = depth_edges(depth32, depth_threshold_m=params.depth_threshold_m)

    def contact_map(box: Box | None) -> BoolImage:
        return contact_points(
            cues,
            depth_threshold_m=params.depth_threshold_m,
            contact_threshold_m=params.contact_threshold_m,
            contact_radius_px=params.contact_radius_px,
            box=box,
        )

    def invalid(reason: str, arm: BoolImage | None = None) -> GraspStatus:
        raw = contact_map(None) if full else None
        return GraspStatus(
            held=False,
            contact_points=0,
            gripper_pixels=0,
            valid=False,
            reason=reason,
            lab_mask=lab_full,
            edges=cues.edges,
            arm=arm,
            contact_map=raw,
        )

    if not cues.valid.any():
        return invalid("no depth readings")
    arm, arm_box = arm_contour(cues.edges, bottom_margin_px=params.bottom_margin_px)
    fall_back = params.gripper_isolation == "both"
    if arm_box is None:
        if fall_back:
            return _assess_by_colour(colour, depth32, params, intrinsics)
        return invalid("no arm contour", arm)
    gripper, box, lab_mask, lightness, segmented = _find_gripper(
        colour, arm, arm_box, whole, params
    )
    gripper_pixels = int(np.count_nonzero(gripper))
    if fall_back and (box is None or gripper_pixels < params.min_gripper_pixels):
        # No gripper colour on the contours from the image bottom: by its colour alone
        # (the colour already segmented is not converted again).
        return _assess_by_colour(
            colour, depth32, params, intrinsics, Segmented(lab_mask, lightness, segmented)
        )
    if box is None or gripper_pixels < params.min_gripper_pixels:
        raw = contact_map(None) if full else None
        return GraspStatus(
            held=False,
            contact_points=0,
            gripper_pixels=gripper_pixels,
            valid=False,
            reason="no gripper pixels",
            lab_mask=lab_mask,
            edges=cues.edges,
            arm=arm,
            contact_map=raw,
            gripper=gripper,
        )
    raw = contact_map(None if full else grow_box(box, params.contact_radius_px, colour.shape))
    free = cues.valid & ~cues.edges & ~gripper
    found = objects_between_fingers(
        free,
        gripper,
        box,
        min_inside_fraction=params.min_inside_fraction,
        min_object_pixels=params.min_object_pixels,
    )
    points, count = count_contacts(
        raw, arm, gripper, found.objects, box, contact_radius_px=params.contact_radius_px
    )
    return _judged(
        depth32,
        gripper,
        box,
        found,
        points,
        count,
        lightness,
        params=params,
        fx_px=focal_length_px(colour.shape[1], intrinsics, params.assumed_hfov_deg),
        lab_mask=lab_mask,
        edges=cues.edges,
        arm=arm,
        contact_map=raw,
    )


def _judged(
    depth: NDArray[np.float32],
    gripper: BoolImage,
    box: Box,
    found: FingerObjects,
    points: BoolImage,
    count: int,
    lightness: NDArray[np.uint8],
    *,
    params: GraspParams,
    fx_px: float,
    lab_mask: BoolImage,
    edges: BoolImage,
    arm: BoolImage | None,
    contact_map: BoolImage,
) -> GraspStatus:
    """The valid frame's status: the contact measured, the held rule and the colour
    check applied to what the gripper isolation found (arrays of the same region)."""
    measured = measure_contact(
        depth,
        gripper,
        found.objects,
        box,
        fx_px=fx_px,
        contact_radius_px=params.contact_radius_px,
        max_contact_gap_m=params.max_contact_gap_m,
        gripper_depth_band_m=params.gripper_depth_band_m,
    )
    if params.contact_rule == "points":
        held = count >= params.min_contact_points
    else:
        held = measured.length_m >= params.min_contact_length_m
    holes: BoolImage | None = None
    if not held and params.contact_rule == "length" and params.hole_min_width_m > 0:
        # Nothing with depth touches the gripper: perhaps a transparent object does.
        seen_through = measure_hole_contact(
            depth,
            gripper,
            box,
            fx_px=fx_px,
            min_width_m=params.hole_min_width_m,
            min_inside_fraction=params.min_inside_fraction,
            min_object_pixels=params.min_object_pixels,
            contact_radius_px=params.contact_radius_px,
            max_contact_gap_m=params.max_contact_gap_m,
            gripper_depth_band_m=params.gripper_depth_band_m,
        )
        if seen_through.contact.length_m >= params.min_contact_length_m:
            held = True
            measured = seen_through.contact
            holes = seen_through.holes
    shift = _l_shift(lightness, gripper, box, params)
    colour_ok = not abs(shift) > params.max_l_shift_fraction
    return GraspStatus(
        held=held,
        contact_points=count,
        gripper_pixels=int(np.count_nonzero(gripper)),
        valid=True,
        reason=None if colour_ok else "gripper colour off calibration",
        raw_held=held,
        vision_held=held,
        contact_length_m=measured.length_m,
        l_shift=shift,
        colour_ok=colour_ok,
        lab_mask=lab_mask,
        edges=edges,
        arm=arm,
        contact_map=contact_map,
        gripper=gripper,
        between=found.between,
        objects=found.objects,
        contacts=points,
        contact_boundary=measured.boundary,
        holes=holes,
    )


def _assess_by_colour(
    colour: NDArray[np.uint8],
    depth: NDArray[np.float32],
    params: GraspParams,
    intrinsics: Intrinsics | None,
    segmented: Segmented | None = None,
) -> GraspStatus:
    """:func:`assess_grasp` with ``gripper_isolation = "colour"``.

    The gripper comes from :func:`~gripsight.grasp.contacts.find_gripper_by_colour`; the
    depth is read only in the gripper's box grown by half its larger side (where the
    objects between its fingers are labelled), and on the whole frame only when an
    object there runs on to a side of that region. The depth contours the contact
    points lie on are all depth edges, not only those from the image bottom.
    """
    shape = colour.shape[:2]
    if not any_depth(depth):
        return GraspStatus(
            held=False,
            contact_points=0,
            gripper_pixels=0,
            valid=False,
            reason="no depth readings",
        )
    found = find_gripper_by_colour(
        colour,
        lab_range=params.gripper_lab,
        chroma_normalised=params.calibration.chroma_normalised,
        step_px=params.search_step_px,
        join_fraction=params.join_fraction,
        segmented=segmented,
    )
    gripper, box = found.gripper, found.box
    gripper_pixels = int(np.count_nonzero(gripper))
    if box is None or gripper_pixels < params.min_gripper_pixels:
        return GraspStatus(
            held=False,
            contact_points=0,
            gripper_pixels=gripper_pixels,
            valid=False,
            reason="no gripper pixels",
            lab_mask=found.lab_mask,
            gripper=gripper,
        )
    r = params.contact_radius_px
    region = grow_box(box, max(box[2], box[3]) // 2 + r + 2, shape)
    while True:
        roi = _slices(region)
        x, y = region[0], region[1]
        local_box = (box[0] - x, box[1] - y, box[2], box[3])
        g = np.ascontiguousarray(gripper[roi])
        cues = depth_edges(depth[roi], depth_threshold_m=params.depth_threshold_m)
        free = cues.valid & ~cues.edges & ~g
        objects = objects_between_fingers(
            free,
            g,
            local_box,
            min_inside_fraction=params.min_inside_fraction,
            min_object_pixels=params.min_object_pixels,
        )
        if not part_reaches_cut(objects.objects, region, shape):
            break
        region = (0, 0, shape[1], shape[0])  # an object runs on: label the whole frame
    raw = contact_points(
        cues,
        depth_threshold_m=params.depth_threshold_m,
        contact_threshold_m=params.contact_threshold_m,
        contact_radius_px=r,
        box=grow_box(local_box, r, g.shape),
    )
    points, count = count_contacts(
        raw, cues.edges, g, objects.objects, local_box, contact_radius_px=r
    )
    local = _judged(
        depth[roi],
        g,
        local_box,
        objects,
        points,
        count,
        found.lightness[roi],
        params=params,
        fx_px=focal_length_px(shape[1], intrinsics, params.assumed_hfov_deg),
        lab_mask=found.lab_mask,
        edges=cues.edges,
        arm=None,
        contact_map=raw,
    )

    def whole(part: BoolImage | None) -> BoolImage:
        out = np.zeros(shape, dtype=bool)
        out[roi] = part
        return out

    lab_mask, edges, arm, contact_map = found.lab_mask, whole(cues.edges), None, whole(raw)
    if params.full_frame_masks:  # for pictures: the same verdict, every mask whole
        lab_mask = segment_gripper_colour(
            colour,
            lab_range=params.gripper_lab,
            chroma_normalised=params.calibration.chroma_normalised,
        )
        everywhere = depth_edges(depth, depth_threshold_m=params.depth_threshold_m)
        edges = everywhere.edges
        arm, _ = arm_contour(edges, bottom_margin_px=params.bottom_margin_px)
        contact_map = contact_points(
            everywhere,
            depth_threshold_m=params.depth_threshold_m,
            contact_threshold_m=params.contact_threshold_m,
            contact_radius_px=r,
        )
    return replace(
        local,
        lab_mask=lab_mask,
        edges=edges,
        arm=arm,
        contact_map=contact_map,
        gripper=gripper,
        between=whole(local.between),
        objects=whole(local.objects),
        contacts=whole(local.contacts),
        contact_boundary=whole(local.contact_boundary),
        holes=None if local.holes is None else whole(local.holes),
    )


def _l_shift(
    lightness: NDArray[np.uint8], gripper: BoolImage, box: Box, params: GraspParams
) -> float:
    """Median L of the gripper less the middle of the L range, in half widths."""
    roi = _slices(box)
    inside = np.ascontiguousarray(gripper[roi]).view(np.uint8)
    # The median from the histogram of the gripper's L: the same value as np.median.
    counts = cv2.calcHist([np.ascontiguousarray(lightness[roi])], [0], inside, [256], [0, 256])
    below = np.cumsum(np.asarray(counts, dtype=np.int64).ravel())
    n = int(below[-1])
    if n == 0:
        return math.nan
    low, high = np.searchsorted(below, ((n - 1) // 2, n // 2), side="right")
    lab = params.gripper_lab
    middle = (lab.l_min + lab.l_max) / 2.0
    half = max((lab.l_max - lab.l_min) / 2.0, 0.5)
    return ((int(low) + int(high)) / 2.0 - middle) / half


def _find_gripper(
    colour: NDArray[np.uint8],
    arm: BoolImage,
    arm_box: Box,
    whole: tuple[BoolImage, NDArray[np.uint8]] | None,
    params: GraspParams,
) -> tuple[BoolImage, Box | None, BoolImage, NDArray[np.uint8], Box]:
    """The isolated gripper, its box, the Lab mask it was found on, the lightness and
    the region where those two were segmented.

    The gripper's outline is on the arm contour, so its colour is first looked for
    inside the contour's box; a gripper that runs on beyond a side of the box (a part
    without a depth edge, such as fingertips resting on a surface) is looked for again
    in a box grown by half the larger side of its own, up to the whole frame. The
    result is the same as on the whole frame. With ``whole`` (the whole frame's mask and
    lightness, already segmented) nothing is segmented again. The lightness (Lab L) is
    filled wherever the mask was segmented, which includes the gripper's box.
    """
    shape = colour.shape
    lab_range = params.gripper_lab
    normalised = params.calibration.chroma_normalised
    if whole is not None:
        lab_mask, lightness = whole
    else:
        lab_mask = np.zeros(shape[:2], dtype=bool)
        lightness = np.zeros(shape[:2], dtype=np.uint8)
    # The part of lab_mask already segmented.
    done: Box | None = (0, 0, shape[1], shape[0]) if whole is not None else None
    region = grow_box(arm_box, 1, shape)
    while True:
        if whole is None and region != done:
            roi = _slices(region)
            lab_mask[roi], lightness[roi] = gripper_colour_by_table(
                colour[roi], lab_range=lab_range, chroma_normalised=normalised
            )
            done = region
        gripper, box = isolate_gripper(lab_mask, arm, box=region)
        if box is None or not reaches_cut(gripper, region):
            assert done is not None
            return gripper, box, lab_mask, lightness, done
        region = grow_to_follow(region, box, shape)


def _slices(box: Box) -> tuple[slice, slice]:
    x, y, w, h = box
    return slice(y, y + h), slice(x, x + w)


class GraspMonitor:
    """Streaming S2 grasp monitor: feed frames, get one :class:`GraspEvent` each.

    Each frame is judged on its own (:func:`assess_grasp`, ``status.raw_held``); the
    reported ``held`` follows it with hysteresis: it turns held after
    ``params.enter_frames`` consecutive held frames and not held after
    ``params.leave_frames`` consecutive frames that are not (a frame that cannot be
    judged counts as not held, and is still reported not valid). Latency: a grasp is
    reported ``enter_frames - 1`` frames after the first held frame, a loss
    ``leave_frames - 1`` frames after the first not-held one.

    Where a frame has gripper readings (``frame.gripper``), the fingers' own verdict
    (:func:`~gripsight.grasp.closure.fingers_on_object`, from this reading and the one
    before) joins the camera's by ``params.closure.mode``: ``"decide"`` (the default)
    takes it as the frame's verdict, with the hysteresis of ``params.closure``
    (``enter_frames``, ``leave_frames``: 1, per frame), and the frame is valid even
    where the camera could not judge it (``reason`` then starts ``"camera: "``);
    ``"confirm"`` needs both; ``"ignore"`` uses the camera alone.
    ``status.vision_held`` and ``status.closure_held`` keep both verdicts.

    The colour tables of ``params.gripper_lab`` are made when the monitor is (about
    0.9 s the first time in a process, 0.05 s for each further range), so that the first
    frame is not late.

    Parameters
    ----------
    params : GraspParams
    intrinsics : Intrinsics or None
        The camera's (``source.info.intrinsics``), for contact lengths in metres;
        None: a camera of ``params.assumed_hfov_deg``.

    Examples
    --------
    >>> monitor = GraspMonitor()
    >>> for frame in source:            # doctest: +SKIP
    ...     event = monitor.update(frame)
    """

    def __init__(
        self, params: GraspParams = _DEFAULT, *, intrinsics: Intrinsics | None = None
    ) -> None:
        self.params = params
        self.intrinsics = intrinsics
        self.last: GraspStatus | None = None
        self.held_ = False
        self.run_ = 0  # consecutive frames disagreeing with held_
        self.closure_: tuple[float, float] | None = None  # last (stamp_s, closure)
        # The colour tables (gripper_colour_by_table) are made now, not on the first frame.
        gripper_colour_by_table(
            np.zeros((1, 1, 3), dtype=np.uint8),
            lab_range=params.gripper_lab,
            chroma_normalised=params.calibration.chroma_normalised,
        )

    def reset(self) -> None:
        """Forget the last status, the last gripper reading and the held state."""
        self.last = None
        self.held_ = False
        self.run_ = 0
        self.closure_ = None

    def update(self, frame: Frame) -> GraspEvent:
        """Judge ``frame``."""
        return self.analyse(frame).event

    def analyse(self, frame: Frame) -> GraspAnalysis:
        """Like :meth:`update`, also returning the status with its masks."""
        status = assess_grasp(
            frame.colour, frame.depth, params=self.params, intrinsics=self.intrinsics
        )
        vision = status.valid and status.raw_held
        closure_params = self.params.closure
        closure_held: bool | None = None
        if closure_params.mode != "ignore" and frame.gripper is not None:
            closure = closure_of(frame.gripper)
            closure_held = fingers_on_object(
                closure, frame.stamp_s, self.closure_, params=closure_params
            )
            self.closure_ = (frame.stamp_s, closure)
        valid, reason = status.valid, status.reason
        enter, leave = self.params.enter_frames, self.params.leave_frames
        if closure_held is None:
            raw = vision
        elif closure_params.mode == "decide":
            raw = closure_held
            enter, leave = closure_params.enter_frames, closure_params.leave_frames
            if not valid:
                valid, reason = True, f"camera: {reason}"
        else:
            raw = closure_held and vision
        if raw == self.held_:
            self.run_ = 0
        else:
            self.run_ += 1
            if self.run_ >= (leave if self.held_ else enter):
                self.held_, self.run_ = raw, 0
        status = replace(
            status,
            held=self.held_ and valid,
            valid=valid,
            reason=reason,
            raw_held=raw,
            vision_held=vision,
            closure_held=closure_held,
        )
        self.last = status
        return GraspAnalysis(status.event(frame.index, frame.stamp_s), status)
