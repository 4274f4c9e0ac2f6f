"""An exact RGB-D rendering of a textured plate moving rigidly in front of a camera.

The scene is what an eye-in-hand RGB-D camera sees of a grasped flat object:

- a rectangle (8 x 6 cm by default) with a generated high-contrast texture (random
  checker cells blended with smoothed blobs, drawn from the scene's seed), placed by a
  4 x 4 ``object2camera`` pose, typically 0.25-0.35 m in front of the camera;
- behind it a textured plane facing the camera at ``background_depth_m`` (fixed in the
  camera frame, as the gripper's surroundings are over a few frames), or nothing: no
  depth reading beyond the object.

Every pixel's ray through its centre is intersected with the object's plane: hits inside
the rectangle take the texture there (bilinear, :func:`cv2.remap`) and the hit's ``z`` as
their depth, so the depth is exact and the colour is a point sample of a continuous
texture. Nothing else is modelled (no shading, blur or sensor noise unless asked for).

Conventions: camera x right, y down, z forward (OpenCV); pixel centres at integer
coordinates, so pixel ``(u, v)`` looks along ``((u - cx) / fx, (v - cy) / fy, 1)``. The
object's frame has its origin at the rectangle's centre, x along its width, y along its
height and z along its normal; texture column ``j`` and row ``i`` lie at
``x = (j + 0.5) * texel - width / 2`` and ``y = (i + 0.5) * texel - height / 2``.

References
----------
S3: the in-hand object's rigid motion; here seen by the camera rather than the slip
sensors, with a ground truth for :mod:`gripsight.motion.vision`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from gripsight.errors import InputError
from gripsight.frames import Frame, Intrinsics
from gripsight.sources.base import ObjectInfo, SourceInfo
from gripsight.synthetic.source import SceneSource

__all__ = [
    "RigidScene",
    "RigidView",
    "SyntheticRigidSource",
    "object2camera_from",
    "render_rigid_view",
    "rigid_motion_poses",
]

FloatImage = NDArray[np.float32]
Transform = NDArray[np.float64]

#: The default camera: 640 x 480, fx = fy = 600 px, principal point at the image centre.
DEFAULT_INTRINSICS = Intrinsics(width=640, height=480, fx=600.0, fy=600.0, cx=319.5, cy=239.5)

_CHECKER_CELL_M = 0.003  # texture checker cells
_BLOB_SIGMA_M = 0.0015  # texture blob scale
_FINE_SIGMA_M = 0.0005  # fine texture detail
_TEXTURE_BLUR_M = 0.0003  # final smoothing, so the point-sampled texture does not alias
_BACKGROUND_SIGMA_PX = 3.0
_PARALLEL_EPS = 1e-9  # |ray . normal| below this: the ray runs along the plane


@dataclass(frozen=True)
class RigidScene:
    """Everything that defines the camera, the textured plate and its background.

    Parameters
    ----------
    intrinsics : Intrinsics
        The pinhole camera; also the image size (default 640 x 480, fx = fy = 600 px,
        cx = 319.5, cy = 239.5).
    fps : float
        Frame rate of :class:`SyntheticRigidSource`; frame ``i`` is stamped ``i / fps``.
    seed : int
        Seed of the object's and the background's texture and of any noise.
    object_size_m : (float, float)
        Width (object x) and height (object y) of the rectangle, metres.
    texel_m : float
        Size of one texture cell on the object, metres (0.25 mm: about half a pixel at
        0.3 m with the default camera).
    background_depth_m : float or None
        Depth of the textured background plane, metres; None: no background, pixels off
        the object are black with no depth reading (NaN).
    noise_std : float
        Colour noise added to every pixel, grey levels (0: exact colours).

    Examples
    --------
    >>> scene = RigidScene()
    >>> scene.width, scene.height, scene.object_size_m
    (640, 480, (0.08, 0.06))
    """

    intrinsics: Intrinsics = DEFAULT_INTRINSICS
    fps: float = 30.0
    seed: int = 0
    object_size_m: tuple[float, float] = (0.08, 0.06)
    texel_m: float = 0.00025
    background_depth_m: float | None = 0.8
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        if not self.fps > 0:
            raise InputError(f"scene: expected fps > 0, got {self.fps}")
        if len(self.object_size_m) != 2 or not all(s > 0 for s in self.object_size_m):
            raise InputError(
                f"scene: expected object_size_m (width, height) > 0, got {self.object_size_m}"
            )
        if not self.texel_m > 0 or self.texel_m > min(self.object_size_m) / 8:
            raise InputError(
                "scene: expected 0 < texel_m <= object size / 8, got "
                f"{self.texel_m} for {self.object_size_m}"
            )
        if self.background_depth_m is not None and not self.background_depth_m > 0:
            raise InputError(
                f"scene: expected background_depth_m > 0 or None, got {self.background_depth_m}"
            )
        if self.noise_std < 0:
            raise InputError(f"scene: expected noise_std >= 0, got {self.noise_std}")

    @property
    def width(self) -> int:
        """Image width in pixels."""
        return self.intrinsics.width

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return self.intrinsics.height


@dataclass(frozen=True, eq=False)
class RigidView:
    """One rendered view and its ground truth.

    Parameters
    ----------
    colour : ndarray, shape (H, W, 3), uint8
        RGB image.
    depth : ndarray, shape (H, W), float32
        Depth (z) in metres; NaN where there is no reading (off the object without a
        background).
    object_mask : ndarray, shape (H, W), bool
        Pixels whose centre ray hits the object.
    object2camera : ndarray, shape (4, 4), float64
        The pose the view was rendered with.
    """

    colour: NDArray[np.uint8]
    depth: FloatImage
    object_mask: NDArray[np.bool_]
    object2camera: Transform

    def to_frame(self, index: int, stamp_s: float) -> Frame:
        """The view as a :class:`~gripsight.frames.Frame` (sharing its arrays)."""
        return Frame(colour=self.colour, depth=self.depth, stamp_s=stamp_s, index=index)


# --------------------------------------------------------------------------------------
# Poses


def _check_transform(name: str, transform: ArrayLike) -> Transform:
    matrix = np.asarray(transform, dtype=np.float64)
    if matrix.shape != (4, 4):
        raise InputError(f"{name}: expected a (4, 4) transform, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise InputError(f"{name}: expected finite values, got {matrix.tolist()}")
    rotation = matrix[:3, :3]
    error = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    if error > 1e-6 or np.linalg.det(rotation) <= 0:
        raise InputError(
            f"{name}: expected a rotation (orthonormal, det +1) in [:3, :3], "
            f"got R^T R - I up to {error:.2g}, det {np.linalg.det(rotation):.6g}"
        )
    if not np.allclose(matrix[3], (0.0, 0.0, 0.0, 1.0)):
        raise InputError(f"{name}: expected last row [0, 0, 0, 1], got {matrix[3].tolist()}")
    return matrix


def _vector3(name: str, values: ArrayLike) -> NDArray[np.float64]:
    vector = np.asarray(values, dtype=np.float64)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise InputError(f"{name}: expected 3 finite values, got {np.asarray(values).tolist()}")
    return vector


def object2camera_from(
    translation_m: ArrayLike, rotation_deg: ArrayLike = (0.0, 0.0, 0.0)
) -> Transform:
    """A 4 x 4 pose from a translation and a rotation vector.

    Parameters
    ----------
    translation_m : array_like, shape (3,)
        Where the object's origin is in the camera frame, metres.
    rotation_deg : array_like, shape (3,)
        Rotation vector (axis times angle) in degrees, camera axes; zero: the object's
        axes are the camera's (it faces the camera).

    Returns
    -------
    ndarray, shape (4, 4), float64

    Examples
    --------
    >>> object2camera_from((0.0, 0.0, 0.3))[:3, 3].tolist()
    [0.0, 0.0, 0.3]
    """
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec(
        _vector3("rotation_deg", rotation_deg), degrees=True
    ).as_matrix()
    pose[:3, 3] = _vector3("translation_m", translation_m)
    return pose


def rigid_motion_poses(
    start_object2camera: ArrayLike,
    *,
    frames: int,
    rotation_deg_per_frame: ArrayLike,
    translation_m_per_frame: ArrayLike,
    pivot: Literal["object", "camera"] = "object",
) -> NDArray[np.float64]:
    """Object poses under a constant per-frame motion, expressed in the camera frame.

    Each frame the object turns by ``rotation_deg_per_frame`` (a rotation vector in
    camera axes) about a pivot, then moves by ``translation_m_per_frame`` (camera axes):

    - ``pivot="object"``: about the object's own origin (its centre), so the object
      spins in place while drifting: ``R_k = S R_{k-1}``, ``t_k = t_{k-1} + d``;
    - ``pivot="camera"``: about the camera's origin, so the camera-frame motion
      ``M = [S | d]`` is the same every frame: ``pose_k = M @ pose_{k-1}``.

    Either way the object's motion between frames relative to the camera, which is what
    :mod:`gripsight.motion.vision` recovers (earlier-frame camera points to later-frame
    camera points), is ``pose_k @ inv(pose_{k-1})``; its rotation is ``S`` in both cases,
    its translation ``d`` with the camera pivot and ``t_{k-1} + d - S t_{k-1}`` with the
    object pivot.

    Parameters
    ----------
    start_object2camera : array_like, shape (4, 4)
        The pose at frame 0.
    frames : int
        Number of poses (>= 1).
    rotation_deg_per_frame : array_like, shape (3,)
        Rotation vector per frame in degrees, camera axes.
    translation_m_per_frame : array_like, shape (3,)
        Translation per frame in metres, camera axes.
    pivot : {"object", "camera"}
        What the rotation turns about.

    Returns
    -------
    ndarray, shape (frames, 4, 4), float64
        ``object2camera`` of every frame.

    Examples
    --------
    >>> poses = rigid_motion_poses(object2camera_from((0, 0, 0.3)), frames=3,
    ...     rotation_deg_per_frame=(0, 0, 0), translation_m_per_frame=(0.001, 0, 0))
    >>> poses[:, 0, 3].round(6).tolist()
    [0.0, 0.001, 0.002]
    """
    start = _check_transform("start_object2camera", start_object2camera)
    if frames < 1:
        raise InputError(f"frames: expected >= 1, got {frames}")
    if pivot not in ("object", "camera"):
        raise InputError(f"pivot: expected 'object' or 'camera', got {pivot!r}")
    step = Rotation.from_rotvec(
        _vector3("rotation_deg_per_frame", rotation_deg_per_frame), degrees=True
    ).as_matrix()
    shift = _vector3("translation_m_per_frame", translation_m_per_frame)
    poses = np.empty((frames, 4, 4), dtype=np.float64)
    poses[0] = start
    for k in range(1, frames):
        previous = poses[k - 1]
        pose = np.eye(4)
        pose[:3, :3] = step @ previous[:3, :3]
        if pivot == "object":
            pose[:3, 3] = previous[:3, 3] + shift
        else:
            pose[:3, 3] = step @ previous[:3, 3] + shift
        poses[k] = pose
    return poses


# --------------------------------------------------------------------------------------
# Textures, drawn once per scene


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], sigma_px: float) -> FloatImage:
    """Gaussian-smoothed white noise, zero mean and unit standard deviation."""
    white = rng.standard_normal(shape).astype(np.float32)
    smooth = np.asarray(cv2.GaussianBlur(white, (0, 0), sigma_px), dtype=np.float32)
    smooth -= smooth.mean()
    std = float(smooth.std())
    return smooth / np.float32(std if std > 0 else 1.0)


@dataclass(frozen=True, eq=False)
class _Assets:
    texture: FloatImage  # (rows, cols, 3) RGB, 0-255
    texel_x_m: float
    texel_y_m: float
    background: FloatImage  # (H, W, 3) RGB, 0-255
    rays: NDArray[np.float64]  # (H, W, 3): each pixel centre's ray with z = 1


@functools.lru_cache(maxsize=4)
def _assets(scene: RigidScene) -> _Assets:
    rng = np.random.default_rng(scene.seed)
    width_m, height_m = scene.object_size_m
    cols = max(round(width_m / scene.texel_m), 8)
    rows = max(round(height_m / scene.texel_m), 8)
    texel = scene.texel_m

    # Random checker cells (hard edges give corners), blended with blobs and fine detail.
    cell = max(round(_CHECKER_CELL_M / texel), 2)
    cells = rng.random((rows // cell + 2, cols // cell + 2)).astype(np.float32)
    checker = np.repeat(np.repeat(cells, cell, axis=0), cell, axis=1)[:rows, :cols]
    checker = (checker - 0.5) * 2.0  # -1..1
    blobs = np.tanh(2.0 * _smooth_noise(rng, (rows, cols), _BLOB_SIGMA_M / texel))
    fine = _smooth_noise(rng, (rows, cols), _FINE_SIGMA_M / texel)
    intensity = 0.5 * checker + 0.35 * blobs + 0.15 * fine
    tint = rng.uniform(0.7, 1.0, size=3).astype(np.float32)
    texture = np.empty((rows, cols, 3), dtype=np.float32)
    for channel in range(3):
        variation = _smooth_noise(rng, (rows, cols), _BLOB_SIGMA_M / texel)
        value = 128.0 + tint[channel] * 95.0 * intensity + 12.0 * variation
        texture[..., channel] = value
    texture = np.asarray(cv2.GaussianBlur(texture, (0, 0), _TEXTURE_BLUR_M / texel))
    texture = np.clip(texture, 0.0, 255.0).astype(np.float32)

    h, w = scene.height, scene.width
    if scene.background_depth_m is None:
        background = np.zeros((h, w, 3), dtype=np.float32)
    else:
        grain = _smooth_noise(rng, (h, w), _BACKGROUND_SIGMA_PX)
        background = np.repeat((100.0 + 35.0 * grain)[..., None], 3, axis=2)
        background *= np.array([1.0, 0.95, 0.9], dtype=np.float32)
        background = np.clip(background, 0.0, 255.0).astype(np.float32)

    k = scene.intrinsics
    us, vs = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    rays = np.stack([(us - k.cx) / k.fx, (vs - k.cy) / k.fy, np.ones_like(us)], axis=-1)
    return _Assets(texture, width_m / cols, height_m / rows, background, rays)


# --------------------------------------------------------------------------------------
# Rendering


def render_rigid_view(scene: RigidScene, object2camera: ArrayLike, *, index: int = 0) -> RigidView:
    """Render the textured plate at a pose.

    Parameters
    ----------
    scene : RigidScene
    object2camera : array_like, shape (4, 4)
        The object's pose in the camera frame (metres).
    index : int
        Frame number; only seeds the colour noise (with ``scene.noise_std > 0``).

    Returns
    -------
    RigidView
        Colour, depth (float32 metres, z of the ray's hit; the background's depth or NaN
        off the object) and the object's pixels. The same scene and pose always give the
        same arrays.

    Examples
    --------
    >>> view = render_rigid_view(RigidScene(), object2camera_from((0.0, 0.0, 0.3)))
    >>> view.colour.shape, round(float(view.depth[240, 320]), 6), int(view.object_mask.sum())
    ((480, 640, 3), 0.3, 19200)
    """
    pose = _check_transform("object2camera", object2camera)
    assets = _assets(scene)
    rotation, origin = pose[:3, :3], pose[:3, 3]
    normal = rotation[:, 2]
    rays = assets.rays
    along = rays @ normal  # (H, W)
    parallel = np.abs(along) < _PARALLEL_EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(parallel, np.nan, float(normal @ origin) / np.where(parallel, 1.0, along))
    hit = rays * z[..., None]
    local = (hit - origin) @ rotation  # R^T (p - t) per pixel: object coordinates
    half_w, half_h = scene.object_size_m[0] / 2.0, scene.object_size_m[1] / 2.0
    with np.errstate(invalid="ignore"):
        inside = (z > 0) & (np.abs(local[..., 0]) <= half_w) & (np.abs(local[..., 1]) <= half_h)

    map_x = np.where(inside, (local[..., 0] + half_w) / assets.texel_x_m - 0.5, -1.0)
    map_y = np.where(inside, (local[..., 1] + half_h) / assets.texel_y_m - 0.5, -1.0)
    sampled = cv2.remap(
        assets.texture,
        map_x.astype(np.float32),
        map_y.astype(np.float32),
        interpolation=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    colour = np.where(inside[..., None], sampled, assets.background)
    if scene.noise_std > 0:
        rng = np.random.default_rng([scene.seed, index])
        colour = colour + rng.standard_normal(colour.shape) * scene.noise_std

    depth = np.full(inside.shape, np.nan, dtype=np.float32)
    if scene.background_depth_m is not None:
        depth[:] = scene.background_depth_m
    depth[inside] = z[inside]
    return RigidView(
        colour=np.clip(np.rint(colour), 0, 255).astype(np.uint8),
        depth=depth,
        object_mask=inside,
        object2camera=pose.copy(),
    )


class SyntheticRigidSource(SceneSource):
    """The textured plate rendered at a sequence of poses, as an eye-in-hand source.

    Parameters
    ----------
    scene : RigidScene
    poses : array_like, shape (N, 4, 4)
        ``object2camera`` of every frame (see :func:`rigid_motion_poses`).

    Examples
    --------
    >>> poses = rigid_motion_poses(object2camera_from((0, 0, 0.3)), frames=3,
    ...     rotation_deg_per_frame=(0, 0, 1), translation_m_per_frame=(0, 0, 0))
    >>> source = SyntheticRigidSource(RigidScene(), poses)
    >>> [frame.index for frame in source], source.info.camera
    ([0, 1, 2], 'eye-in-hand')
    """

    def __init__(self, scene: RigidScene, poses: Sequence[ArrayLike] | NDArray[np.float64]) -> None:
        stack = np.asarray(poses, dtype=np.float64)
        if stack.ndim != 3 or stack.shape[1:] != (4, 4) or len(stack) == 0:
            raise InputError(f"poses: expected shape (N, 4, 4) with N >= 1, got {stack.shape}")
        for i, pose in enumerate(stack):
            _check_transform(f"poses[{i}]", pose)
        stack.setflags(write=False)
        self.scene = scene
        self.poses: NDArray[np.float64] = stack
        info = SourceInfo(
            path=None,
            fps=scene.fps,
            frames=len(stack),
            width=scene.width,
            height=scene.height,
            has_depth=True,
            intrinsics=scene.intrinsics,
            camera="eye-in-hand",
            object=ObjectInfo(
                name="synthetic textured plate",
                textured=True,
                transparent=False,
                compliant=False,
            ),
            extra={"generator": "synthetic-rigid", "seed": scene.seed},
        )
        super().__init__(info)

    def frame_at(self, index: int) -> Frame:
        """Frame ``index`` without its ground truth."""
        return self.render(index).to_frame(index, index / self.scene.fps)

    def render(self, index: int) -> RigidView:
        """Frame ``index`` with its ground truth (see :func:`render_rigid_view`)."""
        if not 0 <= index < len(self.poses):
            raise InputError(f"index: expected 0 <= index < {len(self.poses)}, got {index}")
        return render_rigid_view(self.scene, self.poses[index], index=index)
