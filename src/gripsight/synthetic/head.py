"""A procedurally generated RGB-D scene seen from a robot's head camera, with known grasp.

The scene is what a head-mounted RGB-D camera looking ahead and down sees while a
two-finger gripper works over a table (S2 §3-4: the arm enters the image from the
bottom):

- far behind, a wall (2.4 m) with small patches of missing depth;
- a table top from row 110 to the image bottom (1.30 m at its far edge, 0.95 m at the
  bottom row), with a dark tray on it that returns no depth;
- optionally a box of the gripper's colour standing on the table at the left, away from
  the arm (a distractor for the colour segmentation);
- the arm, dark grey, entering at the bottom centre; its nearest rows have no depth
  (too close for the sensor, S2 §3);
- the gripper (palm and two fingers) in a known colour at the end of the arm;
- optionally a blue box held between the fingers, 2.5 cm behind their front faces.

Before ``grasp_frame`` the open gripper is empty and, with ``rest_on_table``, its
fingertips rest on the table; from ``grasp_frame`` it holds the box lifted 0.20 m above
the table; from ``drop_frame`` the box is gone and the fingers have closed further on
nothing. Everything random is drawn from the scene's seed (per frame from the seed and
the frame number), so rendering a frame twice gives the same arrays.

References
----------
S2 §3-4 and Fig. 10: Lab segmentation of the gripper, depth edges with missing-depth
borders, contours from the image bottom and contact points between the fingers.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.errors import InputError
from gripsight.frames import Frame, Intrinsics
from gripsight.sources.base import ObjectInfo, SequenceLabel, SourceInfo
from gripsight.synthetic.source import SceneSource

__all__ = [
    "HeadScene",
    "HeadView",
    "SyntheticHeadSource",
    "GRIPPER_RGB",
    "held_at",
    "render_head_view",
    "render_calibration_images",
]

FloatImage = NDArray[np.float32]
BoolImage = NDArray[np.bool_]

#: The gripper's colour (RGB) unless a scene names another.
GRIPPER_RGB = (220, 90, 30)

# Layout on a 640 x 480 reference image, scaled with the image size.
_REF_WIDTH_PX = 640.0
_REF_HEIGHT_PX = 480.0
_TABLE_FAR_ROW_REF_PX = 110.0
_TIP_ROW_REF_PX = 200.0  # first row of the fingers
_PALM_TOP_REF_PX = 330.0
_PALM_BOTTOM_REF_PX = 360.0
_PALM_HALF_WIDTH_REF_PX = 58.0
_FINGER_WIDTH_REF_PX = 22.0
_GAP_OPEN_REF_PX = 116.0  # between the fingers, empty and open
_GAP_HELD_REF_PX = 76.0  # the held box's width
_GAP_CLOSED_REF_PX = 24.0  # closed on nothing after the box is lost
_ARM_HALF_WIDTH_TOP_REF_PX = 36.0  # at the palm
_ARM_HALF_WIDTH_BOTTOM_REF_PX = 52.0  # at the image bottom
_OBJECT_TOP_REF_PX = 180.0  # the held box sticks out above the fingertips
_DISTRACTOR_BOX_REF_PX = (60.0, 200.0, 150.0, 280.0)  # x0, y0, x1, y1
_TRAY_BOX_REF_PX = (470.0, 360.0, 600.0, 430.0)
_NEAR_ROWS_REF_PX = 28.0  # arm rows without depth at the image bottom

# Depths in metres.
_WALL_DEPTH_M = 2.4
_TABLE_FAR_DEPTH_M = 1.30
_TABLE_NEAR_DEPTH_M = 0.95  # at the bottom row
_GRIPPER_SLOPE_M_PER_REF_ROW = 0.0014  # the arm comes nearer towards the image bottom
_LIFT_M = 0.20  # fingertips in front of the table while lifted
_HOVER_M = 0.12  # fingertips in front of the table, empty and not resting
_OBJECT_BEHIND_M = 0.025  # the held box's face behind the fingers' front faces
_DISTRACTOR_IN_FRONT_M = 0.03  # its face in front of the table at its base

_WALL_RGB = (188, 194, 204)
_TABLE_RGB = (150, 146, 138)
_TRAY_RGB = (34, 34, 38)
_ARM_RGB = (70, 72, 78)
_OBJECT_RGB = (60, 110, 190)
_SHADE_SPREAD = 0.10  # gripper brightness varies by this fraction over its surface
_WALL_HOLE_FRACTION = 0.004  # wall pixels seeding a patch of missing depth
_WALL_HOLE_SIZE_REF_PX = 3
_NOISE_BANK = 5  # pre-drawn noise images; each frame picks one


@dataclass(frozen=True)
class HeadScene:
    """Everything that defines a synthetic head-camera grasp sequence.

    The layout is defined on a 640 x 480 image and scales with ``width`` and ``height``.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fps : float
        Frame rate; frame ``i`` is stamped ``i / fps``.
    frames : int
        Number of frames.
    seed : int
        Seed of every random choice (textures, noise, jitter, depth holes).
    grasp_frame : int or None
        First frame holding the box (lifted); None: the box is never held.
    drop_frame : int or None
        First frame after the box is lost (the fingers close on nothing); None: never.
    rest_on_table : bool
        Before ``grasp_frame`` the open, empty gripper rests its fingertips on the table
        (they touch it in depth); False: it hovers 0.12 m in front of it.
    distractor : bool
        Draw a box of the gripper's colour on the table, away from the arm.
    missing_depth : bool
        Missing depth where a real sensor has none: the arm's nearest rows, patches on the
        far wall, the dark tray, and ``edge_holes`` of the pixels along object borders.
    missing_as_zero : bool
        Write missing depth as 0 (as raw sensor images do) instead of NaN.
    edge_holes : float
        Fraction of the pixels along the held box's and the distractor's outline without
        depth (with ``missing_depth``).
    gripper_rgb : (int, int, int)
        The gripper's colour.
    noise_std : float
        Colour noise, grey levels.
    depth_noise_m : float
        Depth noise, metres.
    jitter_px : float
        The arm and gripper move by up to this much per frame (sideways and up/down).
    """

    width: int = 640
    height: int = 480
    fps: float = 30.0
    frames: int = 40
    seed: int = 0
    grasp_frame: int | None = 10
    drop_frame: int | None = None
    rest_on_table: bool = True
    distractor: bool = True
    missing_depth: bool = True
    missing_as_zero: bool = False
    edge_holes: float = 0.2
    gripper_rgb: tuple[int, int, int] = GRIPPER_RGB
    noise_std: float = 2.0
    depth_noise_m: float = 0.001
    jitter_px: float = 2.0

    def __post_init__(self) -> None:
        if self.width < 160 or self.height < 120:
            raise InputError(
                f"scene: expected width >= 160 and height >= 120, got {self.width}x{self.height}"
            )
        if not self.fps > 0:
            raise InputError(f"scene: expected fps > 0, got {self.fps}")
        if self.frames < 1:
            raise InputError(f"scene: expected frames >= 1, got {self.frames}")
        if self.grasp_frame is not None and self.grasp_frame < 0:
            raise InputError(f"scene: expected grasp_frame >= 0 or None, got {self.grasp_frame}")
        if self.drop_frame is not None and (
            self.grasp_frame is None or self.drop_frame <= self.grasp_frame
        ):
            raise InputError(
                f"scene: expected drop_frame after grasp_frame ({self.grasp_frame}) or None, "
                f"got {self.drop_frame}"
            )
        if not 0.0 <= self.edge_holes <= 1.0:
            raise InputError(f"scene: expected edge_holes in [0, 1], got {self.edge_holes}")
        if len(self.gripper_rgb) != 3 or not all(0 <= v <= 255 for v in self.gripper_rgb):
            raise InputError(f"scene: expected gripper_rgb (r, g, b) in 0-255, got "
                             f"{self.gripper_rgb}")
        if self.noise_std < 0 or self.depth_noise_m < 0 or self.jitter_px < 0:
            raise InputError(
                "scene: expected noise_std, depth_noise_m and jitter_px >= 0, got "
                f"{self.noise_std}, {self.depth_noise_m} and {self.jitter_px}"
            )


@dataclass(frozen=True, eq=False)
class HeadView:
    """One rendered frame and its ground truth.

    Parameters
    ----------
    frame : Frame
        Colour ``(H, W, 3)`` uint8 RGB, depth ``(H, W)`` float32 metres (NaN, or 0 with
        ``missing_as_zero``, where there is no reading), ``labels = {"held": 0 or 1}``.
    gripper_mask : ndarray, shape (H, W), bool
        The palm and fingers.
    object_mask : ndarray, shape (H, W), bool
        The held box (all False when nothing is held).
    distractor_mask : ndarray, shape (H, W), bool
        The gripper-coloured box on the table (all False without one).
    held : bool
        Whether the box is held at this frame.
    touching_table : bool
        Whether the fingertips touch the table at this frame.
    """

    frame: Frame
    gripper_mask: BoolImage
    object_mask: BoolImage
    distractor_mask: BoolImage
    held: bool
    touching_table: bool


def held_at(scene: HeadScene, index: int) -> bool:
    """Whether the box is held at frame ``index``: ``grasp_frame <= index < drop_frame``."""
    if scene.grasp_frame is None or index < scene.grasp_frame:
        return False
    return scene.drop_frame is None or index < scene.drop_frame


# --------------------------------------------------------------------------------------
# Assets drawn once per scene


@dataclass(frozen=True, eq=False)
class _Assets:
    base_rgb: NDArray[np.uint8]
    base_depth: FloatImage  # wall, table, tray, wall holes as NaN
    table_depth_rows: FloatImage  # table depth per image row
    shade: FloatImage  # gripper brightness factor per pixel
    colour_noise: NDArray[np.int8]  # (_NOISE_BANK, H, W, 3), grey levels
    depth_noise: FloatImage  # (_NOISE_BANK, H, W), metres
    chance: NDArray[np.uint8]  # (_NOISE_BANK, H, W), uniform in 0-255: where holes fall


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], sigma_px: float) -> FloatImage:
    """Gaussian-smoothed white noise, zero mean and unit standard deviation."""
    white = rng.standard_normal(shape).astype(np.float32)
    smooth = np.asarray(cv2.GaussianBlur(white, (0, 0), sigma_px), dtype=np.float32)
    smooth -= smooth.mean()
    std = float(smooth.std())
    return smooth / np.float32(std if std > 0 else 1.0)


def _box(ref: tuple[float, float, float, float], sx: float, sy: float) -> tuple[int, ...]:
    x0, y0, x1, y1 = ref
    return (round(x0 * sx), round(y0 * sy), round(x1 * sx), round(y1 * sy))


@functools.lru_cache(maxsize=4)
def _assets(scene: HeadScene) -> _Assets:
    rng = np.random.default_rng(scene.seed)
    h, w = scene.height, scene.width
    sx, sy = w / _REF_WIDTH_PX, h / _REF_HEIGHT_PX
    scale = min(sx, sy)
    far_row = round(_TABLE_FAR_ROW_REF_PX * sy)

    texture = _smooth_noise(rng, (h, w), 1.5 * scale)
    coarse = _smooth_noise(rng, (h, w), 30.0 * scale)
    rgb = np.empty((h, w, 3), dtype=np.float32)
    rgb[:far_row] = np.array(_WALL_RGB, dtype=np.float32)
    rgb[far_row:] = np.array(_TABLE_RGB, dtype=np.float32)
    rgb *= (1.0 + 0.05 * coarse)[..., None]
    rgb += (6.0 * texture)[..., None]

    rows = np.arange(h, dtype=np.float32)
    span = max(h - 1 - far_row, 1)
    table_rows = (
        _TABLE_FAR_DEPTH_M + (_TABLE_NEAR_DEPTH_M - _TABLE_FAR_DEPTH_M) * (rows - far_row) / span
    ).astype(np.float32)
    depth = np.empty((h, w), dtype=np.float32)
    depth[:far_row] = _WALL_DEPTH_M
    depth[far_row:] = table_rows[far_row:, None]

    tx0, ty0, tx1, ty1 = _box(_TRAY_BOX_REF_PX, sx, sy)
    rgb[ty0:ty1, tx0:tx1] = np.array(_TRAY_RGB, dtype=np.float32)
    if scene.missing_depth:
        depth[ty0:ty1, tx0:tx1] = np.nan  # dark and glossy: no reading
        seeds = (rng.random((far_row, w)) < _WALL_HOLE_FRACTION).astype(np.uint8)
        size = max(round(_WALL_HOLE_SIZE_REF_PX * scale), 1)
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * size + 1, 2 * size + 1))
        holes = cv2.dilate(seeds, kernel).astype(bool)
        holes[-2 * size - 2 :] = False  # keep the table's far edge whole
        depth[:far_row][holes] = np.nan

    shade = (1.0 + _SHADE_SPREAD * np.clip(coarse / 2.0, -1.0, 1.0)).astype(np.float32)
    base_rgb = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
    draws = rng.standard_normal((_NOISE_BANK, h, w, 3), dtype=np.float32)
    colour_noise = np.clip(np.rint(draws * scene.noise_std), -127, 127).astype(np.int8)
    depth_noise = rng.standard_normal((_NOISE_BANK, h, w), dtype=np.float32)
    depth_noise *= np.float32(scene.depth_noise_m)
    chance = rng.integers(0, 256, size=(_NOISE_BANK, h, w), dtype=np.uint8)
    return _Assets(base_rgb, depth, table_rows, shade, colour_noise, depth_noise, chance)


# --------------------------------------------------------------------------------------
# Per-frame drawing


@dataclass(frozen=True)
class _Pose:
    gap_px: float
    tip_depth_m: float
    holding: bool
    touching: bool
    dx_px: int
    dy_px: int
    gain: float


def _pose(scene: HeadScene, index: int, rng: np.random.Generator, table_tip_m: float) -> _Pose:
    sx = scene.width / _REF_WIDTH_PX
    holding = held_at(scene, index)
    before = scene.grasp_frame is None or index < scene.grasp_frame
    if holding:
        gap, tip, touching = _GAP_HELD_REF_PX, table_tip_m - _LIFT_M, False
    elif before and scene.rest_on_table:
        gap, tip, touching = _GAP_OPEN_REF_PX, table_tip_m, True
    elif before:
        gap, tip, touching = _GAP_OPEN_REF_PX, table_tip_m - _HOVER_M, False
    else:  # the box was lost
        gap, tip, touching = _GAP_CLOSED_REF_PX, table_tip_m - _LIFT_M, False
    jitter = rng.uniform(-scene.jitter_px, scene.jitter_px, size=2) if scene.jitter_px else (0, 0)
    gain = float(rng.uniform(0.96, 1.04))
    return _Pose(
        gap * sx, tip, holding, touching, round(float(jitter[0])), round(float(jitter[1])), gain
    )


def _gripper_shapes(
    scene: HeadScene, pose: _Pose
) -> tuple[BoolImage, BoolImage, tuple[int, int, int, int]]:
    """Masks of the arm and of the gripper (palm and fingers); the gap box x0, y0, x1, y1."""
    h, w = scene.height, scene.width
    sx, sy = w / _REF_WIDTH_PX, h / _REF_HEIGHT_PX
    cx = w / 2.0 + pose.dx_px
    tip = round(_TIP_ROW_REF_PX * sy) + pose.dy_px
    palm_top = round(_PALM_TOP_REF_PX * sy) + pose.dy_px
    palm_bottom = round(_PALM_BOTTOM_REF_PX * sy) + pose.dy_px
    half_gap = pose.gap_px / 2.0
    finger_w = _FINGER_WIDTH_REF_PX * sx
    gx0, gx1 = round(cx - half_gap), round(cx + half_gap)  # gap: columns gx0 .. gx1 - 1
    fw = round(finger_w)
    palm_half = max(_PALM_HALF_WIDTH_REF_PX * sx, half_gap + finger_w)

    gripper = np.zeros((h, w), dtype=np.uint8)
    gripper[tip:palm_top, gx0 - fw : gx0] = 1
    gripper[tip:palm_top, gx1 : gx1 + fw] = 1
    gripper[palm_top:palm_bottom, round(cx - palm_half) : round(cx + palm_half)] = 1

    arm = np.zeros((h, w), dtype=np.uint8)
    top_half = _ARM_HALF_WIDTH_TOP_REF_PX * sx
    bottom_half = _ARM_HALF_WIDTH_BOTTOM_REF_PX * sx
    polygon = np.array(
        [
            [cx - top_half, palm_bottom],
            [cx + top_half, palm_bottom],
            [cx + bottom_half, h + 4],
            [cx - bottom_half, h + 4],
        ]
    )
    cv2.fillPoly(arm, [np.rint(polygon).astype(np.int32)], 1)
    return arm.astype(bool), gripper.astype(bool), (gx0, tip, gx1, palm_top)


def _outline(mask: BoolImage) -> BoolImage:
    """Pixels of ``mask`` and outside it within one pixel of its border."""
    m = mask.view(np.uint8)
    kernel = np.ones((3, 3), dtype=np.uint8)
    grown = np.asarray(cv2.dilate(m, kernel), dtype=bool)
    shrunk = np.asarray(cv2.erode(m, kernel), dtype=bool)
    out: BoolImage = grown & ~shrunk
    return out


def _paint(
    colour: NDArray[np.float32], mask: BoolImage, rgb: tuple[int, int, int], shade: FloatImage
) -> None:
    colour[mask] = np.asarray(rgb, dtype=np.float32)[None, :] * shade[mask][:, None]


def render_head_view(scene: HeadScene, index: int) -> HeadView:
    """Render frame ``index`` of ``scene`` with its ground truth.

    Parameters
    ----------
    scene : HeadScene
    index : int
        Frame number in ``[0, scene.frames)``.

    Returns
    -------
    HeadView
        The frame (colour, depth, ``labels["held"]``) and the gripper, held-box and
        distractor masks. The same scene and index always give the same arrays.

    Examples
    --------
    >>> view = render_head_view(HeadScene(grasp_frame=0), 0)
    >>> view.frame.colour.shape, view.held
    ((480, 640, 3), True)
    """
    if not 0 <= index < scene.frames:
        raise InputError(f"index: expected 0 <= index < {scene.frames}, got {index}")
    assets = _assets(scene)
    rng = np.random.default_rng([scene.seed, index])
    h, w = scene.height, scene.width
    sx, sy = w / _REF_WIDTH_PX, h / _REF_HEIGHT_PX
    tip_row = round(_TIP_ROW_REF_PX * sy)
    pose = _pose(scene, index, rng, float(assets.table_depth_rows[tip_row]))
    slot = int(rng.integers(0, _NOISE_BANK))

    colour = assets.base_rgb.astype(np.float32)
    depth = assets.base_depth.copy()
    rows = np.arange(h, dtype=np.float32)
    unit = np.ones((h, w), dtype=np.float32)

    distractor = np.zeros((h, w), dtype=bool)
    if scene.distractor:
        x0, y0, x1, y1 = _box(_DISTRACTOR_BOX_REF_PX, sx, sy)
        distractor[y0:y1, x0:x1] = True
        _paint(colour, distractor, scene.gripper_rgb, assets.shade)
        depth[distractor] = assets.table_depth_rows[y1 - 1] - _DISTRACTOR_IN_FRONT_M

    arm, gripper, (gx0, gtop, gx1, gbottom) = _gripper_shapes(scene, pose)
    gripper_rows = (
        pose.tip_depth_m - (rows - (tip_row + pose.dy_px)) * (_GRIPPER_SLOPE_M_PER_REF_ROW / sy)
    ).astype(np.float32)
    arm_depth = np.broadcast_to(gripper_rows[:, None], (h, w))
    _paint(colour, arm, _ARM_RGB, unit)
    depth[arm] = arm_depth[arm]

    held_box = np.zeros((h, w), dtype=bool)
    if pose.holding:
        top = round(_OBJECT_TOP_REF_PX * sy) + pose.dy_px
        held_box[top:gbottom, gx0:gx1] = True
        texture = (1.0 + 0.04 * np.sin(rows / 3.0))[:, None] * unit
        _paint(colour, held_box, _OBJECT_RGB, texture)
        depth[held_box] = arm_depth[held_box] + _OBJECT_BEHIND_M

    _paint(colour, gripper, scene.gripper_rgb, assets.shade)
    depth[gripper] = arm_depth[gripper]

    if scene.missing_depth:
        near = round(_NEAR_ROWS_REF_PX * sy)
        depth[h - near :][arm[h - near :]] = np.nan  # too close for the sensor
        if scene.edge_holes > 0:
            border = (_outline(held_box) | _outline(distractor)) & ~gripper
            depth[border & (assets.chance[slot] < round(256 * scene.edge_holes))] = np.nan

    if scene.noise_std > 0:
        colour += assets.colour_noise[slot]
    colour *= np.float32(pose.gain)
    if scene.depth_noise_m > 0:
        depth += assets.depth_noise[slot]
    if scene.missing_as_zero:
        depth[np.isnan(depth)] = 0.0
    frame = Frame(
        colour=np.clip(np.rint(colour), 0, 255).astype(np.uint8),
        depth=depth,
        stamp_s=index / scene.fps,
        index=index,
        labels={"held": int(pose.holding)},
    )
    return HeadView(frame, gripper, held_box, distractor, pose.holding, pose.touching)


def render_calibration_images(
    *, count: int = 5, seed: int = 0, width: int = 640, height: int = 480,
    gripper_rgb: tuple[int, int, int] = GRIPPER_RGB, distractor: bool = False,
) -> list[tuple[NDArray[np.uint8], NDArray[np.uint8]]]:
    """Images of the gripper under different lighting, with their masks (S2 §2).

    Parameters
    ----------
    count : int
        Number of images (S2 §2 uses five).
    seed : int
        Seed of the scenes, lighting and noise.
    width, height : int
        Image size in pixels.
    gripper_rgb : (int, int, int)
        The gripper's colour.
    distractor : bool
        Also draw the gripper-coloured box on the table (it is background in the mask).

    Returns
    -------
    list of (image, mask)
        ``image`` ``(H, W, 3)`` uint8 RGB; ``mask`` ``(H, W)`` uint8, 255 = gripper, 0
        elsewhere, as the sequence format's ``calibration/`` folder holds them. The
        images span brightness 0.8 to 1.2 (with a slight colour cast each), the gripper
        open or holding the box, at different places.
    """
    if count < 1:
        raise InputError(f"count: expected >= 1, got {count}")
    rng = np.random.default_rng(seed)
    # Brightness from 0.8 to 1.2 across the images, in a shuffled order.
    brightness = np.linspace(0.8, 1.2, count) if count > 1 else np.ones(1)
    brightness = brightness[rng.permutation(count)]
    pairs: list[tuple[NDArray[np.uint8], NDArray[np.uint8]]] = []
    for i in range(count):
        scene = HeadScene(
            width=width, height=height, frames=1, seed=seed * 1000 + i,
            grasp_frame=0 if i % 2 else None, distractor=distractor,
            gripper_rgb=gripper_rgb, jitter_px=12.0,
        )
        view = render_head_view(scene, 0)
        # Lighting: overall brightness and a slight colour cast per image.
        gain = brightness[i] * rng.uniform(0.97, 1.03, size=3)
        lit = view.frame.colour.astype(np.float32) * gain.astype(np.float32)[None, None, :]
        image = np.clip(np.rint(lit), 0, 255).astype(np.uint8)
        pairs.append((image, view.gripper_mask.astype(np.uint8) * np.uint8(255)))
    return pairs


class SyntheticHeadSource(SceneSource):
    """A generated head-camera grasp sequence with known ``held`` labels, as a source.

    Parameters
    ----------
    scene : HeadScene, optional
        What to generate; the default :class:`HeadScene` when omitted.

    Examples
    --------
    >>> source = SyntheticHeadSource(HeadScene(frames=4, grasp_frame=2))
    >>> [frame.labels["held"] for frame in source]
    [0, 0, 1, 1]
    """

    def __init__(self, scene: HeadScene | None = None) -> None:
        self.scene = scene if scene is not None else HeadScene()
        s = self.scene
        sx, sy = s.width / _REF_WIDTH_PX, s.height / _REF_HEIGHT_PX
        info = SourceInfo(
            path=None,
            fps=s.fps,
            frames=s.frames,
            width=s.width,
            height=s.height,
            has_depth=True,
            intrinsics=Intrinsics(
                width=s.width, height=s.height, fx=525.0 * sx, fy=525.0 * sy,
                cx=s.width / 2.0, cy=s.height / 2.0,
            ),
            camera="external",
            label=SequenceLabel(held_at_end=held_at(s, s.frames - 1)),
            object=ObjectInfo(name="synthetic blue box", textured=False, transparent=False,
                              compliant=False),
            extra={"generator": "synthetic-head", "seed": s.seed},
        )
        super().__init__(info)

    def frame_at(self, index: int) -> Frame:
        """Frame ``index`` without its ground truth."""
        return render_head_view(self.scene, index).frame

    def render(self, index: int) -> HeadView:
        """Frame ``index`` with its ground truth (see :func:`render_head_view`)."""
        return render_head_view(self.scene, index)
