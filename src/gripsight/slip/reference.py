"""Wrist-camera slip detection against the settled grasp (*gripsight*'s default).

S0 compares each frame with the frames 1, 2, 4 and 8 before it, inside everything nearer
than 0.30 m. On a wrist camera that lets the table join the object at lift-off and the
first frames of the lift fire, plain objects give no flow, and a dimming light reads as
motion. This detector uses what a wrist RGB-D camera knows instead:

1. **The object from geometry** (:func:`find_object_geometry`): pixels within the
   gripper's reach, with the support plane (the table) fitted and removed, split at depth
   steps, and the connected surface that fills the gap between the fingers (or, once the
   grasp settled, that overlaps the object as it was). The mask follows the object; a
   depth hole is the object where it is too near to measure (:func:`fill_near_holes`),
   and once the reference is such a hole, wherever that hole is found again.
2. **A reference at the settled grasp** (:class:`Settling`): no decision until the
   finger closure has stopped changing (``gripper.csv``; without gripper readings, until
   the object mask stops changing). The camera is fixed to the palm, so the reference
   frame is the gripper's own frame: what moves against it moves against the fingers.
3. **Displacement in millimetres** (:func:`measure_displacement`): dense flow from the
   reference to the current frame, on brightness-normalised images (a light change is
   not motion), read at a fixed number of object pixels, scaled by their depth; plus the
   object's mean change of depth. The majority displacement (S0's vote, on millimetres)
   is the score. On an object that is mostly a depth hole (too near to measure, or
   transparent: its texture may be what lies behind it), the flow counts only as far
   as its outline (step 4) moved.
4. **Texture-free cues** (:func:`top_edge_shift_px`, :func:`top_edge_column_shifts`,
   :func:`depth_shift_mm`, :func:`depth_patch_shift_mm`): how far the object's top edge
   has moved, and how far its depth has changed (over the majority of the object, or a
   patch of it that moved as one), for plain objects that give no flow.
5. **The object lost**: a mask that keeps less than ``lost_fraction`` of the reference
   area is a drop (or the object left the gap), scored as ``lost_mm``.

After a slip, once the object has come to rest, the reference is taken again, so
``slip`` marks the frames on which the object moves (or is gone), not every frame after
the first slip.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import ReferenceParams, SlipParams
from gripsight.events import SlipEvent
from gripsight.frames import CameraPlacement, Frame, Intrinsics
from gripsight.slip.background import FingerModel, mask_outside_fingers
from gripsight.slip.detector import ObjectMask, SlipAnalysis, SlipDetector
from gripsight.slip.flow import DIS_PRESETS, to_grey

__all__ = [
    "Plane",
    "fit_support_plane",
    "GeometryMask",
    "find_object_geometry",
    "normalise_brightness",
    "Displacement",
    "measure_displacement",
    "Settling",
    "ReferenceSlipDetector",
    "intrinsics_or_assumed",
    "slip_detector_for",
    "majority_value",
    "depth_shift_mm",
    "depth_patch_shift_mm",
    "chromaticity",
]

_DEFAULTS = ReferenceParams()
#: Points sampled for the plane fit, and RANSAC hypotheses tried.
_PLANE_SAMPLES = 1200
_PLANE_ITERATIONS = 40
_CROP_MARGIN_PX = 24
#: A support plane has at least this fraction of the gap's pixels standing out of it.
_SUPPORT_MIN_STANDING = 0.1
#: Rows at the image bottom that something near fills across this fraction are the palm.
_PALM_MIN_WIDTH = 0.7
#: A surface along the image bottom this many gap-band widths wide, with another one
#: standing farther above it in the band, is the palm (the other is the object).
_PALM_MIN_BANDS = 1.5
#: ... and covers this fraction of the gap band on the bottom row (the rest: depth holes
#: and speckle, which short-range stereo cameras leave in any surface).
_PALM_MIN_COVER = 0.9
#: ... or its lowest row across the gap band within this fraction of the image's height
#: above the bottom (the table below it); then the surface above it must touch it
#: within this many pixels (on the mask's grid).
_PALM_LOW_FRACTION = 0.1
_PALM_TOUCH_PX = 2
#: The outline's shift is read on at least this many columns with an edge on both frames.
_MIN_EDGE_COLUMNS = 3
#: A support plane's normal is at least 30 degrees off the optical axis (cos 30°).
_SUPPORT_MAX_FACING = math.cos(math.radians(30.0))
#: The depth patch cue keeps this far inside the reference mask: the 5x5 smoothing
#: and a stereo camera's edges mix the background into the object's border.
_PATCH_ERODE_PX = 7
#: ... and only where the brightness (normalised as the flow's) changed by at most this,
#: and the chromaticity (r, g over r + g + b) by at most this.
_PATCH_MAX_GREY = 10
_PATCH_MAX_CHROMA = 0.03
_CELL_CLOSING = np.ones((3, 3), np.uint8)
#: DIS refuses images smaller than this.
_DIS_MIN_SIDE_PX = 12
#: A reading this far beyond ``hole_depth_m`` inside a hole is what lies behind it.
_SEE_THROUGH_BEYOND_M = 0.05


def intrinsics_or_assumed(
    intrinsics: Intrinsics | None, width: int, height: int, *, hfov_deg: float
) -> Intrinsics:
    """``intrinsics`` when they match the frame size, else a centred pinhole of ``hfov_deg``."""
    if intrinsics is not None and (intrinsics.width, intrinsics.height) == (width, height):
        return intrinsics
    f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return Intrinsics(width=width, height=height, fx=f, fy=f, cx=width / 2.0, cy=height / 2.0)


@dataclass(frozen=True)
class Plane:
    """``normal · X + offset = 0`` in camera coordinates (metres), ``normal`` unit length,
    oriented so the camera (the origin) is on the positive side."""

    normal: tuple[float, float, float]
    offset_m: float
    inlier_fraction: float

    def distance_m(self, points: NDArray[np.float32]) -> NDArray[np.float32]:
        """Signed distance of ``points`` (..., 3): positive on the camera's side."""
        n = np.asarray(self.normal, dtype=np.float32)
        return np.asarray(points @ n + np.float32(self.offset_m), dtype=np.float32)


def _points(depth_m: NDArray[np.float32], k: Intrinsics) -> NDArray[np.float32]:
    """Back-projected points (H, W, 3) in metres."""
    h, w = depth_m.shape
    u = (np.arange(w, dtype=np.float32) - np.float32(k.cx)) / np.float32(k.fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(k.cy)) / np.float32(k.fy)
    out = np.empty((h, w, 3), dtype=np.float32)
    out[..., 0] = depth_m * u[None, :]
    out[..., 1] = depth_m * v[:, None]
    out[..., 2] = depth_m
    return out


def fit_support_plane(
    points_m: NDArray[np.float32],
    *,
    tolerance_m: float = _DEFAULTS.plane_tolerance_m,
    min_inliers: float = _DEFAULTS.plane_min_inliers,
    seed: int = 0,
) -> Plane | None:
    """The plane that most of ``points_m`` lie on (RANSAC, then a least-squares refit).

    Parameters
    ----------
    points_m : ndarray, shape (N, 3), float32
        Candidate points of the support surface (outside the gap between the fingers).
    tolerance_m : float
        Inlier distance.
    min_inliers : float
        The best plane must hold at least this fraction of the points, else None.
    seed : int
        RANSAC's hypotheses are drawn from ``default_rng(seed)``: the same points give the
        same plane.

    Returns
    -------
    Plane or None
    """
    n = len(points_m)
    if n < 3:
        return None
    rng = np.random.default_rng(seed)
    triples = rng.integers(0, n, size=(_PLANE_ITERATIONS, 3))
    a, b, c = points_m[triples[:, 0]], points_m[triples[:, 1]], points_m[triples[:, 2]]
    # The cross product (b - a) x (c - a), written out: np.cross's own checks cost more
    # than the arithmetic on 40 vectors, and these are its operations.
    u, v = b - a, c - a
    normals = np.empty_like(u)
    normals[:, 0] = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    normals[:, 1] = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    normals[:, 2] = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    norms = np.linalg.norm(normals, axis=1)
    good = norms > 1e-9
    if not good.any():
        return None
    normals = normals[good] / norms[good, None]
    offsets = -np.einsum("ij,ij->i", normals, a[good])
    distances = np.abs(points_m @ normals.T + offsets[None, :])
    counts = (distances < tolerance_m).sum(axis=0)
    best = int(np.argmax(counts))
    inliers = distances[:, best] < tolerance_m
    if inliers.sum() < max(3, min_inliers * n):
        return None
    # Least-squares refit on the inliers: the smallest singular vector of the centred set.
    sel = points_m[inliers].astype(np.float64)
    centre = sel.mean(axis=0)
    normal = np.linalg.svd(sel - centre, full_matrices=False)[2][-1]
    offset = -float(normal @ centre)
    if offset < 0:  # the camera (origin) on the positive side
        normal, offset = -normal, -offset
    fraction = float((np.abs(points_m @ normal + offset) < tolerance_m).mean())
    return Plane(
        normal=(float(normal[0]), float(normal[1]), float(normal[2])),
        offset_m=offset,
        inlier_fraction=fraction,
    )


def fill_near_holes(
    depth_m: NDArray[np.float32],
    *,
    params: ReferenceParams = _DEFAULTS,
    band: slice | None = None,
    follow: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Depth with the holes that are a surface too near to measure set to
    ``hole_depth_m``, and where that was done.

    A stereo camera reads nothing nearer than its minimum range (a D435: 0.1 to 0.28 m),
    so on a wrist camera the grasped object and the fingers are often one large hole
    (S0 §2.2 relies on it). A hole counts as near when it is large (at least
    ``min_object_fraction`` of the image) and reaches the image bottom, where the
    gripper is; the holes of a far background (beyond range, at the top) and the small
    holes along depth edges do not. With ``hole_beside_gripper``, a large hole that
    touches a surface nearer than ``hole_palm_depth_m`` reaching the image bottom (the
    palm, the fingers), and lies mostly in the gap band, counts too: a transparent
    object above a palm that fills the image bottom. The holes are first closed by a
    disc ``hole_close_px`` wide, so that the blobs of missing depth a transparent object
    leaves count as one hole; only pixels without depth are filled. With ``follow``
    (the reference's hole, ``hole_follow``), a large hole mostly in the gap band that
    holds at least ``lost_fraction`` of it, and is at most 1 / ``lost_fraction`` times
    its size, counts too, whatever it touches.

    Parameters
    ----------
    depth_m : ndarray, shape (H, W), float32
        Metres; 0 or NaN where there is no reading.
    params : ReferenceParams
    band : slice or None
        The gap band's columns (:func:`find_object_geometry`'s); None: the middle
        ``gap_width_fraction`` of the width.
    follow : ndarray, shape (H, W), bool, optional
        The pixels filled on the reference frame within the object's mask.

    Returns
    -------
    filled : ndarray, shape (H, W), float32
    near : ndarray, shape (H, W), bool
        The pixels set to ``hole_depth_m``.
    """
    holes = ~(depth_m > 0)  # NaN too
    if not params.holes_as_near or not holes.any():
        return depth_m, np.zeros(depth_m.shape, dtype=bool)
    # Found on every mask_step_px-th pixel, like the object.
    step = params.mask_step_px
    small = np.ascontiguousarray(holes[::step, ::step]).view(np.uint8)
    h, w = small.shape
    close_px = _hole_close_px(params, depth_m.shape[1], step)
    if close_px >= 2:
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (close_px | 1, close_px | 1))
        small = np.asarray(cv2.morphologyEx(small, cv2.MORPH_CLOSE, disc), dtype=np.uint8)
    # The thin lines of missing readings along depth edges would join far holes to the
    # near one: an opening removes them and keeps the large holes' shape.
    size = max(3, 2 * (4 // step) + 1)
    opened = cv2.morphologyEx(small, cv2.MORPH_OPEN, np.ones((size, size), np.uint8))
    # Grana's algorithm: the same labels as OpenCV's default, with its statistics in a
    # fifth of the time.
    count, labels_img, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(
        opened, 8, cv2.CV_32S, cv2.CCL_GRANA
    )
    labels: NDArray[np.int32] = np.asarray(labels_img, dtype=np.int32)
    keep = np.zeros(count, dtype=bool)
    keep[np.unique(labels[-1, :])] = True
    big = stats[:, cv2.CC_STAT_AREA] >= max(1.0, params.min_object_fraction * h * w)
    big[0] = False
    if not params.hole_follow:
        follow = None
    beside = params.hole_beside_gripper
    if (beside or follow is not None) and (big & ~keep).any():
        stats32 = np.asarray(stats, dtype=np.int32)
        # Large holes not at the image bottom, mostly in the gap band: either rule may
        # keep them.
        candidates = big & ~keep & _in_gap_band(labels, stats32, params, band, step)
        if beside:
            keep |= _holes_beside_gripper(
                depth_m[::step, ::step],
                np.asarray(opened, dtype=np.uint8),
                labels,
                candidates,
                params,
            )
        if follow is not None:
            keep |= _holes_following(
                labels, stats32, candidates, follow[::step, ::step], params.lost_fraction
            )
    keep &= big
    near_small = np.take(keep, labels).view(np.uint8)
    if not near_small.any():
        return depth_m, np.zeros(depth_m.shape, dtype=bool)
    full = (depth_m.shape[1], depth_m.shape[0])
    near = cv2.resize(near_small, full, interpolation=cv2.INTER_NEAREST).view(bool) & holes
    filled = depth_m.astype(np.float32)  # a copy
    np.copyto(filled, np.float32(params.hole_depth_m), where=near)
    return filled, near


def _hole_close_px(params: ReferenceParams, width_px: int, step: int) -> int:
    """``hole_close_px`` (at 640 wide) for a frame ``width_px`` wide, on the grid of
    every ``step``-th pixel."""
    return int(round(params.hole_close_px * width_px / 640.0 / step))


def _in_gap_band(
    labels: NDArray[np.int32],
    stats: NDArray[np.int32],
    params: ReferenceParams,
    band: slice | None,
    step: int,
) -> NDArray[np.bool_]:
    """Which hole components hold at least ``hole_in_gap_fraction`` of their pixels in
    the gap band (arrays on every ``step``-th pixel)."""
    count = stats.shape[0]
    if band is None:
        columns = _band_about(labels.shape[1], labels.shape[1] / 2.0, params.gap_width_fraction)
    else:
        columns = slice(band.start // step, -(-band.stop // step))
    in_band = np.bincount(labels[:, columns].ravel(), minlength=count)
    out: NDArray[np.bool_] = in_band >= params.hole_in_gap_fraction * stats[:, cv2.CC_STAT_AREA]
    return out


def _holes_following(
    labels: NDArray[np.int32],
    stats: NDArray[np.int32],
    candidates: NDArray[np.bool_],
    follow: NDArray[np.bool_],
    fraction: float,
) -> NDArray[np.bool_]:
    """Which of the ``candidates`` hole components are the reference's hole ``follow``
    again: holding at least ``fraction`` of it and at most 1 / ``fraction`` times its
    size (arrays on every ``step``-th pixel)."""
    ref_area = int(np.count_nonzero(follow))
    if ref_area == 0:
        return np.zeros(candidates.shape, dtype=bool)
    held = np.bincount(labels[follow], minlength=stats.shape[0])
    area = stats[:, cv2.CC_STAT_AREA]
    out: NDArray[np.bool_] = (
        candidates & (held >= fraction * ref_area) & (area * fraction <= ref_area)
    )
    return out


def _holes_beside_gripper(
    depth_small: NDArray[np.float32],
    opened: NDArray[np.uint8],
    labels: NDArray[np.int32],
    candidates: NDArray[np.bool_],
    params: ReferenceParams,
) -> NDArray[np.bool_]:
    """Which of the ``candidates`` hole components (those mostly in the gap band) touch
    a near surface that reaches the image bottom (arrays on every ``step``-th pixel)."""
    if not candidates.any():  # most frames: no labelling of the near surfaces
        return candidates
    near_surface = ((depth_small > 0) & (depth_small < params.hole_palm_depth_m)).view(np.uint8)
    # Holes and near surfaces together: a hole in one piece with the bottom row.
    _, joined_img = cv2.connectedComponents(cv2.bitwise_or(opened, near_surface), connectivity=8)
    joined: NDArray[np.int32] = np.asarray(joined_img, dtype=np.int32)
    bottom = np.unique(joined[-1, :])
    bottom = bottom[bottom > 0]
    touching = np.zeros(candidates.shape[0], dtype=bool)
    at_bottom = np.zeros(int(joined.max()) + 1, dtype=bool)
    at_bottom[bottom] = True
    touching[labels[np.take(at_bottom, joined) & (opened > 0)]] = True
    out: NDArray[np.bool_] = candidates & touching
    return out


@dataclass(frozen=True, kw_only=True)
class GeometryMask:
    """The object found from depth on one frame; ``mask`` None with ``reason`` if not."""

    mask: NDArray[np.bool_] | None
    plane: Plane | None
    depth_m: float | None
    reason: str | None = None


def _band_about(width: int, centre_px: float, fraction: float) -> slice:
    """The columns of a band ``fraction`` of ``width`` wide centred on ``centre_px``."""
    half = fraction * width / 2.0
    return slice(max(0, int(round(centre_px - half))), min(width, int(round(centre_px + half)) + 1))


def _gap_band(width: int, k: Intrinsics, fraction: float) -> slice:
    return _band_about(width, k.cx, fraction)


def _outline_refine_px(p: ReferenceParams) -> int:
    """Rows around the mask's top edge it is sought again in (the reference's and each
    frame's alike): the mask's grid step with ``outline_refine``, else 0."""
    return p.mask_step_px if p.outline_refine else 0


def find_object_geometry(
    depth_m: NDArray[np.float32],
    intrinsics: Intrinsics,
    *,
    params: ReferenceParams = _DEFAULTS,
    follow: NDArray[np.bool_] | None = None,
    depth_window_m: tuple[float, float] | None = None,
    fingers_x_px: tuple[float | None, float | None] = (None, None),
    not_support: NDArray[np.bool_] | None = None,
    filled: NDArray[np.bool_] | None = None,
) -> GeometryMask:
    """The grasped object from depth: within reach, off the support plane, one surface.

    Parameters
    ----------
    depth_m : ndarray, shape (H, W), float32
        Metres, 0 where there is no reading.
    intrinsics : Intrinsics
        Of this frame's size.
    params : ReferenceParams
    follow : ndarray, shape (H, W), bool, or None
        The object's mask on the reference frame: the surface that overlaps it most is
        the object (the mask follows the object), with the surfaces lying mostly within
        it (pieces depth steps split off it). None: the surface that fills most of the
        gap band between the fingers.
    depth_window_m : (float, float) or None
        Only depths in this window can be the object (the reference object's depth
        range, widened): an arm or bar passing in front, or the far table, is not.
    fingers_x_px : (float or None, float or None)
        The fingers' contact columns (S0's finger model), when calibrated: what lies
        outside them is removed.
    not_support : ndarray, shape (H, W), bool, or None
        Pixels that are not used to fit the support plane: depth filled in
        (:func:`fill_near_holes`), and the object and fingers as they were on the
        reference frame (the fingers' flat faces are no support).
    filled : ndarray, shape (H, W), bool, or None
        Pixels whose depth is a stand-in (:func:`fill_near_holes`): a surface made of
        them above the palm is not compared with the palm's depth (a hole too near to
        measure, or a transparent object seen through, has no depth of its own). Used
        without ``follow`` only.

    Returns
    -------
    GeometryMask
    """
    h, w = depth_m.shape
    valid = (depth_m > 0) & (depth_m < params.max_range_m)
    if not valid.any():
        reason = (
            "no depth readings"
            if not (depth_m > 0).any()
            else f"nothing within {params.max_range_m:g} m"
        )
        return GeometryMask(mask=None, plane=None, depth_m=None, reason=reason)
    points = _points(depth_m, intrinsics)
    band = _gap_band(w, intrinsics, params.gap_width_fraction)
    outside = valid.copy()
    outside[:, band] = False
    if not_support is not None:
        outside &= ~not_support
    plane = None
    idx = np.flatnonzero(outside)
    if idx.size >= 50:
        step = max(1, idx.size // _PLANE_SAMPLES)
        sample = points.reshape(-1, 3)[idx[::step]]
        plane = fit_support_plane(
            sample, tolerance_m=params.plane_tolerance_m, min_inliers=params.plane_min_inliers
        )
    # A plane facing the camera (an arm or a bar passing, a wall) is no support: a wrist
    # camera sees the table at a slant.
    if plane is not None and abs(plane.normal[2]) > _SUPPORT_MAX_FACING:
        plane = None
    if plane is not None:
        off_plane = plane.distance_m(points) > params.plane_tolerance_m
        in_band = valid[:, band]
        # A support has the object standing out of it, towards the camera, in the gap.
        # A plane that the gap's pixels lie on (or behind) is the object's own face seen
        # beyond the gap, not a support.
        standing = (in_band & off_plane[:, band]).sum() >= _SUPPORT_MIN_STANDING * in_band.sum()
        # Nor does a support cut through the object it holds: a plane that runs through
        # much of the object's surface as it was (a bar or an arm beside it, seen at a
        # slant) is something else.
        if standing and follow is not None:
            seen = follow & valid
            cut = int(np.count_nonzero(seen & ~off_plane))
            standing = cut <= params.support_max_cut * max(1, int(np.count_nonzero(seen)))
        if standing:
            valid &= off_plane
        else:
            plane = None
    if depth_window_m is not None:
        # After the plane fit: the support plane is fitted on everything within reach.
        valid &= (depth_m >= depth_window_m[0]) & (depth_m <= depth_window_m[1])
    # Depth steps separate surfaces: drop pixels on a step before labelling.
    step_m = np.float32(params.depth_step_m)
    edge = np.zeros_like(valid)
    dx = np.abs(np.diff(depth_m, axis=1)) > step_m
    dy = np.abs(np.diff(depth_m, axis=0)) > step_m
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:, :] |= dy
    edge[:-1, :] |= dy
    surfaces = valid & ~edge
    surfaces[palm_rows(surfaces) :] = False
    if fingers_x_px != (None, None):
        surfaces = mask_outside_fingers(surfaces, *fingers_x_px)
    count, labels_img = cv2.connectedComponents(surfaces.view(np.uint8), connectivity=4)
    labels: NDArray[np.int32] = np.asarray(labels_img, dtype=np.int32)
    if count <= 1:
        return GeometryMask(mask=None, plane=plane, depth_m=None, reason="no object pixels")
    if follow is not None:
        votes = np.bincount(labels[follow], minlength=count)
    else:
        votes = np.bincount(labels[:, band].ravel(), minlength=count)
    votes[0] = 0
    best = int(np.argmax(votes))
    if follow is None:
        best = _above_the_palm(
            np.asarray(labels), votes, best, band, depth_m, params.min_object_fraction, filled
        )
    if votes[best] < max(1.0, params.min_object_fraction * h * w):
        return GeometryMask(
            mask=None, plane=plane, depth_m=None, reason="no object between the fingers"
        )
    if follow is not None:
        # Depth steps can split the object (a transparent object's hole around the
        # readings seen through it): the surfaces lying mostly where it was join it.
        keep = 2 * votes >= np.bincount(labels.ravel(), minlength=count)
        keep[0] = False
        keep[best] = True
        mask = np.take(keep, labels)
    else:
        mask = labels == best
    # Give back the step pixels that border the object (its outline).
    grown = cv2.dilate(mask.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
    mask = grown & valid
    depth = float(np.median(depth_m[mask]))
    return GeometryMask(mask=mask, plane=plane, depth_m=depth)


def _above_the_palm(
    labels: NDArray[np.integer],
    votes: NDArray[np.intp],
    best: int,
    band: slice,
    depth_m: NDArray[np.float32],
    min_fraction: float,
    filled: NDArray[np.bool_] | None = None,
) -> int:
    """The surface filling most of the gap band, unless it is the gripper's palm.

    The palm is the surface along the image bottom that spans the gap band (all of it
    but depth holes) and half as much again, with another surface standing above it in
    the band, farther from the camera: the fingers and the object between them. Then
    that surface is the object. The palm's lowest row across the band may lie within
    ``_PALM_LOW_FRACTION`` of the height above the image bottom (a camera tilted down
    sees the table below it); then the other surface must touch it within
    ``_PALM_TOUCH_PX``. A surface mostly of ``filled`` pixels (a hole filled with a
    stand-in depth) stands above the palm whatever that depth.
    """
    h, w = labels.shape
    # The palm's lowest row across the band: the image bottom, or a little above it.
    low = min(h - 1, int(h * (1.0 - _PALM_LOW_FRACTION)))
    across = np.flatnonzero(np.mean(labels[low:, band] == best, axis=1) >= _PALM_MIN_COVER)
    if not across.size:
        return best
    bottom = low + int(across[-1])
    # Wider than the gap by half on that row: the palm spans the gripper, an object
    # held in front of the fingers about the gap.
    band_px = band.stop - band.start
    if np.count_nonzero(labels[bottom] == best) < _PALM_MIN_BANDS * band_px:
        return best
    order = np.argsort(votes)[::-1]
    if order.size < 2:
        return best
    other = int(order[1])
    if other == 0 or votes[other] < max(1.0, min_fraction * h * w):
        return best
    mine, theirs = labels == best, labels == other
    if bottom < h - 1:
        # Above a palm that stops short of the image bottom only what stands on it:
        # the far table or a far edge's holes beside it are not the object.
        size = 2 * _PALM_TOUCH_PX + 1
        near_palm = cv2.dilate(mine.view(np.uint8), np.ones((size, size), np.uint8)).view(bool)
        if not (near_palm & theirs).any():
            return best
    # Above the palm, not beside it: the other surface's pixels in the band lie, for the
    # most part, above nearly all of the palm's there.
    rows_mine = np.nonzero(mine[:, band])[0]
    rows_theirs = np.nonzero(theirs[:, band])[0]
    if rows_theirs.size == 0 or np.median(rows_theirs) >= np.percentile(rows_mine, 10):
        return best
    if filled is not None and np.count_nonzero(filled[theirs]) * 2 > np.count_nonzero(theirs):
        return other
    if float(np.median(depth_m[theirs])) <= float(np.median(depth_m[mine])):
        return best
    return other


def _find_object_at_step(
    depth_m: NDArray[np.float32],
    k: Intrinsics,
    params: ReferenceParams,
    *,
    follow: NDArray[np.bool_] | None,
    depth_window_m: tuple[float, float] | None,
    fingers_x_px: tuple[float | None, float | None],
    not_support: NDArray[np.bool_],
    filled: NDArray[np.bool_] | None = None,
) -> GeometryMask:
    """:func:`find_object_geometry` on every ``mask_step_px``-th pixel, the mask brought
    back to full size (nearest neighbour)."""
    step = params.mask_step_px
    if step == 1:
        return find_object_geometry(
            depth_m,
            k,
            params=params,
            follow=follow,
            depth_window_m=depth_window_m,
            fingers_x_px=fingers_x_px,
            not_support=not_support,
            filled=filled,
        )
    small = np.ascontiguousarray(depth_m[::step, ::step])
    h, w = small.shape
    ks = Intrinsics(
        width=w,
        height=h,
        fx=k.fx / step,
        fy=k.fy / step,
        cx=(k.cx - (step - 1) / 2.0) / step,
        cy=(k.cy - (step - 1) / 2.0) / step,
    )
    fingers = tuple(None if x is None else x / step for x in fingers_x_px)
    found = find_object_geometry(
        small,
        ks,
        params=params,
        follow=None if follow is None else follow[::step, ::step],
        depth_window_m=depth_window_m,
        fingers_x_px=(fingers[0], fingers[1]),
        not_support=np.ascontiguousarray(not_support[::step, ::step]),
        filled=None if filled is None else np.ascontiguousarray(filled[::step, ::step]),
    )
    if found.mask is None:
        return found
    size = (depth_m.shape[1], depth_m.shape[0])
    full = cv2.resize(found.mask.view(np.uint8), size, interpolation=cv2.INTER_NEAREST).view(bool)
    return GeometryMask(mask=full & (depth_m > 0), plane=found.plane, depth_m=found.depth_m)


def palm_rows(near: NDArray[np.bool_], *, min_width: float = _PALM_MIN_WIDTH) -> int:
    """The first of the rows, counted up from the image bottom, that ``near`` fills across
    more than ``min_width`` of the image: the gripper's palm or body in front of the
    fingers (a wide-angle wrist camera sees it along the bottom). The object lies between
    the fingers, narrower than that. ``near.shape[0]`` when there is none."""
    filled = near.mean(axis=1) > min_width
    if not filled[-1]:
        return int(near.shape[0])
    above = np.flatnonzero(~filled)
    return int(above[-1]) + 1 if above.size else 0


def normalise_brightness(grey: NDArray[np.uint8], mask: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """``grey`` with the mean and spread of its ``mask`` pixels mapped to 128 and 40.

    A global change of light (gain and offset) then leaves the image unchanged, so the
    flow from the reference does not read a dimming light as motion.
    """
    mean_, std_ = cv2.meanStdDev(grey, mask=mask.view(np.uint8))
    if np.count_nonzero(mask) < 2:
        return grey
    mean, std = float(mean_[0, 0]), max(float(std_[0, 0]), 2.0)
    gain = 40.0 / std
    # gain * grey + (128 - gain * mean), rounded and saturated to [0, 255].
    out = cv2.addWeighted(grey, gain, grey, 0.0, 128.0 - gain * mean)
    return np.asarray(out, dtype=np.uint8)


@dataclass(frozen=True, kw_only=True)
class Displacement:
    """The object's displacement since the reference, from flow and depth.

    ``majority_mm`` is S0's vote on millimetres: the lateral displacement (across the
    optical axis) that the majority of the voting pixels exceed; with
    ``flow_depth_change``, combined with ``depth_mm`` as ``hypot``. ``image_px`` and
    ``direction_deg`` are the median flow in the image (0 = +x right, 90 = +y down);
    ``depth_mm`` the object's median change of depth (positive: away from the camera).
    ``voters`` is how many sampled pixels voted (not occluded, with a depth reading).
    """

    majority_mm: float
    image_px: float
    direction_deg: float | None
    depth_mm: float
    voters: int
    samples: int


def _sample_index(
    mask: NDArray[np.bool_],
    limit: int,
    erode_px: int,
    *,
    within: NDArray[np.bool_] | None = None,
) -> NDArray[np.intp]:
    """Flat indices of at most ``limit`` mask pixels, on a regular stride, ``erode_px``
    inside ``within`` (the region they lie in; default the mask itself) where that
    keeps any.

    A textured object's textured pixels are scattered (a speckle): they are kept where
    they lie inside the object, not only where a whole square of them is textured."""
    inner = mask
    if erode_px > 0:
        size = 2 * erode_px + 1
        region = mask if within is None else within
        eroded = cv2.erode(region.view(np.uint8), np.ones((size, size), np.uint8)).view(bool)
        if (eroded & mask).any():
            inner = eroded & mask
    index = np.flatnonzero(inner)
    if index.size > limit:
        index = index[:: int(math.ceil(index.size / limit))]
    return index


def _box(masks: tuple[NDArray[np.bool_], ...], margin: int) -> tuple[int, int, int, int]:
    union = np.logical_or.reduce(masks)
    rows = np.flatnonzero(union.any(axis=1))
    cols = np.flatnonzero(union.any(axis=0))
    h, w = union.shape
    x0, x1 = max(0, int(cols[0]) - margin), min(w, int(cols[-1]) + 1 + margin)
    y0, y1 = max(0, int(rows[0]) - margin), min(h, int(rows[-1]) + 1 + margin)
    # DIS needs a minimum size.
    if x1 - x0 < _DIS_MIN_SIDE_PX:
        x0, x1 = max(0, min(x0, w - _DIS_MIN_SIDE_PX)), min(w, max(x1, _DIS_MIN_SIDE_PX))
    if y1 - y0 < _DIS_MIN_SIDE_PX:
        y0, y1 = max(0, min(y0, h - _DIS_MIN_SIDE_PX)), min(h, max(y1, _DIS_MIN_SIDE_PX))
    return x0, y0, x1 - x0, y1 - y0


def majority_value(values: NDArray[np.floating], majority: float = 0.5) -> float:
    """The value the ``majority`` of ``values`` exceed: the k-th largest with
    ``k = floor(majority * n)`` (S0 Algorithm 1's vote, as one number). 0.0 when empty.

    Examples
    --------
    >>> majority_value(np.array([0.0, 1.0, 2.0, 3.0, 4.0]))
    2.0
    """
    n = int(values.size)
    if n == 0:
        return 0.0
    k = max(0, min(n - 1, int(math.floor(majority * n))))
    return float(np.partition(values, n - 1 - k)[n - 1 - k])


def measure_displacement(
    ref_grey: NDArray[np.uint8],
    ref_depth_m: NDArray[np.float32],
    ref_index: NDArray[np.intp],
    grey: NDArray[np.uint8],
    depth_m: NDArray[np.float32] | None,
    box: tuple[int, int, int, int],
    intrinsics: Intrinsics,
    *,
    params: ReferenceParams = _DEFAULTS,
    majority: float = 0.5,
    flow_engine: cv2.DISOpticalFlow | None = None,
) -> tuple[Displacement, NDArray[np.float32]]:
    """The displacement of the reference's object pixels ``ref_index`` in ``grey``.

    Parameters
    ----------
    ref_grey, grey : ndarray, shape (H, W), uint8
        Brightness-normalised reference and current frames (:func:`normalise_brightness`).
    ref_depth_m, depth_m : ndarray, shape (H, W), float32
        Depth of the reference and the current frame (None: no depth on this frame; the
        lateral displacement is scaled by the reference depth).
    ref_index : ndarray of intp
        Flat indices of the voting pixels on the reference.
    box : (x, y, w, h)
        The region the flow is computed on (it holds ``ref_index``).
    intrinsics : Intrinsics
    params : ReferenceParams
    majority : float
        The vote's majority (S0 Algorithm 1).
    flow_engine : cv2.DISOpticalFlow or None
        Reused between frames when given.

    Returns
    -------
    displacement : Displacement
    flow : ndarray, shape (h, w, 2), float32
        The flow inside ``box``.
    """
    x, y, w, h = box
    engine = flow_engine or cv2.DISOpticalFlow.create(DIS_PRESETS[params.dis_preset])
    flow = engine.calc(
        np.ascontiguousarray(ref_grey[y : y + h, x : x + w]),
        np.ascontiguousarray(grey[y : y + h, x : x + w]),
        None,  # type: ignore[call-overload]
    )
    height, width = ref_grey.shape
    rows, cols = np.divmod(ref_index, width)
    f = flow[rows - y, cols - x]
    z_ref = ref_depth_m.ravel()[ref_index]
    mean_f = 0.5 * (intrinsics.fx + intrinsics.fy)
    lateral_mm = np.hypot(f[:, 0], f[:, 1]) * z_ref * np.float32(1000.0 / mean_f)
    voting = z_ref > 0
    dz_mm = np.zeros_like(lateral_mm)
    r2 = np.clip(np.rint(rows + f[:, 1]).astype(np.intp), 0, height - 1)
    c2 = np.clip(np.rint(cols + f[:, 0]).astype(np.intp), 0, width - 1)
    # A pixel that does not look like itself where the flow takes it is not tracked
    # (something passed in front, or the flow failed): it abstains.
    residual = np.abs(ref_grey.ravel()[ref_index].astype(np.int16) - grey[r2, c2].astype(np.int16))
    voting &= residual <= np.int16(params.match_max_grey)
    if depth_m is not None:
        z_now = depth_m[r2, c2]
        seen = z_now > 0
        occluded = seen & (z_now < z_ref - np.float32(params.occlusion_m))
        voting &= ~occluded
        both = voting & seen
        if both.any():
            dz_mm[both] = (z_now[both] - z_ref[both]) * np.float32(1000.0)
    voters = int(voting.sum())
    if voters == 0:
        return (
            Displacement(
                majority_mm=0.0,
                image_px=0.0,
                direction_deg=None,
                depth_mm=0.0,
                voters=0,
                samples=int(ref_index.size),
            ),
            flow,
        )
    depth_shift = float(np.median(dz_mm[voting]))
    majority_mm = majority_value(lateral_mm[voting], majority)
    if params.flow_depth_change:
        majority_mm = math.hypot(majority_mm, depth_shift)
    fv = f[voting]
    mx, my = float(np.median(fv[:, 0])), float(np.median(fv[:, 1]))
    image_px = math.hypot(mx, my)
    direction = math.degrees(math.atan2(my, mx)) % 360.0 if image_px > 1e-6 else None
    return (
        Displacement(
            majority_mm=majority_mm,
            image_px=image_px,
            direction_deg=direction,
            depth_mm=depth_shift,
            voters=voters,
            samples=int(ref_index.size),
        ),
        flow,
    )


#: Rows below a column's new top edge checked for something passing in front.
_OUTLINE_BELOW_PX = 4


def top_edge_rows(
    mask: NDArray[np.bool_],
    columns: slice,
    *,
    depth_m: NDArray[np.float32] | None = None,
    refine_px: int = 0,
    depth_step_m: float = _DEFAULTS.depth_step_m,
    from_rows: NDArray[np.float32] | None = None,
) -> NDArray[np.float32]:
    """The first row of ``mask`` in each of ``columns`` (NaN where the column is empty
    or the mask reaches the image top, where the edge is a cut).

    With ``from_rows`` (an earlier edge, one row per column: the reference's), each
    column's edge is that of the object which made the earlier one: the top of the
    mask's run of rows holding the earlier edge's row, or, where the mask no longer
    holds it (the object went down), its first row below. A piece of the mask above
    that, apart from it in the column (a line of missing readings along a far depth
    edge that joined the object elsewhere), is not the object's edge. Columns without
    an earlier edge take the first row.

    With ``depth_m`` and ``refine_px`` > 0, each column's edge is sought again at full
    resolution within ``refine_px`` rows of the mask's (a mask found on every n-th
    pixel has its edge on that grid): the first row there whose depth lies within
    ``depth_step_m`` of the object's just inside the edge.
    """
    part = mask[:, columns]
    has: NDArray[np.bool_] = np.asarray(part.any(axis=0), dtype=bool)
    first = np.argmax(part, axis=0).astype(np.float32)
    if from_rows is not None:
        first = _edge_from_rows(part, has, first, from_rows)
    first[~has | (first == 0)] = np.nan
    if depth_m is not None and refine_px > 0:
        first = _refined_rows(first, depth_m, columns, refine_px, depth_step_m)
    return np.asarray(first, dtype=np.float32)


def _edge_from_rows(
    part: NDArray[np.bool_],
    has: NDArray[np.bool_],
    first: NDArray[np.float32],
    from_rows: NDArray[np.float32],
) -> NDArray[np.float32]:
    """:func:`top_edge_rows`' edge in each column of ``part`` from the earlier edge
    ``from_rows`` (``has``: the columns holding the mask; ``first``: each column's
    first row, kept where it has none)."""
    h = part.shape[0]
    have = np.flatnonzero(np.isfinite(from_rows) & has)
    if not have.size:
        return first
    at = np.clip(from_rows[have].astype(np.intp), 0, h - 1)
    top = first[have].astype(np.intp)
    out = first.copy()
    inside = part[at, have]
    if inside.any():
        # The run through the earlier edge's row starts below the last row without the
        # mask above it; only the rows from the highest first row down to the lowest
        # earlier edge are read (most frames: a few).
        cols, rows_at = have[inside], at[inside]
        r0, r1 = int(top[inside].min()), int(rows_at.max())
        window = part[r0 : r1 + 1, cols]
        rows = np.arange(r0, r1 + 1)[:, None]
        gap = ~window & (rows <= rows_at[None, :])
        last = r1 - np.argmax(gap[::-1], axis=0)
        out[cols] = np.where(gap.any(axis=0), last + 1, top[inside])
    gone = ~inside
    if gone.any():
        # The object went down: its first row below the earlier edge, sought from the
        # highest of those rows down.
        cols, rows_at = have[gone], at[gone]
        r0 = int(rows_at.min()) + 1
        below = part[r0:, cols] & (np.arange(r0, h)[:, None] > rows_at[None, :])
        found = below.any(axis=0)
        out[cols[found]] = r0 + np.argmax(below[:, found], axis=0)
    return out


def _depth_below(
    depth_m: NDArray[np.float32], rows: NDArray[np.intp], cols: NDArray[np.intp], down_px: int
) -> NDArray[np.float32]:
    """The depth ``down_px`` rows below ``rows`` (clipped to the image) in ``cols``."""
    return np.asarray(depth_m[np.minimum(rows + down_px, depth_m.shape[0] - 1), cols])


def _edge_pixels(
    rows: NDArray[np.float32], columns: slice
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """The columns of ``columns`` that have a top edge (indices into ``rows``), and that
    edge's image rows and columns."""
    have = np.flatnonzero(np.isfinite(rows))
    return have, rows[have].astype(np.intp), (columns.start or 0) + have


def _refined_rows(
    rows: NDArray[np.float32],
    depth_m: NDArray[np.float32],
    columns: slice,
    refine_px: int,
    depth_step_m: float,
) -> NDArray[np.float32]:
    have, edge, cols = _edge_pixels(rows, columns)
    if not have.size:
        return rows
    h = depth_m.shape[0]
    inside = _depth_below(depth_m, edge, cols, refine_px)
    inside = np.where(inside > 0, inside, depth_m[edge, cols])
    found = np.full(have.size, -1, dtype=np.intp)
    for offset in range(-refine_px, refine_px + 1):
        r = np.clip(edge + offset, 0, h - 1)
        z = depth_m[r, cols]
        joins = (found < 0) & (z > 0) & (np.abs(z - inside) < depth_step_m)
        found[joins] = r[joins]
    out = rows.copy()
    ok = found > 0
    out[have[ok]] = found[ok].astype(np.float32)
    return out


def top_edge_shift_px(
    reference_rows: NDArray[np.float32],
    mask: NDArray[np.bool_],
    columns: slice,
    *,
    majority: float = 0.5,
    depth_m: NDArray[np.float32] | None = None,
    refine_px: int = 0,
) -> float:
    """How far the object's top edge has moved from the reference's, in pixels: the
    shift that the majority of the gap's columns exceed (``depth_m``, ``refine_px``: see
    :func:`top_edge_rows`).

    The texture-free cue. On a wrist camera the object's top edge is seen against what
    lies beyond it; a plain object that slides moves that edge even where its surface
    gives no flow, while the fingers' and the palm's outlines stay. Columns where
    something passes in front change too, but only the majority counts.
    """
    now = top_edge_rows(mask, columns, depth_m=depth_m, refine_px=refine_px)
    return _edge_shift_px(reference_rows, now, majority)


def _edge_shift_px(
    reference_rows: NDArray[np.float32], now: NDArray[np.float32], majority: float
) -> float:
    """:func:`top_edge_shift_px` from the current edge's rows."""
    both = np.isfinite(now) & np.isfinite(reference_rows)
    if both.sum() < _MIN_EDGE_COLUMNS:
        return 0.0
    return majority_value(np.abs(now[both] - reference_rows[both]), majority)


def top_edge_column_shifts(
    reference_rows: NDArray[np.float32],
    mask: NDArray[np.bool_],
    columns: slice,
    depth_m: NDArray[np.float32],
    nearer_than_m: float,
    *,
    refine_px: int = 0,
) -> NDArray[np.float32]:
    """Each column's top-edge shift from the reference, in pixels (down positive;
    ``refine_px``: see :func:`top_edge_rows`).

    NaN where either edge is missing, and where the mask's pixels just below the new
    edge lie nearer than ``nearer_than_m``: something in front of the object, not the
    object, now makes the edge there.
    """
    now = top_edge_rows(mask, columns, depth_m=depth_m, refine_px=refine_px)
    return _column_shifts_px(reference_rows, now, columns, depth_m, nearer_than_m)


def _column_shifts_px(
    reference_rows: NDArray[np.float32],
    now: NDArray[np.float32],
    columns: slice,
    depth_m: NDArray[np.float32],
    nearer_than_m: float,
) -> NDArray[np.float32]:
    """:func:`top_edge_column_shifts` from the current edge's rows."""
    shift = (now - reference_rows).astype(np.float32)
    have = np.flatnonzero(np.isfinite(shift))
    if have.size:
        cols = (columns.start or 0) + have
        rows = now[have].astype(np.intp)
        below = np.full(have.size, np.inf, dtype=np.float32)
        for down in range(_OUTLINE_BELOW_PX):
            z = _depth_below(depth_m, rows, cols, down)
            below = np.minimum(below, np.where(z > 0, z, np.inf))
        shift[have[below < nearer_than_m]] = np.nan
    return shift


def _edge_depth_m(
    rows: NDArray[np.float32],
    depth_m: NDArray[np.float32],
    columns: slice,
    inset_px: int,
    otherwise_m: float,
) -> float:
    """The median depth ``inset_px`` rows inside the top edge ``rows`` (from
    :func:`top_edge_rows`), ``otherwise_m`` where no column has a reading there."""
    have, edge, cols = _edge_pixels(rows, columns)
    if not have.size:
        return otherwise_m
    z = _depth_below(depth_m, edge, cols, inset_px)
    z = z[z > 0]
    return float(np.median(z)) if z.size else otherwise_m


def run_shift_px(shifts: list[NDArray[np.float32]], min_run_px: int) -> float:
    """The largest shift that ``min_run_px`` neighbouring columns all exceed in one
    direction, on every frame of ``shifts`` (each :func:`top_edge_column_shifts`).

    A stretch of the object's edge moves together and stays moved; the static fingers'
    columns do not count against it, and something passing through the view holds the
    same columns for only a frame or two.
    """
    if not shifts or min_run_px < 1:
        return 0.0
    stack = np.stack(shifts)
    best = 0.0
    for signed in (stack, -stack):
        per_column = np.where(np.isfinite(signed), signed, -np.inf).min(axis=0)
        if per_column.size < min_run_px:
            continue
        runs = np.lib.stride_tricks.sliding_window_view(per_column, min_run_px).min(axis=1)
        best = max(best, float(runs.max()))
    return best


class Settling:
    """When the grasp has settled: the closure (or, without readings, the mask) has
    stopped changing for ``settle_frames`` frames.

    Settles once; later changes of the closure (a regrasp, the fingers closing on a
    falling object) do not suspend decisions.
    """

    def __init__(self, params: ReferenceParams = _DEFAULTS) -> None:
        self.params = params
        self._closures: deque[float] = deque(maxlen=params.settle_frames + 1)
        self._first: float | None = None
        self._stable_masks = 0
        self._last_mask: NDArray[np.bool_] | None = None
        self.settled = False

    def reset(self) -> None:
        """Start over (a new grasp)."""
        self.__init__(self.params)  # type: ignore[misc]

    def update(self, closure: float | None, mask: NDArray[np.bool_] | None) -> bool:
        """Feed one frame; True once settled."""
        if self.settled:
            return True
        p = self.params
        if closure is not None:
            if self._first is None:
                self._first = closure
            self._closures.append(closure)
            closed = closure - self._first >= 0.01 or closure >= 0.05
            full = len(self._closures) == self._closures.maxlen
            still = full and max(self._closures) - min(self._closures) <= (
                p.settle_tolerance * p.settle_frames
            )
            self.settled = bool(closed and still and mask is not None)
            return self.settled
        if mask is None:
            self._stable_masks = 0
            self._last_mask = None
            return False
        if self._last_mask is not None:
            inter = np.count_nonzero(mask & self._last_mask)
            union = np.count_nonzero(mask | self._last_mask)
            iou = inter / union if union else 0.0
            self._stable_masks = self._stable_masks + 1 if iou >= p.settle_iou else 0
        self._last_mask = mask
        self.settled = self._stable_masks >= p.settle_frames
        return self.settled


@dataclass
class _Reference:
    frame: int
    grey: NDArray[np.uint8]
    depth_m: NDArray[np.float32]
    mask: NDArray[np.bool_]
    index: NDArray[np.intp]
    area: int
    depth_window_m: tuple[float, float]
    object_depth_m: float
    #: The depth just inside the object's top edge (median over the gap's columns): the
    #: outline cue's pixels are millimetres there, not at the mask's median, which the
    #: palm and fingers may hold.
    edge_depth_m: float
    #: The object's nearest depth (2nd percentile): nearer than this by ``occlusion_m``
    #: is something in front of it.
    near_m: float
    region: NDArray[np.bool_]
    #: Every sampled object pixel in the gap, textured or not (the depth cue).
    all_index: NDArray[np.intp]
    #: The object's top edge in each column of the gap (the outline cue).
    top_rows: NDArray[np.float32]
    #: Depth averaged over 5x5 pixels (the depth cue).
    smooth_depth_m: NDArray[np.float32]
    #: The mask's bounding box, ``(x, y, width, height)``: the depth cues read each
    #: frame's smoothed depth only inside it.
    mask_box: tuple[int, int, int, int]
    #: The gripper's closure on the reference frame (None without readings).
    closure: float | None
    #: The mask eroded past its edges, where the smoothed depth mixes in what lies
    #: behind (the depth patch cue).
    patch_mask: NDArray[np.bool_]
    #: Chromaticity on the depth patch cue's grid (:func:`_same_look`).
    chroma: NDArray[np.float32]
    #: Chromaticity at ``all_index``, ``(N, 2)`` (:func:`_same_look_at`).
    all_chroma: NDArray[np.float32]
    #: At least ``hole_object_fraction`` of the mask is filled-in hole.
    hole_object: bool
    #: The mask's filled-in pixels, where it is a hole object (else None): the hole
    #: followed on later frames (``hole_follow``).
    hole: NDArray[np.bool_] | None


def textured_pixels(
    grey: NDArray[np.uint8], mask: NDArray[np.bool_], *, min_grey_per_px: float
) -> NDArray[np.bool_]:
    """The pixels of ``mask`` whose brightness gradient is at least ``min_grey_per_px``
    grey levels per pixel: where flow can be measured. A plain surface gives flow that is
    only propagated from its edges and the background, and does not vote."""
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    magnitude = cv2.magnitude(gx, gy) * np.float32(1.0 / 8.0)  # Sobel 3x3 gain
    return np.asarray(mask & (magnitude >= np.float32(min_grey_per_px)), dtype=bool)


def smooth_depth(
    depth_m: NDArray[np.float32],
    size_px: int = 5,
    *,
    box: tuple[int, int, int, int] | None = None,
) -> NDArray[np.float32]:
    """Depth averaged over ``size_px`` square neighbourhoods of readings (pixels without a
    reading neither count nor get one): per-pixel noise shrinks by the neighbourhood's
    size, a surface's displacement does not.

    With ``box`` (``x, y, width, height``), only the pixels inside it are smoothed (the
    same values as on the whole frame); the rest are 0.
    """
    if box is None:
        return _smooth_depth(depth_m, size_px)
    x, y, bw, bh = box
    h, w = depth_m.shape
    r = size_px // 2
    x0, y0 = max(0, x - r), max(0, y - r)
    x1, y1 = min(w, x + bw + r), min(h, y + bh + r)
    out = np.zeros(depth_m.shape, dtype=np.float32)
    crop = _smooth_depth(depth_m[y0:y1, x0:x1], size_px)
    out[y : y + bh, x : x + bw] = crop[y - y0 : y - y0 + bh, x - x0 : x - x0 + bw]
    return out


def _smooth_depth(depth_m: NDArray[np.float32], size_px: int) -> NDArray[np.float32]:
    valid = (depth_m > 0).astype(np.float32)
    values = np.where(depth_m > 0, depth_m, 0.0).astype(np.float32)
    total = cv2.boxFilter(values, -1, (size_px, size_px), normalize=False)
    count = cv2.boxFilter(valid, -1, (size_px, size_px), normalize=False)
    out = np.zeros_like(values)
    np.divide(total, count, out=out, where=count > 0)
    out[valid == 0] = 0.0
    return out


def depth_shift_mm(
    ref_depth_m: NDArray[np.float32],
    depth_m: NDArray[np.float32],
    index: NDArray[np.intp],
    *,
    occlusion_m: float = _DEFAULTS.occlusion_m,
    majority: float = 0.5,
    same_look: NDArray[np.bool_] | None = None,
) -> float:
    """How far the object's depth has changed at ``index``, in millimetres: the change
    the majority of its pixels exceed (S0's vote, on depth). Pixels without a reading on
    either frame, or now occluded by something nearer than ``occlusion_m``, do not count;
    nor, with ``same_look`` (one flag per ``index``), the pixels where the image changed;
    0.0 when fewer than a quarter of the pixels count. A rigid object pulled out along
    the camera's axis, or turning, changes depth in place, with or without texture; a
    plain surface that does so looks the same, a bar passing just in front of it (nearer
    by less than ``occlusion_m``) does not."""
    z_ref = ref_depth_m.ravel()[index]
    z_now = depth_m.ravel()[index]
    ok = (z_ref > 0) & (z_now > 0) & (z_now >= z_ref - np.float32(occlusion_m))
    if same_look is not None:
        ok &= same_look
    if ok.sum() < 0.25 * max(1, index.size):
        return 0.0
    return majority_value(np.abs(z_now[ok] - z_ref[ok]), majority) * 1000.0


def _patch_mask(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``mask`` with its speckle holes closed, then eroded by ``_PATCH_ERODE_PX``."""
    closed = cv2.morphologyEx(mask.view(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    size = 2 * _PATCH_ERODE_PX + 1
    eroded = cv2.erode(closed, np.ones((size, size), np.uint8)).view(bool)
    return np.asarray(eroded & mask, dtype=bool)


def chromaticity(colour: NDArray[np.uint8]) -> NDArray[np.float32]:
    """``(r, g) / (r + g + b)`` of an RGB image, ``(H, W, 2)``: unchanged when the light
    dims or brightens."""
    rgb = colour.astype(np.float32)
    total = rgb.sum(axis=2, keepdims=True) + np.float32(1.0)
    return np.asarray(rgb[..., :2] / total, dtype=np.float32)


def _same_look(
    ref: _Reference, colour: NDArray[np.uint8], grey: NDArray[np.uint8], step_px: int
) -> NDArray[np.bool_]:
    """On the grid of every ``step_px``-th pixel: where the image looks as on the
    reference frame (chromaticity within ``_PATCH_MAX_CHROMA``, brightness normalised
    over the reference mask within ``_PATCH_MAX_GREY``)."""
    mask = np.ascontiguousarray(ref.mask[::step_px, ::step_px])
    now_grey = normalise_brightness(np.ascontiguousarray(grey[::step_px, ::step_px]), mask)
    ok = cv2.absdiff(now_grey, ref.grey[::step_px, ::step_px]) <= _PATCH_MAX_GREY
    chroma = chromaticity(np.ascontiguousarray(colour[::step_px, ::step_px]))
    ok &= np.abs(chroma - ref.chroma).max(axis=2) <= _PATCH_MAX_CHROMA
    return ok


def _same_look_at(
    ref: _Reference, colour: NDArray[np.uint8], grey: NDArray[np.uint8]
) -> NDArray[np.bool_]:
    """:func:`_same_look` at the depth cue's pixels (``ref.all_index``), one flag each."""
    index = ref.all_index
    now_grey = normalise_brightness(grey, ref.mask).ravel()[index].astype(np.int16)
    ok = np.abs(now_grey - ref.grey.ravel()[index].astype(np.int16)) <= _PATCH_MAX_GREY
    chroma = chromaticity(colour.reshape(-1, 1, 3)[index])[:, 0]
    ok &= np.abs(chroma - ref.all_chroma).max(axis=1) <= _PATCH_MAX_CHROMA
    return np.asarray(ok, dtype=bool)


def see_through_hole(
    hole: NDArray[np.bool_], raw_depth_m: NDArray[np.float32], params: ReferenceParams = _DEFAULTS
) -> NDArray[np.bool_]:
    """The object's hole, closed, where depth is read through it; else nothing.

    A surface too near to measure is a hole with next to no readings inside; a
    transparent object is a hole with readings of what lies behind it between its
    blobs. When at least ``see_through_fraction`` of the closed hole reads beyond
    ``hole_depth_m`` + 5 cm, its colour is the background's too: its texture moves with
    the background, not with the object.

    Parameters
    ----------
    hole : ndarray, shape (H, W), bool
        The object's filled-in pixels (:func:`fill_near_holes`).
    raw_depth_m : ndarray, shape (H, W), float32
        The depth as read (0 or NaN: no reading).
    params : ReferenceParams

    Returns
    -------
    ndarray, shape (H, W), bool
        The closed hole when it is seen through; all False otherwise.
    """
    if not hole.any():
        return np.zeros(hole.shape, dtype=bool)
    size = max(3, _hole_close_px(params, hole.shape[1], 1)) | 1
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    closed = np.asarray(cv2.morphologyEx(hole.view(np.uint8), cv2.MORPH_CLOSE, disc)).view(bool)
    beyond = closed & (raw_depth_m > params.hole_depth_m + _SEE_THROUGH_BEYOND_M)
    if np.count_nonzero(beyond) >= params.see_through_fraction * np.count_nonzero(closed):
        return closed
    return np.zeros(hole.shape, dtype=bool)


def depth_cue_pixels(
    gap: NDArray[np.bool_], through: NDArray[np.bool_], *, min_fraction: float
) -> NDArray[np.bool_]:
    """The object's pixels the depth cue reads: ``gap`` clear of a seen-through hole.

    Where a transparent object is read through (:func:`see_through_hole`), the depth
    is the background's between its blobs and the filled-in constant on them; as the
    lift moves the background, the blobs change and the 5x5 smoothed depth there
    changes with them, with the object at rest. The cue keeps 2 px (its smoothing)
    clear of the hole; when less than ``min_fraction`` of ``gap`` is left (a rim), the
    object has no depth cue and the outline judges it.

    Parameters
    ----------
    gap : ndarray, shape (H, W), bool
        The object's pixels in the gap band.
    through : ndarray, shape (H, W), bool
        The seen-through hole, or all False.
    min_fraction : float
        The least fraction of ``gap`` kept.

    Returns
    -------
    ndarray, shape (H, W), bool

    Examples
    --------
    >>> gap = np.zeros((10, 10), bool); gap[2:8, 2:8] = True
    >>> int(depth_cue_pixels(gap, np.zeros_like(gap), min_fraction=0.1).sum())
    36
    >>> through = np.zeros_like(gap); through[2:8, 5:8] = True
    >>> int(depth_cue_pixels(gap, through, min_fraction=0.1).sum())
    6
    >>> int(depth_cue_pixels(gap, through, min_fraction=0.2).sum())
    0
    """
    if not through.any():
        return gap
    near_hole = cv2.dilate(through.view(np.uint8), np.ones((5, 5), np.uint8)).view(bool)
    surface: NDArray[np.bool_] = np.asarray(gap & ~near_hole, dtype=bool)
    if surface.sum() < min_fraction * gap.sum():
        return np.zeros(gap.shape, dtype=bool)
    return surface


def _measured(filled: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Pixels whose 5x5 smoothed depth holds no filled-in (unmeasured) depth."""
    if not filled.any():
        return np.ones(filled.shape, dtype=bool)
    near = cv2.dilate(filled.view(np.uint8), np.ones((5, 5), np.uint8)).view(bool)
    return ~near


def depth_patch_shift_mm(
    ref_depth_m: NDArray[np.float32],
    depth_m: NDArray[np.float32],
    mask: NDArray[np.bool_],
    *,
    min_side_cells: int,
    step_px: int,
    min_change_mm: float,
    occlusion_m: float = _DEFAULTS.occlusion_m,
    same_look: NDArray[np.bool_] | None = None,
) -> float:
    """The depth change of the largest patch of ``mask`` that moved as one, millimetres.

    On a grid of every ``step_px``-th pixel of ``mask``, the cells whose (smoothed)
    depth changed by more than ``min_change_mm`` the same way, towards or away from the
    camera, are labelled into 4-connected patches. A patch counts when it holds a square
    of ``min_side_cells`` by ``min_side_cells`` cells (a part of the object that moved,
    not the thin strip along an edge that a small motion uncovers); the largest that
    counts gives the median of its changes. Cells without a reading on either frame, or
    now occluded by something nearer than ``occlusion_m``, are in no patch; nor, with
    ``same_look`` (on the grid), the cells outside it, where the image changed: a plain
    surface that moves along the view looks the same, a bar passing just in front of it
    does not. 0.0 without such a patch.

    The majority vote of :func:`depth_shift_mm` misses an object that is one surface
    with the fingers and palm around it, which do not move; this finds the part that did.
    """
    z_ref = ref_depth_m[::step_px, ::step_px]
    z_now = depth_m[::step_px, ::step_px]
    inside = mask[::step_px, ::step_px] & (z_ref > 0) & (z_now > 0)
    inside &= z_now >= z_ref - np.float32(occlusion_m)
    if same_look is not None:
        inside &= same_look
    side = max(1, min_side_cells)
    if np.count_nonzero(inside) < side * side:
        return 0.0
    change_mm = (z_now - z_ref) * np.float32(1000.0)
    cut = np.float32(min_change_mm)
    inside_u8 = (mask[::step_px, ::step_px]).view(np.uint8)
    square = np.ones((side, side), np.uint8)
    best = 0.0
    for moved in (inside & (change_mm > cut), inside & (change_mm < -cut)):
        if np.count_nonzero(moved) < side * side:
            continue
        # Cells a speckle left without a reading do not split a patch.
        closed = cv2.morphologyEx(moved.view(np.uint8), cv2.MORPH_CLOSE, _CELL_CLOSING)
        cells = np.asarray(closed, dtype=np.uint8) & inside_u8
        core = cv2.erode(cells, square, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        if not core.any():
            continue
        count, labels, stats, _ = cv2.connectedComponentsWithStats(cells, connectivity=4)
        holding = np.unique(labels[core.view(bool)])
        largest = int(holding[np.argmax(stats[holding, cv2.CC_STAT_AREA])])
        best = max(best, float(np.median(np.abs(change_mm[labels == largest]))))
    return best


class ReferenceSlipDetector:
    """Streaming wrist-camera slip detector: one :class:`SlipEvent` per frame.

    ``SlipEvent.displacement_mm`` is the decision score (``slip`` is ``displacement_mm >
    reference.threshold_mm``); ``magnitude_px`` and ``direction_deg`` are the object's
    median image motion since the reference. Frames before the grasp settled are not
    valid (reason ``"grasp not settled"``).

    Parameters
    ----------
    params : SlipParams
        ``params.reference`` holds this detector's settings; ``params.majority`` is the
        vote's majority, ``params.fingers`` the optional finger calibration.
    intrinsics : Intrinsics or None
        The camera's; without them (or for another frame size) a pinhole with
        ``reference.assumed_hfov_deg`` is assumed.
    """

    def __init__(
        self, params: SlipParams = SlipParams(), *, intrinsics: Intrinsics | None = None
    ) -> None:
        self.params = params
        self._intrinsics_given = intrinsics
        self._fingers = FingerModel.from_params(params.fingers)
        self._engine = cv2.DISOpticalFlow.create(DIS_PRESETS[params.reference.dis_preset])
        self.reset()

    def reset(self) -> None:
        """Forget the grasp (call between grasps)."""
        self._size: tuple[int, int] | None = None
        self._intrinsics: Intrinsics | None = None
        self._settling = Settling(self.params.reference)
        self._reference: _Reference | None = None
        self._recent: deque[float] = deque(maxlen=self.params.reference.persist_frames)
        self._edge_shifts: deque[NDArray[np.float32]] = deque(
            maxlen=self.params.reference.persist_frames
        )
        self._slipping = False
        self._still_frames = 0
        #: Pixels of this frame whose depth was measured, not filled in (the depth patch).
        self._measured: NDArray[np.bool_] = np.ones((0, 0), dtype=bool)
        # This frame's filled-in pixels (for the reference).
        self._filled: NDArray[np.bool_] = np.zeros((0, 0), dtype=bool)
        self._previous: tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.bool_]] | None = (
            None
        )

    def update(self, frame: Frame) -> SlipEvent:
        """Judge ``frame`` against the settled grasp (see :meth:`analyse`)."""
        return self.analyse(frame).event

    def analyse(self, frame: Frame) -> SlipAnalysis:
        """Like :meth:`update`, also returning the object mask and the flow."""
        p = self.params.reference
        size = (frame.height, frame.width)
        if self._size is not None and size != self._size:
            old = self._size
            self.reset()
            self._size = size
            return self._invalid(
                frame, f"frame size changed from {old[1]}x{old[0]} to {size[1]}x{size[0]}", None
            )
        self._size = size
        if self._intrinsics is None:
            self._intrinsics = intrinsics_or_assumed(
                self._intrinsics_given, frame.width, frame.height, hfov_deg=p.assumed_hfov_deg
            )
        k = self._intrinsics
        if frame.depth is None:
            return self._invalid(frame, "no depth (the default detector needs depth)", None)
        if min(size) < _DIS_MIN_SIDE_PX:
            return self._invalid(frame, f"frame too small ({size[1]}x{size[0]} px)", None)
        fingers: tuple[float | None, float | None] = (None, None)
        if self._fingers.calibrated and frame.gripper is not None:
            fingers = self._fingers.positions_px(frame.gripper)
        ref = self._reference
        raw_depth = frame.depth
        if not (raw_depth > 0).any():
            return self._invalid(frame, "no depth readings", None)
        band = _gap_band(frame.width, k, p.gap_width_fraction)
        depth, filled = fill_near_holes(
            raw_depth, params=p, band=band, follow=None if ref is None else ref.hole
        )
        self._measured = _measured(filled)
        self._filled = filled
        found = _find_object_at_step(
            depth,
            k,
            p,
            not_support=filled if ref is None else filled | ref.region,
            follow=None if ref is None else ref.mask,
            depth_window_m=None if ref is None else ref.depth_window_m,
            fingers_x_px=fingers,
            filled=filled if ref is None else None,  # for the palm rule: no follow
        )
        closure = None
        if frame.gripper is not None:
            closure = frame.gripper.closure
        grey = to_grey(frame.colour)
        if ref is None:
            if not self._settling.update(closure, found.mask):
                return self._invalid(frame, found.reason or "grasp not settled", found)
            assert found.mask is not None
            self._take_reference(frame, grey, depth, found.mask)
            return self._judged(frame, found, 0.0, None, None, depth=depth, grey=grey)
        if (
            p.closure_lost_change > 0
            and closure is not None
            and ref.closure is not None
            and closure - ref.closure > p.closure_lost_change
        ):
            # The fingers ran on past the object: it left them, whatever the camera
            # finds between them.
            return self._judged(
                frame,
                found,
                p.lost_mm,
                None,
                None,
                lost=True,
                reason="fingers closed past the object",
            )
        if found.mask is None:
            return self._judged(frame, found, p.lost_mm, None, None, lost=True)
        mask = found.mask & ref.region
        if mask.sum() < p.lost_fraction * ref.area:
            return self._judged(frame, found, p.lost_mm, None, None, lost=True)
        box = _box((ref.mask, mask), _CROP_MARGIN_PX)
        displacement: Displacement | None = None
        flow: NDArray[np.float32] | None = None
        # Both depth cues read it at the reference mask's pixels only.
        smoothed = smooth_depth(depth, box=ref.mask_box)

        def depth_majority(look: NDArray[np.bool_] | None) -> float:
            return depth_shift_mm(
                ref.smooth_depth_m,
                smoothed,
                ref.all_index,
                occlusion_m=p.occlusion_m,
                majority=self.params.majority,
                same_look=look,
            )

        score = depth_majority(None)
        if p.depth_look and score > p.threshold_mm:
            # Only where the depth moved (most frames: not): does the object still look
            # as it did there, or is something else in front of it?
            score = depth_majority(_same_look_at(ref, frame.colour, grey))
        if p.depth_patch_min_mm > 0:
            step = 2 * p.mask_step_px
            side_px = p.depth_patch_min_mm / 1000.0 * 0.5 * (k.fx + k.fy) / ref.object_depth_m
            measured = ref.patch_mask & self._measured

            def patch(look: NDArray[np.bool_] | None) -> float:
                return depth_patch_shift_mm(
                    ref.smooth_depth_m,
                    smoothed,
                    measured,
                    min_side_cells=max(2, int(round(side_px / step))),
                    step_px=step,
                    min_change_mm=0.5 * p.threshold_mm,
                    occlusion_m=p.occlusion_m,
                    same_look=look,
                )

            # The look is compared only where a patch moved (most frames: none).
            if patch(None) > 0.0:
                score = max(score, patch(_same_look(ref, frame.colour, grey, step)))
        if ref.index.size:
            # The same pixels on both frames set the brightness scale, so a change of
            # mask does not read as a change of light.
            current = normalise_brightness(grey, ref.mask)
            displacement, flow = measure_displacement(
                ref.grey,
                ref.depth_m,
                ref.index,
                current,
                depth,
                box,
                k,
                params=p,
                majority=self.params.majority,
                flow_engine=self._engine,
            )
            if displacement.voters < p.min_voters_fraction * max(1, displacement.samples):
                return self._invalid(frame, "object occluded", found)
        flow_mm = 0.0 if displacement is None else displacement.majority_mm
        outline_mm: float | None = None
        if p.silhouette:
            mean_f = 0.5 * (k.fx + k.fy)
            edge_z = ref.edge_depth_m if p.outline_edge_depth else ref.object_depth_m
            mm_per_px = edge_z * 1000.0 / mean_f
            # The current edge, found once for both counts.
            now_rows = top_edge_rows(
                found.mask,
                band,
                depth_m=depth,
                refine_px=_outline_refine_px(p),
                from_rows=ref.top_rows,
            )
            shift_px = _edge_shift_px(ref.top_rows, now_rows, self.params.majority)
            score = max(score, p.outline_gain * shift_px * mm_per_px)
            both = np.isfinite(now_rows) & np.isfinite(ref.top_rows)
            if np.count_nonzero(both) >= _MIN_EDGE_COLUMNS:
                outline_mm = shift_px * mm_per_px  # else no top edge in view to go by
            if p.outline_min_width_mm > 0:
                run_px = max(3, int(round(p.outline_min_width_mm / 1000.0 * mean_f / edge_z)))
                self._edge_shifts.append(
                    _column_shifts_px(
                        ref.top_rows, now_rows, band, depth, ref.near_m - p.occlusion_m
                    )
                )
                run_mm = run_shift_px(list(self._edge_shifts), run_px) * mm_per_px
                score = max(score, p.outline_run_gain * run_mm)
                if outline_mm is not None:
                    outline_mm = max(outline_mm, run_mm)
        if p.flow_within_outline and outline_mm is not None and ref.hole_object:
            # What moves on a hole may be what lies behind it: only as far as the
            # outline moved.
            flow_mm = min(flow_mm, p.hole_flow_outline_ratio * outline_mm)
        score = max(score, flow_mm)
        if self._slipping:
            self._follow_motion(grey, depth, mask)
        flow_in_box = None if flow is None else (flow, box)
        return self._judged(frame, found, score, displacement, flow_in_box, depth=depth, grey=grey)

    def _follow_motion(
        self, grey: NDArray[np.uint8], depth_m: NDArray[np.float32], mask: NDArray[np.bool_]
    ) -> None:
        """After a slip: how far the object moved since the last frame, and how many
        frames in a row it has stayed within ``rest_mm`` (at rest)."""
        p = self.params.reference
        k = self._intrinsics
        assert k is not None
        previous = self._previous
        if previous is not None:
            prev_grey, prev_depth, prev_mask = previous
            box = _box((prev_mask, mask), _CROP_MARGIN_PX)
            step, _ = measure_displacement(
                normalise_brightness(prev_grey, prev_mask),
                prev_depth,
                _sample_index(prev_mask, p.sample_pixels, p.erode_px),
                normalise_brightness(grey, prev_mask),
                depth_m,
                box,
                k,
                params=p,
                majority=self.params.majority,
                flow_engine=self._engine,
            )
            self._still_frames = self._still_frames + 1 if step.majority_mm < p.rest_mm else 0
        self._previous = (grey, depth_m, mask)

    def _in_gap(self, mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """``mask`` within the gap band, where it keeps enough pixels (the fingers and
        what lies under them, outside the gap, do not vote)."""
        k = self._intrinsics
        assert k is not None
        band = _gap_band(mask.shape[1], k, self.params.reference.gap_width_fraction)
        inside = np.zeros_like(mask)
        inside[:, band] = mask[:, band]
        return inside if inside.sum() >= 0.2 * mask.sum() else mask

    def _take_reference(
        self,
        frame: Frame,
        grey: NDArray[np.uint8],
        depth_m: NDArray[np.float32],
        mask: NDArray[np.bool_],
    ) -> None:
        p = self.params.reference
        zs = depth_m[mask]
        near, far = float(np.percentile(zs, 2)), float(np.percentile(zs, 98))
        # The object may turn or come nearer by a few centimetres before it is lost.
        window = (max(0.0, near - 0.05), far + 0.05)
        depth = float(np.median(zs))
        k = self._intrinsics
        assert k is not None
        reach_px = max(3, int(round(p.silhouette_reach_mm / 1000.0 * 0.5 * (k.fx + k.fy) / depth)))
        size = 2 * reach_px + 1
        region = cv2.dilate(
            mask.view(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
        ).view(bool)
        gap = self._in_gap(mask)
        # Behind a transparent object's hole lies what the flow would follow instead,
        # and its depth is the background's or the filled-in constant: neither the flow
        # nor the depth cue reads it (the outline still does).
        assert frame.depth is not None  # a frame without depth is never a reference
        through = see_through_hole(mask & self._filled, frame.depth, p)
        voting = gap & ~through
        textured = textured_pixels(grey, voting, min_grey_per_px=p.texture_min_grey_per_px)
        index = _sample_index(textured, p.sample_pixels, p.erode_px, within=voting)
        if textured.sum() < p.min_textured_fraction * gap.sum():
            index = np.zeros(0, dtype=np.intp)  # too plain for flow: outline and depth only
        surface = depth_cue_pixels(gap, through, min_fraction=p.min_textured_fraction)
        all_index = _sample_index(surface, p.sample_pixels, p.erode_px)
        band = _gap_band(mask.shape[1], k, p.gap_width_fraction)
        top_rows = top_edge_rows(mask, band, depth_m=depth_m, refine_px=_outline_refine_px(p))
        hole = mask & self._filled
        hole_object = bool(
            np.count_nonzero(hole) >= p.hole_object_fraction * np.count_nonzero(mask)
        )
        self._reference = _Reference(
            frame=frame.index,
            grey=normalise_brightness(grey, mask),
            depth_m=depth_m.copy(),
            mask=mask.copy(),
            index=index,
            all_index=all_index,
            smooth_depth_m=smooth_depth(depth_m),
            mask_box=_box((mask,), 0),
            closure=None if frame.gripper is None else frame.gripper.closure,
            patch_mask=_patch_mask(mask) & self._measured,
            chroma=chromaticity(
                np.ascontiguousarray(frame.colour[:: 2 * p.mask_step_px, :: 2 * p.mask_step_px])
            ),
            all_chroma=chromaticity(frame.colour.reshape(-1, 1, 3)[all_index])[:, 0],
            top_rows=top_rows,
            area=int(mask.sum()),
            depth_window_m=window,
            near_m=near,
            object_depth_m=depth,
            edge_depth_m=_edge_depth_m(top_rows, depth_m, band, p.mask_step_px, depth),
            region=region,
            hole_object=hole_object,
            hole=hole if hole_object else None,
        )
        self._slipping = False
        self._still_frames = 0
        self._previous = None
        self._recent.clear()
        self._edge_shifts.clear()

    def _judged(
        self,
        frame: Frame,
        found: GeometryMask,
        score_mm: float,
        displacement: Displacement | None,
        flow: tuple[NDArray[np.float32], tuple[int, int, int, int]] | None,
        *,
        depth: NDArray[np.float32] | None = None,
        grey: NDArray[np.uint8] | None = None,
        lost: bool = False,
        reason: str = "object lost",
    ) -> SlipAnalysis:
        p = self.params.reference
        # A slip is motion that lasts: the score is the displacement kept over the last
        # persist_frames frames, so a one-frame glitch does not fire.
        self._recent.append(score_mm)
        score_mm = min(self._recent)
        slip = score_mm > p.threshold_mm
        if slip and not self._slipping:
            self._slipping = True
            self._still_frames = 0
            if found.mask is not None and depth is not None and grey is not None:
                self._previous = (grey, depth, found.mask)
        # After a slip, once the object has come to rest, measure from where it is now.
        if (
            not lost
            and self._slipping
            and self._still_frames >= p.rest_frames
            and found.mask is not None
            and depth is not None
            and grey is not None
        ):
            self._take_reference(frame, grey, depth, found.mask)
        event = SlipEvent(
            frame=frame.index,
            stamp_s=frame.stamp_s,
            slip=slip,
            magnitude_px=None if displacement is None else displacement.image_px,
            direction_deg=None if displacement is None else displacement.direction_deg,
            layer=None,
            valid=True,
            reason=reason if lost else None,
            displacement_mm=score_mm,
        )
        obj = ObjectMask(ellipse=None, mask=found.mask, finger_x_px=(None, None))
        return SlipAnalysis(
            event=event,
            object=obj,
            layers=(),
            flow=None if flow is None else flow[0],
            flow_box=None if flow is None else flow[1],
        )

    def _invalid(self, frame: Frame, reason: str, found: GeometryMask | None) -> SlipAnalysis:
        obj = None
        if found is not None:
            obj = ObjectMask(
                ellipse=None, mask=found.mask, finger_x_px=(None, None), reason=found.reason
            )
        return SlipAnalysis(
            event=SlipEvent.invalid(frame.index, frame.stamp_s, reason),
            object=obj,
            layers=(),
            flow=None,
            flow_box=None,
        )


def slip_detector_for(
    params: SlipParams,
    *,
    camera: CameraPlacement = "eye-in-hand",
    intrinsics: Intrinsics | None = None,
    has_depth: bool = True,
) -> ReferenceSlipDetector | SlipDetector:
    """The slip detector ``params`` asks for on this camera.

    ``params.method == "reference"`` on a wrist camera (``eye-in-hand``) with depth gives
    :class:`ReferenceSlipDetector`; S0's temporal layers (:class:`SlipDetector`)
    otherwise: an external camera sees the gripper move and needs S0's stabilisation,
    and a source without depth (a video) has no geometry to find the object by.
    """
    if params.method == "reference" and camera == "eye-in-hand" and has_depth:
        return ReferenceSlipDetector(params, intrinsics=intrinsics)
    return SlipDetector(params, camera=camera)
