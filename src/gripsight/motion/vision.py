"""The held object's 6-DoF motion relative to the camera, from an RGB-D stream.

S3 recovers the in-hand object's rigid motion from points the slip sensors follow. With
an eye-in-hand RGB-D camera the same registration works on points the camera follows:
Shi-Tomasi corners on the object in a reference frame are tracked into the current frame
by pyramidal Lucas-Kanade with a forward-backward check (:mod:`gripsight.tactile.lk`),
both ends are back-projected with their (window-averaged) depth, and the rigid motion most
of them agree with is found by RANSAC
(:func:`~gripsight.motion.registration.ransac_rigid_motion`). Points at depth edges
(object borders, holes) are dropped: their depth mixes two surfaces.

The depth thresholds follow a depth camera's noise, which grows with the square of the
distance (:func:`depth_noise_std_m`): the RANSAC inlier distance and the depth-edge jump
are multiples of it at each point's depth, so one setting serves 0.2 m and 3 m.

All motions are in the camera frame and map the earlier frame's points to the later
frame's: ``q = R p + t``. :class:`VisionMotionTracker` measures each frame against a
keyframe and keeps the object's pose relative to the first frame.

References
----------
S3, "Calculating of R and T" and "Detection of object's continuous track"; S0 §2.2 for
the depth mask of the near object; J. Shi and C. Tomasi, "Good features to track", 1994;
J.-Y. Bouguet, "Pyramidal implementation of the Lucas Kanade feature tracker", 2000;
C. V. Nguyen, S. Izadi and D. Lovell, "Modeling Kinect sensor noise for improved 3D
reconstruction and tracking", 3DIMPVT 2012 (depth noise ``a + b z^2``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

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
    "depth_noise_std_m",
    "depth_edges",
    "object_mask_from_depth",
    "estimate_frame_motion",
    "VisionMotionTracker",
]

BoolImage = NDArray[np.bool_]
DepthImage = NDArray[np.float32]
PixelPoints = NDArray[np.float32]


@dataclass(frozen=True, eq=False, kw_only=True)
class VisionStep:
    """The object's motion between two frames, as the camera sees it.

    Parameters
    ----------
    motion : RigidMotion
        Previous frame's camera-frame points to the current frame's (``q = R p + t``);
        the identity when not valid. From :func:`estimate_frame_motion` it is fitted to
        the inliers; from :class:`VisionMotionTracker` it is the change of the pose
        (measured against the keyframe).
    valid : bool
        False when no motion could be measured; ``reason`` says why.
    reason : str or None
        ``"no depth"``, ``"no object pixels"``, ``"too few corners"``, ``"too few
        points"`` (tracked with usable depth in both frames), ``"too few inliers"``, or
        ``"first frame"`` (:class:`VisionMotionTracker` has nothing to compare with yet);
        None when valid.
    corners : int
        Corners detected in the reference frame (the previous frame or the keyframe).
    tracked : int
        Of those, the ones tracked into the current frame with usable depth at both ends:
        the correspondences RANSAC saw.
    inliers : int
        Correspondences the motion agrees with.
    previous_xy, current_xy : ndarray, shape (tracked, 2), float32
        The tracked points in the reference and the current frame, pixels.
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


def depth_noise_std_m(
    depth_m: ArrayLike, *, params: VisionMotionParams = VisionMotionParams()
) -> NDArray[np.float64]:
    """A depth camera's depth noise at a depth: ``floor + k z^2``.

    Stereo and structured-light cameras triangulate, so their depth error grows with the
    square of the distance (a disparity error of a fraction of a pixel, ``z^2 / (f b)``);
    the floor covers what does not shrink near the camera (matching, depth units).

    Parameters
    ----------
    depth_m : array_like
        Depths in metres.
    params : VisionMotionParams
        ``depth_noise_floor_m`` and ``depth_noise_per_m``.

    Returns
    -------
    ndarray, float64, shape of ``depth_m``
        Standard deviation of the depth, metres (NaN where the depth is NaN).

    References
    ----------
    Nguyen, Izadi and Lovell 2012 (3DIMPVT), axial noise ``0.0012 + 0.0019 (z - 0.4)^2``
    m; Intel, "Tuning depth cameras for best performance" (RealSense D4xx: RMS error
    ``z^2 x subpixel / (focal length x baseline)``, 0.1-0.2 % at 1 m).

    Examples
    --------
    >>> depth_noise_std_m([0.3, 1.0, 2.5]).round(5).tolist()
    [0.00137, 0.0031, 0.01308]
    """
    z = np.asarray(depth_m, dtype=np.float64)
    return params.depth_noise_floor_m + params.depth_noise_per_m * z * z


def _edge_window_px(params: VisionMotionParams) -> int:
    """Side of the window a point's depth is read from: its averaging window and the
    bilinear neighbours around it (3 for a single pixel)."""
    return params.depth_window_px + 2


def depth_edges(
    depth: DepthImage, *, params: VisionMotionParams = VisionMotionParams()
) -> BoolImage:
    """Pixels whose depth window mixes surfaces: a jump beyond the noise, or no reading.

    A point's depth is the mean over its ``depth_window_px`` square, read bilinearly, so
    it draws on the ``depth_window_px + 2`` square around its pixel. That pixel is an
    edge when any pixel of this square has no reading, or when the window-mean depth
    varies over the square by more than ``depth_jump_sigmas`` times
    :func:`depth_noise_std_m` of its nearest value. The mean keeps a step between two
    surfaces (as a ramp) and averages the noise away, so noisy depth does not read as
    edges.

    Parameters
    ----------
    depth : ndarray, shape (H, W), float32
        Depth in metres, NaN (or <= 0) for no reading.
    params : VisionMotionParams

    Returns
    -------
    ndarray, shape (H, W), bool

    Examples
    --------
    >>> import numpy as np
    >>> d = np.full((16, 16), 2.0, dtype=np.float32)
    >>> d[:, 8:] = 2.05  # 5 cm: within the noise at 2 m
    >>> bool(depth_edges(d).any())
    False
    >>> d[:, 8:] = 2.5
    >>> np.flatnonzero(depth_edges(d)[8]).tolist()
    [3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
    """
    _check_depth("depth", depth)
    values = np.asarray(depth, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        missing = ~(values > 0)
    mean = _window_mean_depth(values, params)
    size = _edge_window_px(params)
    square = np.ones((size, size), dtype=np.uint8)
    with np.errstate(invalid="ignore"):
        unusable = ~(mean > 0)
    highest = cv2.dilate(np.where(unusable, np.float32(0.0), mean), square)
    lowest = cv2.erode(np.where(unusable, np.float32(np.inf), mean), square)
    near_missing = cv2.dilate(missing.astype(np.uint8), square).astype(bool)
    with np.errstate(invalid="ignore"):
        allowed = params.depth_jump_sigmas * depth_noise_std_m(lowest, params=params)
        jump = (highest - lowest) > allowed
    edges: BoolImage = near_missing | jump
    return edges


def _window_mean_depth(depth: DepthImage, params: VisionMotionParams) -> DepthImage:
    """Each pixel's mean depth over ``depth_window_px``; NaN where any of it is missing."""
    values = np.asarray(depth, dtype=np.float32)
    if params.depth_window_px == 1:
        return values
    with np.errstate(invalid="ignore"):
        measured = values > 0
    size = (params.depth_window_px, params.depth_window_px)
    total = cv2.blur(np.where(measured, values, np.float32(0.0)), size)
    count = cv2.blur(measured.astype(np.float32), size)
    full = count > np.float32(1.0 - 1e-3)
    mean: DepthImage = np.where(full, total / np.maximum(count, np.float32(1e-6)), np.nan).astype(
        np.float32
    )
    return mean


def _surfaces(depth: DepthImage, edges: BoolImage, params: VisionMotionParams) -> list[BoolImage]:
    """The depth image cut at its edges into connected pieces, nearest (median) first.

    Only pieces with pixels at least ``edge_margin_px`` from their border are kept.
    """
    pieces = (~edges).astype(np.uint8)
    count, labels = cv2.connectedComponents(pieces, connectivity=8)
    if count <= 1:
        return []
    inner = _erode(pieces.astype(bool), params.edge_margin_px)
    kept = np.unique(labels[inner & (labels > 0)])
    if kept.size == 0:
        return []
    medians = np.asarray(ndimage.median(depth, labels, kept), dtype=np.float64).reshape(-1)
    order = kept[np.argsort(medians, kind="stable")]
    return [labels == label for label in order]


def _erode(mask: BoolImage, margin_px: int) -> BoolImage:
    if margin_px <= 0:
        return mask
    size = 2 * margin_px + 1
    kernel = np.ones((size, size), dtype=np.uint8)
    out: BoolImage = np.asarray(cv2.erode(mask.astype(np.uint8), kernel), dtype=bool)
    return out


def object_mask_from_depth(
    depth: DepthImage, *, params: VisionMotionParams = VisionMotionParams()
) -> BoolImage:
    """Pixels where corners are looked for, by ``params.mask``.

    Parameters
    ----------
    depth : ndarray, shape (H, W), float32
        Depth in metres, NaN for no reading.
    params : VisionMotionParams
        ``mask`` and ``max_depth_m``; with ``"nearest"`` also the depth-edge settings.

    Returns
    -------
    ndarray, shape (H, W), bool
        ``"nearest"``: the nearest surface piece (:func:`depth_edges` cut the image into
        pieces; the one of lowest median depth, whether or not it has texture);
        ``"depth"``: every pixel with depth below ``max_depth_m``; ``"none"``: every pixel
        with a reading.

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
    if params.mask == "nearest":
        surfaces = _surfaces(depth, depth_edges(depth, params=params), params)
        return surfaces[0] if surfaces else np.zeros_like(measured)
    background = BackgroundParams(max_depth_m=params.max_depth_m, no_reading_as_near=False)
    return remove_background(np.asarray(depth, dtype=np.float32), params=background)


def _on_edge(points_xy: PixelPoints, edges: BoolImage) -> BoolImage:
    """True where the pixel nearest each point is an edge (or the point is off the image)."""
    height, width = edges.shape
    cols = np.rint(points_xy[:, 0]).astype(np.intp)
    rows = np.rint(points_xy[:, 1]).astype(np.intp)
    inside = (cols >= 0) & (cols < width) & (rows >= 0) & (rows < height)
    out: BoolImage = ~inside | edges[np.clip(rows, 0, height - 1), np.clip(cols, 0, width - 1)]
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
    """The object's rigid motion from one RGB-D frame to another, in the camera frame.

    Corners are detected on the grey earlier frame inside the object mask (``params.mask``;
    with ``"nearest"`` the nearest surface piece that gives at least ``min_inliers``
    corners), as strong as ``quality_level`` times the strongest corner of the whole image
    (so sensor noise on a plain surface gives none), at least ``edge_margin_px`` from its
    border and from depth edges (:func:`depth_edges`); they are tracked into the current
    frame (pyramidal LK with the forward-backward check), back-projected with each frame's
    depth averaged over ``depth_window_px`` (bilinear), and registered by RANSAC with each
    point's inlier distance ``ransac_threshold_sigmas`` times the noise of its two depths
    (:func:`depth_noise_std_m`). Points on depth edges in either frame, and with
    ``mask="depth"`` points that are not near in the current frame, are dropped before.

    Parameters
    ----------
    previous, current : Frame
        Two frames with depth, same size: the reference and the one measured.
    intrinsics : Intrinsics
        The camera (colour and depth registered to it).
    params : VisionMotionParams
    object_mask : ndarray, shape (H, W), bool, optional
        Where the object is in ``previous`` (from another stage, e.g.
        :func:`gripsight.slip.detector.find_object`); replaces the mask of ``params.mask``
        (pixels without depth are still skipped).

    Returns
    -------
    VisionStep
        ``valid=False`` with a reason when a frame has no depth, the mask is empty, or
        too few points or inliers remain.

    References
    ----------
    S3, "Calculating of R and T"; S0 §2.2 (depth mask); Nguyen et al. 2012 (depth noise).

    Examples
    --------
    >>> from gripsight.synthetic.rigid import (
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
    prev_edges = depth_edges(prev_depth, params=params)
    if object_mask is not None:
        candidates = [measured & object_mask.astype(bool)]
    elif params.mask == "nearest":
        candidates = _surfaces(prev_depth, prev_edges, params)
    else:
        candidates = [object_mask_from_depth(prev_depth, params=params)]
    if not any(c.any() for c in candidates):
        return _step("no object pixels")

    grey_prev, grey_cur = _grey(previous.colour), _grey(current.colour)
    strength = cv2.cornerMinEigenVal(grey_prev, params.lk.block_size_px, ksize=3)
    floor = params.quality_level * float(strength.max())
    corners = np.zeros((0, 2), dtype=np.float32)
    for candidate in candidates:
        region = _erode(candidate & ~prev_edges, params.edge_margin_px)
        found_corners = detect_corners(grey_prev, mask=region, params=params.corner_params)
        # As strong as quality_level of the image's best corner, not only of the region's:
        # an untextured surface (a plain finger) then gives no corners from sensor noise.
        at = np.rint(found_corners).astype(np.intp)
        found_corners = found_corners[strength[at[:, 1], at[:, 0]] >= floor]
        if len(found_corners) > len(corners):
            corners = found_corners
        if len(corners) >= params.min_inliers:
            break
    if len(corners) < params.min_inliers:
        return _step("too few corners", corners=len(corners))
    moved, found = track_points(grey_prev, grey_cur, corners, params=params.lk)
    cur_edges = depth_edges(cur_depth, params=params)
    keep = found & ~_on_edge(corners, prev_edges) & ~_on_edge(moved, cur_edges)
    points_from = back_project(corners, _window_mean_depth(prev_depth, params), intrinsics)
    points_to = back_project(moved, _window_mean_depth(cur_depth, params), intrinsics)
    keep &= np.isfinite(points_from).all(axis=1) & np.isfinite(points_to).all(axis=1)
    if params.mask == "depth" and object_mask is None:
        with np.errstate(invalid="ignore"):
            keep &= points_to[:, 2] < params.max_depth_m
    prev_xy, cur_xy = corners[keep], moved[keep]
    if len(prev_xy) < params.min_inliers:
        return _step("too few points", corners=len(corners), previous_xy=prev_xy, current_xy=cur_xy)
    source, target = points_from[keep], points_to[keep]
    noise = np.hypot(
        depth_noise_std_m(source[:, 2], params=params),
        depth_noise_std_m(target[:, 2], params=params),
    )
    try:
        motion, inliers = ransac_rigid_motion(
            source,
            target,
            threshold_m=params.ransac_threshold_sigmas * noise,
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

    Each :meth:`update` measures the motion from a reference frame to the new frame
    (:func:`estimate_frame_motion`). With ``params.reference = "keyframe"`` (the default)
    the reference is a keyframe kept while it tracks well: ``pose_k = M(key -> k) @
    pose_key``, so a still object's pose does not wander with the depth noise of every
    frame pair. When the keyframe no longer gives a valid motion, or fewer than
    ``keyframe_min_inlier_fraction`` of its corners are inliers, the previous frame (whose
    pose is known) becomes the keyframe and the frame is measured again against it. With
    ``"previous"`` every frame is measured against the one before (S3's adjacent states):
    ``pose_k = step_k @ pose_{k-1}``.

    Either way :attr:`object_pose` maps the object's camera-frame points in the first
    frame to where they are now, and each step's ``motion`` is the change of the pose
    from the previous frame, so composing the steps gives the pose. An invalid step adds
    no motion (the pose holds) and the frame becomes the keyframe. A frame without any
    depth reading is skipped as a reference.

    Parameters
    ----------
    intrinsics : Intrinsics
        The camera.
    params : VisionMotionParams

    Examples
    --------
    >>> from gripsight.synthetic.rigid import (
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
        """Forget the reference frames; the next frame starts a new track at the identity."""
        self._previous: _Reference | None = None
        self._keyframe: _Reference | None = None
        self.object_pose = RigidMotion.identity()
        self.steps = 0
        self.keyframes = 0

    def _measure(self, reference: _Reference, frame: Frame) -> VisionStep:
        return estimate_frame_motion(
            reference.frame,
            frame,
            intrinsics=self.intrinsics,
            params=self.params,
            object_mask=reference.object_mask,
        )

    def _tracks_well(self, step: VisionStep) -> bool:
        needed = self.params.keyframe_min_inlier_fraction * step.corners
        return step.valid and step.inliers >= needed

    def update(self, frame: Frame, *, object_mask: BoolImage | None = None) -> VisionStep:
        """Measure the motion to ``frame`` and update the pose.

        Parameters
        ----------
        frame : Frame
        object_mask : ndarray, shape (H, W), bool, optional
            Where the object is in ``frame``; used when ``frame`` serves as a reference
            (see :func:`estimate_frame_motion`).

        Returns
        -------
        VisionStep
            The change of the pose from the previous frame (``motion``) with the counts
            of the measurement against the reference; on the first frame (or after
            :meth:`reset`) the identity with ``valid=False`` and
            ``reason="first frame"``.
        """
        previous, keyframe = self._previous, self._keyframe
        current = _Reference(frame, object_mask, self.object_pose)
        if previous is None or keyframe is None:
            step = _step("first frame")
            new_key: _Reference | None = current
        else:
            measured = self._measure(keyframe, frame)
            new_key = keyframe
            if keyframe is not previous and not self._tracks_well(measured):
                new_key = previous
                measured = self._measure(previous, frame)
            if measured.valid:
                pose = measured.motion @ new_key.pose
                change = pose @ self.object_pose.inverse()
                step = dataclasses.replace(
                    measured,
                    motion=RigidMotion(
                        rotation=change.rotation,
                        translation_m=change.translation_m,
                        residual_rms_m=measured.motion.residual_rms_m,
                        points=measured.motion.points,
                    ),
                )
                self.object_pose = pose
                self.steps += 1
                current = _Reference(frame, object_mask, pose)
                if self.params.reference == "previous" or not self._tracks_well(measured):
                    new_key = current
            else:
                step = measured
                new_key = current
        if frame.depth is not None and bool(np.any(frame.depth > 0)):
            if new_key is not self._keyframe:
                self.keyframes += 1
            self._previous = current
            self._keyframe = new_key
        return step


@dataclass(frozen=True, eq=False)
class _Reference:
    """A frame the tracker may measure against, with its mask and the pose it was at."""

    frame: Frame
    object_mask: BoolImage | None
    pose: RigidMotion
