"""A procedurally generated RGB-D grasp seen from a wrist camera, with known slip.

The scene is what a wrist-mounted RGB-D camera sees while a parallel gripper closes on a
box, lifts it off a table and (optionally) lets it slip:

- far behind, textured clutter (0.8-1.5 m) that can drift sideways or diagonally;
- a textured table below and behind the box, nearer than 0.30 m at first (0.22 m at the
  bottom rows), that slides down through the image and recedes once the lift starts;
- the box between the fingers at the bottom centre (0.16-0.19 m), touching the image
  bottom, textured (smoothed noise and printed-label shapes) or plain;
- optionally a still occluder in front of part of the box (0.125 m);
- the two fingers at the bottom left and right (uniform grey, 0.10-0.14 m), whose inner
  edges sit at the contact points given by :func:`finger_calibration`.

Everything random is drawn once from the scene's seed, so iterating twice gives the same
frames. Textures are rendered once; each frame only warps and composites them, so memory
does not grow with the number of frames.

References
----------
S0 §2.2-2.3: the object mask (depth below 0.30 m, fingers from closure through a cubic
spline, ellipse, half-dome) and the optical-flow majority vote this scene exercises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.errors import InputError
from gripsight.frames import Frame, GripperState, Intrinsics
from gripsight.sources.base import ObjectInfo, SequenceLabel, SourceInfo
from gripsight.synthetic.source import SceneSource

__all__ = [
    "GraspScene",
    "Squeeze",
    "SyntheticGraspSource",
    "closure_at",
    "demo_scene",
    "finger_calibration",
    "object_offset_px",
]

FloatImage = NDArray[np.float32]

# Geometry is laid out on a 640 x 480 reference image and scaled with the image size.
_REF_WIDTH_PX = 640.0
_REF_HEIGHT_PX = 480.0
_OBJECT_WIDTH_REF_PX = 220.0
_OBJECT_VISIBLE_HEIGHT_REF_PX = 260.0
_FINGER_TOP_REF_PX = 300.0  # first image row of the fingers
_FINGER_TOP_WIDTH_REF_PX = 70.0  # finger width at its top row
_FINGER_BOTTOM_WIDTH_REF_PX = 150.0  # finger width at the image bottom
# Half the distance between the finger contact points against closure c, reference px:
# 300 - 260 c + 40 c^2 (monotone on [0, 1]; 300 px fully open, 80 px fully closed).
_HALF_GAP_COEFFS_REF_PX = (300.0, -260.0, 40.0)
_OPEN_CLOSURE = 0.2  # closure before the grasp closes
_TABLE_FAR_EDGE_REF_PX = 150.0  # image row of the table's far edge before the lift
_TABLE_NEAR_ROW_REF_PX = 190.0  # image row where the table is 0.30 m away before the lift

# Depths in metres.
_FINGER_DEPTH_BOTTOM_M = 0.10
_FINGER_DEPTH_TOP_M = 0.14
_OBJECT_DEPTH_TOP_M = 0.19
_OBJECT_DEPTH_BOTTOM_M = 0.16
_OBJECT_DEPTH_MIN_M = 0.15
_OCCLUDER_DEPTH_M = 0.125
_TABLE_DEPTH_BOTTOM_M = 0.22
_TABLE_DEPTH_NEAR_ROW_M = 0.30
_TABLE_DEPTH_GAIN_M_PER_REF_PX = 0.002  # the table recedes as it slides down (grazing view)
_BACKGROUND_DEPTH_MIN_M = 0.8
_BACKGROUND_DEPTH_MAX_M = 1.5

_EDGE_HOLE_BAND_REF_PX = 3.0  # depth holes lie within this distance of the box outline
_NOISE_BANK_FRAMES = 9  # pre-drawn noise images, used in turn

# Blur of the printed shapes: keeps subpixel motion smooth under bilinear warping.
_BOX_TEXTURE_BLUR_REF_PX = 0.6
_FINGER_RGB = (108, 110, 114)
_OBJECT_PLAIN_RGB = (150, 172, 196)


@dataclass(frozen=True)
class Squeeze:
    """A compliant squeeze: the box texture stretches horizontally about its centre.

    The horizontal scale of the texture ramps linearly from 1 at ``start_frame`` to
    ``stretch`` at ``start_frame + frames`` and stays there; the box outline does not
    change. The texture moves horizontally, which is not slip.

    Parameters
    ----------
    start_frame : int
        Last frame with the unstretched texture.
    frames : int
        Number of frames the stretch takes (at least 1).
    stretch : float
        Final horizontal scale of the texture (e.g. 1.08).
    """

    start_frame: int
    frames: int = 10
    stretch: float = 1.08


@dataclass(frozen=True)
class GraspScene:
    """Everything that defines a synthetic grasp sequence.

    Speeds and motions are in pixels of the generated image; the layout (box, fingers,
    table) is defined on a 640 x 480 image and scales with ``width`` and ``height``.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fps : float
        Frame rate in frames per second (frame ``i`` is stamped ``i / fps``).
    frames : int
        Number of frames.
    seed : int
        Seed of every random choice (textures, clutter, noise, depth holes).
    object_textured : bool
        True: the box carries a high-frequency texture with printed-label shapes;
        False: a flat colour with very faint shading.
    grasp_close_frame : int
        Frame at which the fingers reach the box; closure rises smoothly from 0.2 at frame
        0 to the closed value there and stays constant after.
    lift_start_frame : int or None
        Last frame before the lift; None: no lift. During the lift the table slides down
        through the image and recedes (its depth passes 0.30 m after some frames).
    lift_speed_px_per_frame : float
        How fast the table slides down the image during the lift.
    lift_frames : int or None
        How many frames the lift lasts; None: until the end.
    slip_onset_frame : int or None
        First frame at which the box has moved relative to the gripper; None: no slip.
    slip_speed_px_per_frame : float
        Displacement of the box per frame while it slips.
    slip_direction_deg : float
        Direction of the slip in the image: 0 = right, 90 = down.
    slip_frames : int
        How many frames the slip lasts; then the box stops (still held).
    squeeze : Squeeze or None
        A horizontal compliant deformation of the box texture; None: rigid box.
    occluder : float
        Fraction of the box's width (over its whole visible height) covered by a still,
        textured occluder in front of it, centred on the box; 0: none.
    background_motion : tuple of float
        ``(dx, dy)`` motion of the far clutter in pixels per frame.
    table : bool
        Whether the table is drawn.
    noise_std : float
        Standard deviation of the colour noise in grey levels (0-255).
    depth_noise_m : float
        Standard deviation of the depth noise in metres.
    depth_holes : float
        Fraction of the pixels within a few pixels of the box outline that have no depth
        reading (NaN).
    """

    width: int = 640
    height: int = 480
    fps: float = 30.0
    frames: int = 120
    seed: int = 7
    object_textured: bool = True
    grasp_close_frame: int = 10
    lift_start_frame: int | None = 30
    lift_speed_px_per_frame: float = 2.0
    lift_frames: int | None = None
    slip_onset_frame: int | None = None
    slip_speed_px_per_frame: float = 2.0
    slip_direction_deg: float = 90.0
    slip_frames: int = 20
    squeeze: Squeeze | None = None
    occluder: float = 0.0
    background_motion: tuple[float, float] = (0.0, 0.0)
    table: bool = True
    noise_std: float = 2.0
    depth_noise_m: float = 0.002
    depth_holes: float = 0.3

    def __post_init__(self) -> None:
        if self.width < 64 or self.height < 48:
            raise InputError(
                f"scene: expected width >= 64 and height >= 48, got {self.width}x{self.height}"
            )
        if not self.fps > 0:
            raise InputError(f"scene: expected fps > 0, got {self.fps}")
        if self.frames < 1:
            raise InputError(f"scene: expected frames >= 1, got {self.frames}")
        if self.grasp_close_frame < 0:
            raise InputError(
                f"scene: expected grasp_close_frame >= 0, got {self.grasp_close_frame}"
            )
        if self.lift_start_frame is not None and self.lift_start_frame < 0:
            raise InputError(
                f"scene: expected lift_start_frame >= 0 or None, got {self.lift_start_frame}"
            )
        if self.lift_frames is not None and self.lift_frames < 0:
            raise InputError(f"scene: expected lift_frames >= 0 or None, got {self.lift_frames}")
        if self.slip_onset_frame is not None and not (
            0 < self.slip_onset_frame < self.frames
        ):
            raise InputError(
                f"scene: expected slip_onset_frame in [1, {self.frames - 1}] or None, "
                f"got {self.slip_onset_frame}"
            )
        if self.slip_frames < 1:
            raise InputError(f"scene: expected slip_frames >= 1, got {self.slip_frames}")
        for name in ("lift_speed_px_per_frame", "slip_speed_px_per_frame"):
            if getattr(self, name) < 0:
                raise InputError(f"scene: expected {name} >= 0, got {getattr(self, name)}")
        if not (0.0 <= self.occluder <= 0.9):
            raise InputError(f"scene: expected occluder in [0, 0.9], got {self.occluder}")
        if not (0.0 <= self.depth_holes <= 1.0):
            raise InputError(f"scene: expected depth_holes in [0, 1], got {self.depth_holes}")
        if self.noise_std < 0 or self.depth_noise_m < 0:
            raise InputError(
                "scene: expected noise_std >= 0 and depth_noise_m >= 0, "
                f"got {self.noise_std} and {self.depth_noise_m}"
            )
        if len(self.background_motion) != 2:
            raise InputError(
                f"scene: expected background_motion (dx, dy), got {self.background_motion}"
            )
        squeeze = self.squeeze
        if squeeze is not None and (squeeze.frames < 1 or not 0.5 <= squeeze.stretch <= 2.0):
            raise InputError(
                "scene: expected squeeze frames >= 1 and stretch in [0.5, 2], "
                f"got frames={squeeze.frames}, stretch={squeeze.stretch}"
            )


def demo_scene() -> GraspScene:
    """The built-in sample sequence (``gripsight demo``).

    A textured box is grasped (frame 10), lifted off a textured table from frame 30 (the
    table is nearer than 0.30 m for the first part of the lift), while clutter drifts
    behind; at frame 95 the box slips down at 2.5 px per frame for 20 frames and stops,
    still held. 640 x 480 at 30 fps, 150 frames.

    Returns
    -------
    GraspScene
    """
    return GraspScene(
        width=640,
        height=480,
        fps=30.0,
        frames=150,
        seed=7,
        object_textured=True,
        grasp_close_frame=10,
        lift_start_frame=30,
        lift_speed_px_per_frame=2.0,
        slip_onset_frame=95,
        slip_speed_px_per_frame=2.5,
        slip_direction_deg=90.0,
        slip_frames=20,
        background_motion=(1.5, 0.5),
        table=True,
    )


# --------------------------------------------------------------------------------------
# Geometry shared by the renderer, the labels and the calibration


def _scale(scene: GraspScene) -> tuple[float, float]:
    return scene.width / _REF_WIDTH_PX, scene.height / _REF_HEIGHT_PX


def _half_gap_px(scene: GraspScene, closure: float) -> float:
    a, b, c = _HALF_GAP_COEFFS_REF_PX
    return (a + b * closure + c * closure * closure) * _scale(scene)[0]


def _object_width_px(scene: GraspScene) -> float:
    return _OBJECT_WIDTH_REF_PX * _scale(scene)[0]


def _closed_closure(scene: GraspScene) -> float:
    """Closure at which the contact points meet the box's sides."""
    a, b, c = _HALF_GAP_COEFFS_REF_PX
    target = _OBJECT_WIDTH_REF_PX / 2.0
    # c x^2 + b x + (a - target) = 0, smaller root (the half gap falls with closure).
    disc = b * b - 4.0 * c * (a - target)
    return (-b - math.sqrt(disc)) / (2.0 * c)


def _contact_x_px(scene: GraspScene, closure: float) -> tuple[float, float]:
    centre = scene.width / 2.0
    half = _half_gap_px(scene, closure)
    return centre - half, centre + half


def closure_at(scene: GraspScene, index: int) -> float:
    """Finger closure reported at frame ``index``.

    Closure rises smoothly (smoothstep) from 0.2 at frame 0 to the closed value at
    ``scene.grasp_close_frame`` and stays constant after; both fingers report the same.

    Parameters
    ----------
    scene : GraspScene
    index : int
        Frame number.

    Returns
    -------
    float
        Closure in ``[0, 1]``.
    """
    closed = _closed_closure(scene)
    if scene.grasp_close_frame <= 0 or index >= scene.grasp_close_frame:
        return closed
    u = max(0.0, index / scene.grasp_close_frame)
    ramp = u * u * (3.0 - 2.0 * u)
    return _OPEN_CLOSURE + (closed - _OPEN_CLOSURE) * ramp


def finger_calibration(
    scene: GraspScene,
) -> tuple[tuple[tuple[float, float], ...], tuple[tuple[float, float], ...]]:
    """Closure to contact-point column pairs for the left and right fingers.

    A cubic spline through these pairs recovers where each finger's inner edge (its
    contact with the object) is drawn for any closure (S0 §2.2).

    Parameters
    ----------
    scene : GraspScene

    Returns
    -------
    left, right : tuple of (closure, x_px) pairs
        Six pairs each at closures 0, 0.2, ..., 1.0; ``x_px`` is the image column of the
        contact point (the first column right of the left finger, the first column of the
        right finger). Left increases and right decreases with closure.

    References
    ----------
    S0 §2.2: cubic spline from finger closure to the contact point's pixel column.
    """
    closures = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
    left = tuple((c, _contact_x_px(scene, c)[0]) for c in closures)
    right = tuple((c, _contact_x_px(scene, c)[1]) for c in closures)
    return left, right


def object_offset_px(scene: GraspScene, index: int) -> tuple[float, float]:
    """Displacement ``(dx, dy)`` of the box in the image at frame ``index``, in pixels.

    Zero before ``slip_onset_frame``; grows by ``slip_speed_px_per_frame`` per frame in
    ``slip_direction_deg`` for ``slip_frames`` frames (the onset frame included), then
    stays constant.

    Parameters
    ----------
    scene : GraspScene
    index : int
        Frame number.

    Returns
    -------
    tuple of float
    """
    onset = scene.slip_onset_frame
    if onset is None:
        return 0.0, 0.0
    steps = min(max(index - onset + 1, 0), scene.slip_frames)
    distance = steps * scene.slip_speed_px_per_frame
    angle = math.radians(scene.slip_direction_deg)
    return distance * math.cos(angle), distance * math.sin(angle)


def _is_slipping(scene: GraspScene, index: int) -> bool:
    onset = scene.slip_onset_frame
    if onset is None or scene.slip_speed_px_per_frame == 0:
        return False
    return onset <= index < onset + scene.slip_frames


def _lift_px(scene: GraspScene, index: int) -> float:
    start = scene.lift_start_frame
    if start is None:
        return 0.0
    steps = max(index - start, 0)
    if scene.lift_frames is not None:
        steps = min(steps, scene.lift_frames)
    return steps * scene.lift_speed_px_per_frame


def _texture_stretch(scene: GraspScene, index: int) -> float:
    squeeze = scene.squeeze
    if squeeze is None:
        return 1.0
    u = min(max((index - squeeze.start_frame) / squeeze.frames, 0.0), 1.0)
    return 1.0 + (squeeze.stretch - 1.0) * u


# --------------------------------------------------------------------------------------
# Textures, rendered once


def _periodic_noise(
    rng: np.random.Generator, shape: tuple[int, int], sigma_px: float
) -> FloatImage:
    """Gaussian-smoothed white noise that wraps around, scaled to zero mean, unit std."""
    white = rng.standard_normal(shape)
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :]
    gain = np.exp(-2.0 * (math.pi * sigma_px) ** 2 * (fx * fx + fy * fy))
    smooth = np.fft.irfft2(np.fft.rfft2(white) * gain, s=shape)
    smooth -= smooth.mean()
    std = float(smooth.std())
    return (smooth / (std if std > 0 else 1.0)).astype(np.float32)


def _to_rgb(image: NDArray[np.floating]) -> NDArray[np.uint8]:
    rgb: NDArray[np.uint8] = np.clip(np.rint(image), 0, 255).astype(np.uint8)
    return rgb


def _random_rgb(rng: np.random.Generator, low: int = 30, high: int = 230) -> tuple[int, ...]:
    return tuple(int(v) for v in rng.integers(low, high, size=3))


def _render_clutter(
    rng: np.random.Generator, height: int, width: int, scale: float
) -> tuple[NDArray[np.uint8], FloatImage]:
    """Far clutter that tiles seamlessly: colour and depth in metres."""
    base = _periodic_noise(rng, (height, width), 2.0 * scale)
    coarse = _periodic_noise(rng, (height, width), 25.0 * scale)
    tone = np.array(_random_rgb(rng, 90, 160), dtype=np.float32)
    colour = tone[None, None, :] * (1.0 + 0.15 * coarse[..., None]) + 18.0 * base[..., None]
    canvas = _to_rgb(colour)
    # Shapes drawn at four wrapped copies so that they tile across the borders.
    for _ in range(int(40 * scale * scale) + 10):
        cx = int(rng.integers(0, width))
        cy = int(rng.integers(0, height))
        size = int(rng.integers(int(12 * scale) + 2, int(70 * scale) + 4))
        colour_rgb = _random_rgb(rng)
        kind = int(rng.integers(0, 3))
        aspect = float(rng.uniform(0.4, 1.6))
        for ox in (0, -width):
            for oy in (0, -height):
                x, y = cx + ox, cy + oy
                if kind == 0:
                    cv2.rectangle(
                        canvas, (x, y), (x + size, y + int(size * aspect)), colour_rgb, -1
                    )
                elif kind == 1:
                    cv2.circle(canvas, (x + size // 2, y + size // 2), size // 2, colour_rgb, -1)
                else:
                    cv2.line(canvas, (x, y), (x + size, y + int(size * aspect)), colour_rgb, 4)
    depth_field = _periodic_noise(rng, (height, width), 40.0 * scale)
    unit = np.clip(0.5 + 0.25 * depth_field, 0.0, 1.0)
    depth = _BACKGROUND_DEPTH_MIN_M + (_BACKGROUND_DEPTH_MAX_M - _BACKGROUND_DEPTH_MIN_M) * unit
    return canvas, depth.astype(np.float32)


def _render_table(
    rng: np.random.Generator, height: int, width: int, scale: float
) -> NDArray[np.uint8]:
    """A wood-grain table top: stretched noise with a darker far edge."""
    grain = _periodic_noise(rng, (height, max(width // 8, 8)), 1.0 * scale)
    grain = np.asarray(
        cv2.resize(grain, (width, height), interpolation=cv2.INTER_CUBIC), dtype=np.float32
    )
    fine = _periodic_noise(rng, (height, width), 1.2 * scale)
    wood = np.array((168.0, 122.0, 78.0), dtype=np.float32)
    colour = wood[None, None, :] * (1.0 + 0.12 * grain[..., None]) + 12.0 * fine[..., None]
    canvas = _to_rgb(colour)
    edge = max(int(round(6 * scale)), 2)
    canvas[:edge] = (canvas[:edge].astype(np.float32) * 0.55).astype(np.uint8)
    return canvas


def _render_box_texture(
    rng: np.random.Generator, height: int, width: int, scale: float, textured: bool
) -> NDArray[np.uint8]:
    """The box face: high-frequency texture with labels, or a plain faintly shaded colour."""
    if not textured:
        shading = _periodic_noise(rng, (height, width), 60.0 * scale)
        plain = np.array(_OBJECT_PLAIN_RGB, dtype=np.float32)
        return _to_rgb(plain[None, None, :] + 1.5 * shading[..., None])
    fine = _periodic_noise(rng, (height, width), 1.3 * scale)
    medium = _periodic_noise(rng, (height, width), 5.0 * scale)
    board = np.array((196.0, 158.0, 112.0), dtype=np.float32)
    colour = board[None, None, :] * (1.0 + 0.10 * medium[..., None]) + 28.0 * fine[..., None]
    canvas = _to_rgb(colour)
    letters = "ABCDEFGHJKLMNPRSTUVWXYZ0123456789"
    for _ in range(int(14 * scale * scale) + 6):
        x = int(rng.integers(0, width))
        y = int(rng.integers(0, height))
        w = int(rng.integers(int(20 * scale) + 4, int(90 * scale) + 8))
        h = int(rng.integers(int(12 * scale) + 4, int(50 * scale) + 8))
        kind = int(rng.integers(0, 4))
        ink = _random_rgb(rng, 10, 120)
        if kind == 0:  # a printed label with lines of text
            cv2.rectangle(canvas, (x, y), (x + w, y + h), (236, 234, 226), -1)
            cv2.rectangle(canvas, (x, y), (x + w, y + h), ink, 1)
            text = "".join(letters[int(i)] for i in rng.integers(0, len(letters), size=6))
            cv2.putText(
                canvas, text, (x + 3, y + h // 2 + 4), cv2.FONT_HERSHEY_SIMPLEX,
                0.35 * scale + 0.1, ink, 1, cv2.LINE_AA,
            )
        elif kind == 1:
            cv2.circle(canvas, (x, y), max(h // 2, 3), ink, -1, cv2.LINE_AA)
        elif kind == 2:  # stripes, like a bar code
            for k in range(0, w, max(int(4 * scale), 2)):
                thick = int(rng.integers(1, 3))
                cv2.line(canvas, (x + k, y), (x + k, y + h), ink, thick)
        else:
            cv2.ellipse(canvas, (x, y), (max(w // 2, 3), max(h // 3, 2)), float(
                rng.uniform(0, 180)), 0, 360, _random_rgb(rng), -1, cv2.LINE_AA)
    blurred = cv2.GaussianBlur(canvas, (0, 0), _BOX_TEXTURE_BLUR_REF_PX * scale)
    return np.asarray(blurred, dtype=np.uint8)


def _render_occluder(
    rng: np.random.Generator, height: int, width: int, scale: float
) -> NDArray[np.uint8]:
    fine = _periodic_noise(rng, (height, width), 1.5 * scale)
    green = np.array((70.0, 140.0, 90.0), dtype=np.float32)
    colour = green[None, None, :] + 30.0 * fine[..., None]
    canvas = _to_rgb(colour)
    for y in range(0, height, max(int(14 * scale), 3)):
        cv2.line(canvas, (0, y), (width, y + int(6 * scale)), (230, 220, 60), 2)
    return canvas


@dataclass(frozen=True, eq=False)
class _Assets:
    """Everything pre-rendered for one scene."""

    clutter_rgb: NDArray[np.uint8]
    clutter_depth: FloatImage
    table_rgb: NDArray[np.uint8] | None
    box_rgb: NDArray[np.uint8]
    box_pad_px: int
    box_height_px: int
    box_depth_per_row: FloatImage
    hole_mask: NDArray[np.bool_]
    hole_band_px: int
    occluder_rgb: NDArray[np.uint8] | None
    occluder_cols: tuple[int, int]
    colour_noise: NDArray[np.int8] | None
    depth_noise: FloatImage | None
    finger_rows: NDArray[np.float32] = field(repr=False)


def _prerender(scene: GraspScene) -> _Assets:
    rng = np.random.default_rng(scene.seed)
    h, w = scene.height, scene.width
    sx, sy = _scale(scene)
    scale = min(sx, sy)
    clutter_rgb, clutter_depth = _render_clutter(rng, h, w, scale)
    table_rgb = _render_table(rng, h, w, scale) if scene.table else None

    slip_total = scene.slip_speed_px_per_frame * scene.slip_frames
    if scene.slip_onset_frame is None:
        slip_total = 0.0
    pad = int(math.ceil(slip_total + 8 * scale)) + 4
    visible_h = _OBJECT_VISIBLE_HEIGHT_REF_PX * sy
    box_h = int(math.ceil(visible_h + slip_total + 8 * scale))
    box_w = int(math.ceil(_object_width_px(scene)))
    box_rgb = _render_box_texture(
        rng, box_h + 2 * pad, box_w + 2 * pad, scale, scene.object_textured
    )
    rows = np.arange(box_h, dtype=np.float32)
    slope = (_OBJECT_DEPTH_TOP_M - _OBJECT_DEPTH_BOTTOM_M) / max(visible_h, 1.0)
    box_depth = np.maximum(_OBJECT_DEPTH_TOP_M - slope * rows, _OBJECT_DEPTH_MIN_M)

    band = max(int(round(_EDGE_HOLE_BAND_REF_PX * scale)), 1)
    hole_mask = np.zeros((box_h + band, box_w + 2 * band), dtype=bool)
    if scene.depth_holes > 0:
        chance = rng.random(hole_mask.shape) < scene.depth_holes
        edge = np.zeros_like(hole_mask)
        edge[: 2 * band, :] = True  # about the top side
        edge[:, : 2 * band] = True  # about the left side
        edge[:, -2 * band :] = True  # about the right side
        hole_mask = chance & edge

    occluder_rgb: NDArray[np.uint8] | None = None
    occluder_cols = (0, 0)
    if scene.occluder > 0:
        x0 = w / 2.0 - _object_width_px(scene) / 2.0
        cover = scene.occluder * _object_width_px(scene)
        c0 = int(round(x0 + (_object_width_px(scene) - cover) / 2.0))
        c1 = int(round(x0 + (_object_width_px(scene) + cover) / 2.0))
        occluder_cols = (c0, c1)
        occluder_rgb = _render_occluder(rng, int(math.ceil(visible_h)) + 1, c1 - c0, scale)

    colour_noise: NDArray[np.int8] | None = None
    if scene.noise_std > 0:
        draws = rng.standard_normal((_NOISE_BANK_FRAMES, h, w, 3), dtype=np.float32)
        colour_noise = np.clip(np.rint(draws * scene.noise_std), -127, 127).astype(np.int8)
    depth_noise: FloatImage | None = None
    if scene.depth_noise_m > 0:
        draws = rng.standard_normal((_NOISE_BANK_FRAMES, h, w), dtype=np.float32)
        depth_noise = (draws * np.float32(scene.depth_noise_m)).astype(np.float32)

    finger_top = int(round(_FINGER_TOP_REF_PX * sy))
    finger_rows = np.linspace(
        _FINGER_DEPTH_TOP_M, _FINGER_DEPTH_BOTTOM_M, max(h - finger_top, 1), dtype=np.float32
    )
    return _Assets(
        clutter_rgb=np.tile(clutter_rgb, (2, 2, 1)),
        clutter_depth=np.tile(clutter_depth, (2, 2)),
        table_rgb=table_rgb,
        box_rgb=box_rgb,
        box_pad_px=pad,
        box_height_px=box_h,
        box_depth_per_row=box_depth.astype(np.float32),
        hole_mask=hole_mask,
        hole_band_px=band,
        occluder_rgb=occluder_rgb,
        occluder_cols=occluder_cols,
        colour_noise=colour_noise,
        depth_noise=depth_noise,
        finger_rows=finger_rows,
    )


# --------------------------------------------------------------------------------------
# Per-frame compositing

_WARP_FLAGS = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP


def _draw_clutter(
    scene: GraspScene, assets: _Assets, index: int
) -> tuple[NDArray[np.uint8], FloatImage]:
    h, w = scene.height, scene.width
    # The clutter is stored as 2 x 2 tiles of one period: moving it by (dx, dy) samples
    # the tiles from (-dx, -dy) wrapped into one period.
    ox = (-scene.background_motion[0] * index) % w
    oy = (-scene.background_motion[1] * index) % h
    shift = np.array([[1.0, 0.0, ox], [0.0, 1.0, oy]], dtype=np.float64)
    colour = cv2.warpAffine(
        assets.clutter_rgb, shift, (w, h), flags=_WARP_FLAGS, borderMode=cv2.BORDER_REFLECT
    )
    depth = cv2.warpAffine(
        assets.clutter_depth, shift, (w, h), flags=_WARP_FLAGS, borderMode=cv2.BORDER_REFLECT
    )
    return np.asarray(colour, dtype=np.uint8), np.asarray(depth, dtype=np.float32)


def _draw_table(
    scene: GraspScene, assets: _Assets, index: int, colour: NDArray[np.uint8], depth: FloatImage
) -> None:
    table = assets.table_rgb
    if table is None:
        return
    h, w = scene.height, scene.width
    sy = _scale(scene)[1]
    lift = _lift_px(scene, index)
    far_edge = _TABLE_FAR_EDGE_REF_PX * sy
    r0 = int(math.ceil(far_edge + lift))
    if r0 >= h:
        return
    # Image row v shows table row v - far_edge - lift.
    shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, r0 - far_edge - lift]], dtype=np.float64)
    colour[r0:] = cv2.warpAffine(
        table, shift, (w, h - r0), flags=_WARP_FLAGS, borderMode=cv2.BORDER_REFLECT
    )
    slope = (_TABLE_DEPTH_NEAR_ROW_M - _TABLE_DEPTH_BOTTOM_M) / (
        (_REF_HEIGHT_PX - 1.0 - _TABLE_NEAR_ROW_REF_PX) * sy
    )
    table_rows = np.arange(r0, h, dtype=np.float32) - np.float32(lift)
    rows_depth = (
        _TABLE_DEPTH_BOTTOM_M
        + slope * ((h - 1.0) - table_rows)
        + _TABLE_DEPTH_GAIN_M_PER_REF_PX * lift / sy
    ).astype(np.float32)
    depth[r0:] = rows_depth[:, None]


def _draw_box(
    scene: GraspScene, assets: _Assets, index: int, colour: NDArray[np.uint8], depth: FloatImage
) -> None:
    h, w = scene.height, scene.width
    sy = _scale(scene)[1]
    box_w = _object_width_px(scene)
    dx, dy = object_offset_px(scene, index)
    left = w / 2.0 - box_w / 2.0 + dx
    top = h - _OBJECT_VISIBLE_HEIGHT_REF_PX * sy + dy
    c0 = max(int(round(left)), 0)
    c1 = min(int(round(left + box_w)), w)
    r0 = max(int(round(top)), 0)
    r1 = min(int(round(top + assets.box_height_px)), h)
    if c1 <= c0 or r1 <= r0:
        return
    stretch = _texture_stretch(scene, index)
    pad = assets.box_pad_px
    # Image pixel (u, v) samples texture ((u - centre) / stretch + box_w / 2 + pad,
    # v - top + pad), with u, v relative to the region's corner (c0, r0).
    centre = left + box_w / 2.0
    inverse = np.array(
        [
            [1.0 / stretch, 0.0, (c0 - centre) / stretch + box_w / 2.0 + pad],
            [0.0, 1.0, r0 - top + pad],
        ],
        dtype=np.float64,
    )
    colour[r0:r1, c0:c1] = cv2.warpAffine(
        assets.box_rgb, inverse, (c1 - c0, r1 - r0), flags=_WARP_FLAGS,
        borderMode=cv2.BORDER_REFLECT,
    )
    row0 = int(round(r0 - top))
    rows = assets.box_depth_per_row[np.clip(np.arange(row0, row0 + r1 - r0), 0, None)]
    depth[r0:r1, c0:c1] = rows[:, None]

    # Depth holes move with the box: mask row 0 is image row round(top) - band.
    band = assets.hole_band_px
    holes = assets.hole_mask
    hr0 = int(round(top)) - band
    hc0 = int(round(left)) - band
    y0, y1 = max(hr0, 0), min(hr0 + holes.shape[0], h)
    x0, x1 = max(hc0, 0), min(hc0 + holes.shape[1], w)
    if y1 > y0 and x1 > x0:
        region = depth[y0:y1, x0:x1]
        region[holes[y0 - hr0 : y1 - hr0, x0 - hc0 : x1 - hc0]] = np.nan


def _draw_occluder(
    scene: GraspScene, assets: _Assets, colour: NDArray[np.uint8], depth: FloatImage
) -> None:
    occluder = assets.occluder_rgb
    if occluder is None:
        return
    h = scene.height
    c0, c1 = assets.occluder_cols
    r0 = max(h - occluder.shape[0] + 1, 0)
    colour[r0:, c0:c1] = occluder[: h - r0]
    depth[r0:, c0:c1] = _OCCLUDER_DEPTH_M


def _draw_fingers(
    scene: GraspScene, assets: _Assets, closure: float, colour: NDArray[np.uint8],
    depth: FloatImage,
) -> None:
    h = scene.height
    sx, sy = _scale(scene)
    top = int(round(_FINGER_TOP_REF_PX * sy))
    if top >= h:
        return
    left_x, right_x = _contact_x_px(scene, closure)
    inner_left = int(round(left_x)) - 1  # last column of the left finger
    inner_right = int(round(right_x))  # first column of the right finger
    top_w = int(round(_FINGER_TOP_WIDTH_REF_PX * sx))
    bottom_w = int(round(_FINGER_BOTTOM_WIDTH_REF_PX * sx))
    last = h - 1 - top
    left = np.array(
        [[inner_left, 0], [inner_left, last], [inner_left - bottom_w, last],
         [inner_left - top_w, 0]], dtype=np.int32,
    )
    right = np.array(
        [[inner_right, 0], [inner_right, last], [inner_right + bottom_w, last],
         [inner_right + top_w, 0]], dtype=np.int32,
    )
    mask = np.zeros((h - top, scene.width), dtype=np.uint8)
    cv2.fillPoly(mask, [left, right], 1)
    cv2.fillPoly(colour[top:], [left, right], _FINGER_RGB)
    np.copyto(depth[top:], assets.finger_rows[:, None], where=mask.view(np.bool_))


class SyntheticGraspSource(SceneSource):
    """A generated RGB-D grasp sequence with known slip, as a frame source.

    Parameters
    ----------
    scene : GraspScene, optional
        What to generate; the default :class:`GraspScene` when omitted.

    Attributes
    ----------
    info : SourceInfo
        Size, rate, intrinsics, camera placement, sequence label and object info.
    scene : GraspScene
        The scene being generated.

    Notes
    -----
    Each frame carries ``gripper`` (both closures, from :func:`closure_at`) and
    ``labels = {"slipping": 0 or 1, "held": 1}``; ``slipping`` is 1 on the frames at which
    the box has moved relative to the gripper since the previous frame.

    Examples
    --------
    >>> source = SyntheticGraspSource(GraspScene(frames=3, slip_onset_frame=1))
    >>> [frame.labels["slipping"] for frame in source]
    [0, 1, 1]
    """

    def __init__(self, scene: GraspScene | None = None) -> None:
        self.scene = scene if scene is not None else GraspScene()
        s = self.scene
        sx, sy = _scale(s)
        info = SourceInfo(
            path=None,
            fps=s.fps,
            frames=s.frames,
            width=s.width,
            height=s.height,
            has_depth=True,
            depth_scale=None,
            intrinsics=Intrinsics(
                width=s.width,
                height=s.height,
                fx=600.0 * sx,
                fy=600.0 * sy,
                cx=s.width / 2.0,
                cy=s.height / 2.0,
            ),
            camera="eye-in-hand",
            label=SequenceLabel(
                slip=s.slip_onset_frame is not None and s.slip_speed_px_per_frame > 0,
                onset_frame=s.slip_onset_frame,
                held_at_end=True,
            ),
            object=ObjectInfo(
                name="synthetic box",
                textured=s.object_textured,
                transparent=False,
                compliant=s.squeeze is not None,
            ),
            extra={"generator": "synthetic", "seed": s.seed},
        )
        super().__init__(info)
        self._assets: _Assets | None = None

    def frame_at(self, index: int) -> Frame:
        """Frame ``index``: :meth:`render`."""
        return self.render(index)

    def render(self, index: int) -> Frame:
        """Generate frame ``index`` (random access; same result every time).

        Parameters
        ----------
        index : int
            Frame number in ``[0, scene.frames)``.

        Returns
        -------
        Frame
            Colour ``(H, W, 3)`` uint8 RGB, depth ``(H, W)`` float32 metres with NaN holes,
            gripper readings and labels.
        """
        s = self.scene
        if not 0 <= index < s.frames:
            raise InputError(f"index: expected 0 <= index < {s.frames}, got {index}")
        if self._assets is None:
            self._assets = _prerender(s)
        assets = self._assets
        closure = closure_at(s, index)
        colour, depth = _draw_clutter(s, assets, index)
        _draw_table(s, assets, index, colour, depth)
        _draw_box(s, assets, index, colour, depth)
        _draw_occluder(s, assets, colour, depth)
        _draw_fingers(s, assets, closure, colour, depth)
        slot = index % _NOISE_BANK_FRAMES
        if assets.colour_noise is not None:
            colour = np.asarray(
                cv2.add(colour, assets.colour_noise[slot], dtype=cv2.CV_8U), dtype=np.uint8
            )
        if assets.depth_noise is not None:
            depth += assets.depth_noise[(slot + 4) % _NOISE_BANK_FRAMES]
        return Frame(
            colour=colour,
            depth=depth,
            stamp_s=index / s.fps,
            index=index,
            gripper=GripperState(left_closure=closure, right_closure=closure),
            labels={"slipping": int(_is_slipping(s, index)), "held": 1},
        )
