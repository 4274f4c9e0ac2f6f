"""The held object's 6-DoF motion relative to the camera, from an RGB-D stream.

S3 recovers the in-hand object's rigid motion from points the slip sensors follow. With
an eye-in-hand RGB-D camera the same registration works on points the camera follows:
Shi-Tomasi corners on the object in the previous frame are tracked into the current frame
by pyramidal Lucas-Kanade with a forward-backward check (:mod:`gripsight.tactile.lk`),
both ends are back-projected with their depth, and the rigid motion most of them agree
with is found by RANSAC (:func:`~gripsight.motion.registration.ransac_rigid_motion`).
Points at depth edges (object borders, holes) are dropped: their depth mixes two
surfaces.

All motions are in the camera frame and map the previous frame's points to the current
frame's: ``q = R p + t``. :class:`VisionMotionTracker` composes them into the object's
pose relative to the first frame, ``pose_k = step_k @ pose_{k-1}``.

References
----------
S3, "Calculating of R and T" and "Detection of object's continuous track"; S0 §2.2 for
the depth mask of the near object; J. Shi and C. Tomasi, "Good features to track", 1994;
J.-Y. Bouguet, "Pyramidal implementation of the Lucas Kanade feature tracker", 2000.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import BackgroundParams, VisionMotionParams
from gripsight.errors import InputError
from gripsight.frames import Frame, Intrinsics
from gripsight.motion.registration import RigidMotion, ransac_rigid_motion
from gripsight.slip.background import remove_background
from gripsight.tactile.lk import detect_corners, track_points

__all__ = [
    "VisionMotionParams",
    "VisionStep",
    "back_project",
    "object_mask_from_depth",
    "estimate_frame_motion",
    "VisionMotionTracker",
]

BoolImage = NDArray[np.bool_]
DepthImage = NDArray[np.float32]
PixelPoints = NDArray[np.float32]

_NEIGHBOURHOOD_OFFSETS_PX = tuple((dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1))


@dataclass(frozen=True, eq=False)
class VisionStep:
    """The object's motion between two frames, as the camera sees it.

    Parameters
    ----------
    motion : RigidMotion
        Previous frame's camera-frame points to the current frame's (``q = R p + t``),
        fitted to the inliers; the identity when not valid.
    valid : bool
        False when no motion could be measured; ``reason`` says why.
    reason : str or None
        ``"no depth"``, ``"no object pixels"``, ``"too few corners"``, ``"too few
        points"`` (tracked with usable depth in both frames), ``"too few inliers"``, or
        ``"first frame"`` (:class:`VisionMotionTracker` has nothing to compare with yet);
        None when valid.
    corners : int
        Corners detected in the previous frame.
    tracked : int
        Of those, the ones tracked into the current frame with usable depth at both ends:
        the correspondences RANSAC saw.
    inliers : int
        Correspondences the motion agrees with.
    previous_xy, current_xy : ndarray, shape (tracked, 2), float32
        The tracked points in the previous and current frame, pixels.
    inlier_mask : ndarray, shape (tracked,), bool
        Which of them are inliers.
    """

    motion: RigidMotion
    valid: bool
    reason: str | None
    corners: int
    tracked: int
    inliers: int
    previous_xy: PixelPoints
    current_xy: PixelPoints
    inlier_mask: NDArray[np.bool_]


def _check_depth(name: str, depth: DepthImage) -> None:
    if not isinstance(depth, np.ndarray) or depth.ndim != 2:
        got = getattr(depth, "shape", type(depth).__name__)
        raise InputError(f"{name}: expected an (H, W) depth image in metres, got {got}")


def _check_intrinsics(intrinsics: Intrinsics, shape: tuple[int, ...]) -> None:
    if not isinstance(intrinsics, Intrinsics):
        raise InputError(f"intrinsics: expected Intrinsics, got {type(intrinsics).__name__}")
    if (intrinsics.height, intrinsics.width) != tuple(shape[:2]):
        raise InputError(
            f"intrinsics: expected size {shape[1]}x{shape[0]} like the frames, "
            f"got {intrinsics.width}x{intrinsics.height}"
        )


def back_project(
    points_xy: NDArray[np.floating],
    depth: DepthImage,
    intrinsics: Intrinsics,
    *,
    interpolation: Literal["bilinear", "nearest"] = "bilinear",
) -> NDArray[np.float64]:
    """Camera-frame 3D points of image points with their depth.

    ``X = (u - cx) Z / fx``, ``Y = (v - cy) Z / fy``, ``Z`` = the depth at ``(u, v)``
    (pixel centres at integer coordinates, as OpenCV).

    Parameters
    ----------
    points_xy : ndarray, shape (N, 2)
        Image points, x (column) and y (row) in pixels, subpixel allowed.
    depth : ndarray, shape (H, W), float
        Depth (z) in metres, NaN (or <= 0) where there is no reading.
    intrinsics : Intrinsics
        The camera that took ``depth``; its size must match.
    interpolation : {"bilinear", "nearest"}
        ``"bilinear"``: from the 4 pixels around the point (NaN when any of those with a
        positive weight has no reading); ``"nearest"``: the nearest pixel.

    Returns
    -------
    ndarray, shape (N, 3), float64
        Points in metres; a row of NaN where the depth is missing or the point is off the
        image.

    Examples
    --------
    >>> import numpy as np
    >>> k = Intrinsics(width=4, height=3, fx=2.0, fy=2.0, cx=1.5, cy=1.0)
    >>> d = np.full((3, 4), 0.5, dtype=np.float32)
    >>> back_project(np.array([[2.5, 1.0]]), d, k).tolist()
    [[0.25, 0.0, 0.5]]
    """
    _check_depth("depth", depth)
    _check_intrinsics(intrinsics, depth.shape)
    xy = np.asarray(points_xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise InputError(f"points_xy: expected shape (N, 2), got {xy.shape}")
    if interpolation not in ("bilinear", "nearest"):
        raise InputError(f"interpolation: expected 'bilinear' or 'nearest', got {interpolation!r}")
    height, width = depth.shape
    values = np.asarray(depth, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        values = np.where(values > 0, values, np.nan)
    u, v = xy[:, 0], xy[:, 1]
    with np.errstate(invalid="ignore"):
        inside = (u >= 0) & (u <= width - 1) & (v >= 0) & (v <= height - 1)
    uc = np.where(inside, u, 0.0)
    vc = np.where(inside, v, 0.0)
    if interpolation == "nearest":
        z = values[np.rint(vc).astype(np.intp), np.rint(uc).astype(np.intp)]
    else:
        x0 = np.minimum(np.floor(uc).astype(np.intp), width - 2 if width > 1 else 0)
        y0 = np.minimum(np.floor(vc).astype(np.intp), height - 2 if height > 1 else 0)
        x1 = np.minimum(x0 + 1, width - 1)
        y1 = np.minimum(y0 + 1, height - 1)
        fx, fy = uc - x0, vc - y0
        z = np.zeros(len(xy))
        for rows, cols, weight in (
            (y0, x0, (1 - fx) * (1 - fy)),
            (y0, x1, fx * (1 - fy)),
            (y1, x0, (1 - fx) * fy),
            (y1, x1, fx * fy),
        ):
            z = z + np.where(weight > 0, values[rows, cols] * weight, 0.0)
    z = np.where(inside, z, np.nan)
    points = np.empty((len(xy), 3), dtype=np.float64)
    points[:, 0] = (u - intrinsics.cx) * z / intrinsics.fx
    points[:, 1] = (v - intrinsics.cy) * z / intrinsics.fy
    points[:, 2] = z
    return points


def object_mask_from_depth(
    depth: DepthImage, *, params: VisionMotionParams = VisionMotionParams()
) -> BoolImage:
    """Pixels where corners are looked for: with a depth reading, and near with ``"depth"``.

    Parameters
    ----------
    depth : ndarray, shape (H, W), float32
        Depth in metres, NaN for no reading.
    params : VisionMotionParams
        ``mask`` and ``max_depth_m``.

    Returns
    -------
    ndarray, shape (H, W), bool

    References
    ----------
    S0 §2.2: depth background removal (here without counting missing depth as near: a
    point needs its depth).
    """
    _check_depth("depth", depth)
    with np.errstate(invalid="ignore"):
        measured = np.asarray(depth > 0)
    if params.mask == "none":
        return measured
    background = BackgroundParams(max_depth_m=params.max_depth_m, no_reading_as_near=False)
    return remove_background(np.asarray(depth, dtype=np.float32), params=background)


def _smooth_depth(points_xy: PixelPoints, depth: DepthImage, max_jump_m: float) -> BoolImage:
    """True where the 3 x 3 pixels around each point all have depth within ``max_jump_m``."""
    height, width = depth.shape
    cols = np.clip(np.rint(points_xy[:, 0]).astype(np.intp), 0, width - 1)
    rows = np.clip(np.rint(points_xy[:, 1]).astype(np.intp), 0, height - 1)
    samples = np.stack(
        [
            depth[np.clip(rows + dy, 0, height - 1), np.clip(cols + dx, 0, width - 1)]
            for dy, dx in _NEIGHBOURHOOD_OFFSETS_PX
        ],
        axis=1,
    ).astype(np.float64)
    with np.errstate(invalid="ignore"):
        measured = np.all(samples > 0, axis=1)  # False for NaN
        span = samples.max(axis=1) - samples.min(axis=1)
        ok: BoolImage = measured & (span <= max_jump_m)
    return ok


def _away_from_edges(region: BoolImage, depth: DepthImage, params: VisionMotionParams) -> BoolImage:
    """``region`` less what lies within ``edge_margin_px`` of its border or a depth edge."""
    values = np.asarray(depth, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        missing = ~(values > 0)
    square = np.ones((3, 3), dtype=np.uint8)
    highest = cv2.dilate(np.where(missing, np.float32(0.0), values), square)
    lowest = cv2.erode(np.where(missing, np.float32(np.inf), values), square)
    edges = missing | ((highest - lowest) > params.max_depth_jump_m)
    usable = (region & ~edges).astype(np.uint8)
    if params.edge_margin_px > 0:
        size = 2 * params.edge_margin_px + 1
        kernel = np.ones((size, size), dtype=np.uint8)
        usable = np.asarray(cv2.erode(usable, kernel), dtype=np.uint8)
    out: BoolImage = usable.astype(bool)
    return out


def _grey(colour: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return np.asarray(cv2.cvtColor(colour, cv2.COLOR_RGB2GRAY), dtype=np.uint8)


def _step(
    reason: str | None,
    *,
    corners: int = 0,
    previous_xy: PixelPoints | None = None,
    current_xy: PixelPoints | None = None,
    motion: RigidMotion | None = None,
    inlier_mask: NDArray[np.bool_] | None = None,
) -> VisionStep:
    empty = np.zeros((0, 2), dtype=np.float32)
    prev = empty if previous_xy is None else previous_xy
    cur = empty if current_xy is None else current_xy
    mask = np.zeros(len(prev), dtype=bool) if inlier_mask is None else inlier_mask
    return VisionStep(
        motion=RigidMotion.identity() if motion is None else motion,
        valid=reason is None,
        reason=reason,
        corners=corners,
        tracked=len(prev),
        inliers=int(mask.sum()),
        previous_xy=prev,
        current_xy=cur,
        inlier_mask=mask,
    )


def estimate_frame_motion(
    previous: Frame,
    current: Frame,
    *,
    intrinsics: Intrinsics,
    params: VisionMotionParams = VisionMotionParams(),
    object_mask: BoolImage | None = None,
) -> VisionStep:
    """The object's rigid motion from one RGB-D frame to the next, in the camera frame.

    Corners are detected on the grey previous frame inside the object mask, away from its
    border and from depth edges (``edge_margin_px``), tracked into
    the current frame (pyramidal LK with the forward-backward check), back-projected with
    each frame's depth (bilinear), and registered by RANSAC; points on depth edges in
    either frame, and with ``mask="depth"`` points that are not near in the current
    frame, are dropped before.

    Parameters
    ----------
    previous, current : Frame
        Consecutive frames with depth, same size.
    intrinsics : Intrinsics
        The camera (colour and depth registered to it).
    params : VisionMotionParams
    object_mask : ndarray, shape (H, W), bool, optional
        Where the object is in the previous frame (from another stage, e.g.
        :func:`gripsight.slip.detector.find_object`); replaces the mask of ``params.mask``
        (pixels without depth are still skipped).

    Returns
    -------
    VisionStep
        ``valid=False`` with a reason when a frame has no depth, the mask is empty, or
        too few points or inliers remain.

    References
    ----------
    S3, "Calculating of R and T"; S0 §2.2 (depth mask).

    Examples
    --------
    >>> from gripsight.sources.synthetic_rigid import (
    ...     RigidScene, object2camera_from, render_rigid_view)
    >>> scene = RigidScene()
    >>> a = render_rigid_view(scene, object2camera_from((0.0, 0.0, 0.3))).to_frame(0, 0.0)
    >>> b = render_rigid_view(scene, object2camera_from((0.002, 0.0, 0.3))).to_frame(1, 0.1)
    >>> step = estimate_frame_motion(a, b, intrinsics=scene.intrinsics)
    >>> step.valid, ((step.motion.translation_m * 1000).round(1) + 0.0).tolist()
    (True, [2.0, 0.0, 0.0])
    """
    for name, frame in (("previous", previous), ("current", current)):
        if not isinstance(frame, Frame):
            raise InputError(f"{name}: expected a Frame, got {type(frame).__name__}")
    if current.colour.shape != previous.colour.shape:
        raise InputError(
            f"current: expected size {previous.colour.shape[:2]} like previous, "
            f"got {current.colour.shape[:2]}"
        )
    _check_intrinsics(intrinsics, previous.colour.shape)
    if object_mask is not None and (
        not isinstance(object_mask, np.ndarray) or object_mask.shape != previous.colour.shape[:2]
    ):
        got = getattr(object_mask, "shape", type(object_mask).__name__)
        raise InputError(
            f"object_mask: expected a bool array of shape {previous.colour.shape[:2]}, got {got}"
        )
    if previous.depth is None or current.depth is None:
        return _step("no depth")
    prev_depth, cur_depth = previous.depth, current.depth
    with np.errstate(invalid="ignore"):
        measured = np.asarray(prev_depth > 0)
    if not measured.any() or not np.any(cur_depth > 0):
        return _step("no depth")
    if object_mask is not None:
        region = measured & object_mask.astype(bool)
    else:
        region = object_mask_from_depth(prev_depth, params=params)
    if not region.any():
        return _step("no object pixels")
    region = _away_from_edges(region, prev_depth, params)

    grey_prev, grey_cur = _grey(previous.colour), _grey(current.colour)
    corners = detect_corners(grey_prev, mask=region, params=params.corner_params)
    if len(corners) < params.min_inliers:
        return _step("too few corners", corners=len(corners))
    moved, found = track_points(grey_prev, grey_cur, corners, params=params.lk)
    keep = found & _smooth_depth(corners, prev_depth, params.max_depth_jump_m)
    keep &= _smooth_depth(moved, cur_depth, params.max_depth_jump_m)
    points_from = back_project(corners, prev_depth, intrinsics)
    points_to = back_project(moved, cur_depth, intrinsics)
    keep &= np.isfinite(points_from).all(axis=1) & np.isfinite(points_to).all(axis=1)
    if params.mask == "depth" and object_mask is None:
        with np.errstate(invalid="ignore"):
            keep &= points_to[:, 2] < params.max_depth_m
    prev_xy, cur_xy = corners[keep], moved[keep]
    if len(prev_xy) < params.min_inliers:
        return _step("too few points", corners=len(corners), previous_xy=prev_xy, current_xy=cur_xy)
    try:
        motion, inliers = ransac_rigid_motion(
            points_from[keep],
            points_to[keep],
            threshold_m=params.ransac_threshold_m,
            iterations=params.ransac_iterations,
            min_inliers=params.min_inliers,
            method=params.method,
            seed=params.seed,
        )
    except InputError:
        # No sample agreed with min_inliers points (or every sample was degenerate).
        return _step(
            "too few inliers", corners=len(corners), previous_xy=prev_xy, current_xy=cur_xy
        )
    return _step(
        None,
        corners=len(corners),
        previous_xy=prev_xy,
        current_xy=cur_xy,
        motion=motion,
        inlier_mask=inliers,
    )


class VisionMotionTracker:
    """The object's pose relative to the first frame, from a stream of RGB-D frames.

    Each :meth:`update` measures the step from the previous frame
    (:func:`estimate_frame_motion`) and composes it: ``pose_k = step_k @ pose_{k-1}``, so
    :attr:`object_pose` maps the object's camera-frame points in the first frame to where
    they are now. An invalid step adds no motion (the pose holds). A frame without any
    depth reading is skipped as a reference: the next frame is measured against the last
    frame with depth.

    Parameters
    ----------
    intrinsics : Intrinsics
        The camera.
    params : VisionMotionParams

    Examples
    --------
    >>> from gripsight.sources.synthetic_rigid import (
    ...     RigidScene, SyntheticRigidSource, object2camera_from, rigid_motion_poses)
    >>> poses = rigid_motion_poses(object2camera_from((0.0, 0.0, 0.3)), frames=3,
    ...     rotation_deg_per_frame=(0.0, 0.0, 0.0), translation_m_per_frame=(0.0, 0.001, 0.0))
    >>> source = SyntheticRigidSource(RigidScene(), poses)
    >>> tracker = VisionMotionTracker(source.info.intrinsics)
    >>> steps = [tracker.update(frame) for frame in source]
    >>> ((tracker.object_pose.translation_m * 1000).round(1) + 0.0).tolist()
    [0.0, 2.0, 0.0]
    """

    def __init__(
        self, intrinsics: Intrinsics | None, params: VisionMotionParams = VisionMotionParams()
    ) -> None:
        if not isinstance(intrinsics, Intrinsics):
            raise InputError(f"intrinsics: expected Intrinsics, got {type(intrinsics).__name__}")
        self.intrinsics = intrinsics
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame; the next frame starts a new track at the identity."""
        self._previous: Frame | None = None
        self.object_pose = RigidMotion.identity()
        self.steps = 0

    def update(self, frame: Frame, *, object_mask: BoolImage | None = None) -> VisionStep:
        """Measure the motion from the previous frame to ``frame`` and compose it.

        Parameters
        ----------
        frame : Frame
        object_mask : ndarray, shape (H, W), bool, optional
            Where the object is in the *previous* frame (see
            :func:`estimate_frame_motion`).

        Returns
        -------
        VisionStep
            The step; on the first frame (or after :meth:`reset`) the identity with
            ``valid=False`` and ``reason="first frame"``.
        """
        if self._previous is None:
            step = _step("first frame")
        else:
            step = estimate_frame_motion(
                self._previous,
                frame,
                intrinsics=self.intrinsics,
                params=self.params,
                object_mask=object_mask,
            )
        if step.valid:
            self.object_pose = step.motion @ self.object_pose
            self.steps += 1
        if frame.depth is not None and bool(np.any(frame.depth > 0)):
            self._previous = frame
        return step
