"""A synthetic optical tactile sensor whose marker motion is known exactly.

A camera inside a soft pillow watches a regular array of markers on its skin (S1 §2.1:
white pins, as on the TacTip; GelSight-style sensors carry black dots instead). A robot
holds a mannequin head on the pillow and

- rotates it about the pillow's y axis, ``rotation_amplitude_deg * sin(2 pi t / period)``
  (S1 §2.2 movement 1: about 12 degrees either side), which shifts the markers along the
  image x axis by ``px_per_deg`` pixels per degree;
- presses it into the pillow along z, a raised cosine from 0 to ``press_amplitude_m``
  and back (S1 §2.2 movement 2: 3 mm), which changes the mean image brightness by
  ``brightness_per_mm`` (a fraction of the brightness per millimetre of press) after the
  silicone's hysteresis, modelled as a pure delay of ``hysteresis_s`` (S1 §3: a lag of
  about 2 s).

Every marker is drawn from the exact subpixel distance to its centre, so the centre of
its intensity is its true position to a few thousandths of a pixel; the robot's
end-effector pose is given in the robot frame, as S1's ground truth is.

Conventions
-----------
- Image coordinates: ``x`` to the right (columns), ``y`` down (rows), pixel centres at
  integer coordinates (OpenCV's convention): pixel ``[row, col]`` is at ``(col, row)``.
- Image angles follow :mod:`gripsight.frames`: a positive angle turns ``+x`` towards
  ``+y``, i.e. **clockwise as the image is displayed** (the opposite sign of
  ``cv2.getRotationMatrix2D``).
- Frames (S1 Fig. 4 and Eq. 4): ``F_R`` the robot's base frame (``z`` up), ``F_P`` the
  pillow's frame, ``v_P = C @ v_R`` with :data:`PILLOW_FROM_ROBOT` ``C = [[0, 1, 0],
  [1, 0, 0], [0, 0, -1]]`` (its own inverse) and rotations ``R_P = C @ R_R @ C.T``. A
  rotation about robot ``x`` is the same rotation about pillow ``y``; pillow ``z`` points
  down into the pillow, so a press of ``d`` metres is pillow ``z = +d``, robot ``z = -d``.

References
----------
S1 §2.1-2.4 and §3: the MCP pillow with its pin array, the robot's two movements, 10 Hz
sampling of camera and robot, ground truth in ``F_R`` brought to ``F_P`` by Eq. 4, the
mean brightness against the press with about 2 s of lag.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from gripsight.errors import InputError
from gripsight.frames import Frame
from gripsight.sources.base import ObjectInfo, SourceInfo
from gripsight.synthetic.source import SceneSource

__all__ = [
    "MarkerPolarity",
    "PILLOW_FROM_ROBOT",
    "TactileScene",
    "SyntheticTactileSource",
    "pin_centres",
    "move_points",
    "rigid_affine",
    "render_pin_array",
    "head_rotation_deg",
    "press_depth_m",
    "scene_affine",
    "scene_marker_centres",
    "scene_brightness_gain",
    "robot_pose",
    "robot_trajectory",
    "render_tactile_frame",
    "TacTipScene",
    "TacTipSource",
    "tactip_motion",
    "tactip_video_steps",
    "tactip_pin_centres",
    "render_tactip_frame",
]

FloatArray = NDArray[np.float64]

#: ``"dark"``: markers darker than the skin (GelSight's black dots); ``"bright"``:
#: markers brighter than the skin (the TacTip's and S1's white pins).
MarkerPolarity = Literal["dark", "bright"]

#: S1 Eq. 4: ``Rot(x_R, 180 deg) @ Rot(z_R, -90 deg)``, robot frame to pillow frame
#: (``v_P = C @ v_R``). It is symmetric and its own inverse.
PILLOW_FROM_ROBOT: FloatArray = np.array(
    [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]], dtype=np.float64
)
PILLOW_FROM_ROBOT.flags.writeable = False

# Default colours by polarity (RGB): a grey-blue skin with black dots, a dark skin with
# white pins.
_DARK_BACKGROUND_RGB = (150, 160, 170)
_DARK_MARKER_RGB = (20, 20, 25)
_BRIGHT_BACKGROUND_RGB = (40, 42, 48)
_BRIGHT_MARKER_RGB = (230, 230, 225)
#: The smooth edge is drawn out to this many ``edge_px`` beyond the radius; the coverage
#: left beyond it is below 1e-5 (``0.5 * (1 - tanh(6))``).
_EDGE_EXTENT = 6.0
#: Brightness ramp of the synthetic scenes' skin: +-5 % from one side to the other.
_SCENE_BACKGROUND_GRADIENT = 0.1


def _check_size(size_px: tuple[int, int]) -> tuple[int, int]:
    if (
        not isinstance(size_px, tuple | list)
        or len(size_px) != 2
        or not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in size_px)
        or min(size_px) < 1
    ):
        raise InputError(f"size_px: expected (height, width) as positive integers, got {size_px}")
    return int(size_px[0]), int(size_px[1])


def _check_finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.number):
        raise InputError(f"{name}: expected a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise InputError(f"{name}: expected a finite number, got {value}")
    return float(value)


def _check_positive(name: str, value: float) -> float:
    number = _check_finite(name, value)
    if number <= 0:
        raise InputError(f"{name}: expected a positive number, got {value}")
    return number


def _check_rgb(name: str, rgb: tuple[int, int, int]) -> FloatArray:
    values = np.asarray(rgb, dtype=np.float64) if isinstance(rgb, tuple | list) else None
    if values is None or values.shape != (3,) or not np.all((values >= 0) & (values <= 255)):
        raise InputError(f"{name}: expected (r, g, b) in 0-255, got {rgb}")
    return values


def _check_points(name: str, points_xy: ArrayLike) -> FloatArray:
    points = np.asarray(points_xy, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise InputError(f"{name}: expected shape (N, 2) of x, y, got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise InputError(f"{name}: expected finite coordinates, got NaN or infinity")
    return points


# --------------------------------------------------------------------------------------
# Marker geometry


def pin_centres(
    *,
    size_px: tuple[int, int] = (240, 320),
    pitch_px: float = 24.0,
    margin_px: float = 12.0,
    hexagonal: bool = False,
) -> FloatArray:
    """Centres of a regular marker array over an image.

    Parameters
    ----------
    size_px : (int, int)
        Image ``(height, width)`` in pixels.
    pitch_px : float
        Distance between neighbouring markers in pixels.
    margin_px : float
        Smallest distance from a centre to the outermost pixel centres (``x = 0``,
        ``x = width - 1``, and likewise in y). Negative values extend the array beyond
        the image (so markers moving in keep it filled).
    hexagonal : bool
        Shift every other row by half a pitch and space the rows ``pitch * sqrt(3) / 2``
        apart (a hexagonal array, as on the TacTip); False: a square grid.

    Returns
    -------
    ndarray, shape (N, 2), float64
        ``x, y`` of each centre in pixels, row by row from the top, left to right; the
        array is centred in the image.

    Examples
    --------
    >>> pin_centres(size_px=(40, 60), pitch_px=20.0, margin_px=10.0).tolist()
    [[19.5, 19.5], [39.5, 19.5]]
    """
    height, width = _check_size(size_px)
    pitch = _check_positive("pitch_px", pitch_px)
    margin = _check_finite("margin_px", margin_px)
    row_pitch = pitch * math.sqrt(3.0) / 2.0 if hexagonal else pitch
    span_x = (width - 1) - 2.0 * margin
    span_y = (height - 1) - 2.0 * margin
    if span_x < 0 or span_y < 0:
        raise InputError(
            f"margin_px: expected at most half the image size less a pixel "
            f"({(min(height, width) - 1) / 2.0}), got {margin}"
        )
    columns = int(math.floor(span_x / pitch + 1e-9)) + 1
    rows = int(math.floor(span_y / row_pitch + 1e-9)) + 1
    # Odd rows of a hexagonal array sit half a pitch to the right; they keep every column
    # where that fits within the margins, else they lose their last.
    shifted = hexagonal and rows > 1
    odd_columns = columns
    extent_x = (columns - 1) * pitch
    if shifted:
        if extent_x + pitch / 2.0 <= span_x + 1e-9:
            extent_x += pitch / 2.0
        else:
            odd_columns = columns - 1
    x0 = margin + (span_x - extent_x) / 2.0
    y0 = margin + (span_y - (rows - 1) * row_pitch) / 2.0
    points: list[FloatArray] = []
    for r in range(rows):
        odd = shifted and r % 2 == 1
        count = odd_columns if odd else columns
        xs = x0 + (pitch / 2.0 if odd else 0.0) + pitch * np.arange(count, dtype=np.float64)
        points.append(np.column_stack([xs, np.full(count, y0 + r * row_pitch)]))
    return np.concatenate(points, axis=0)


def move_points(points_xy: ArrayLike, affine_2x3: ArrayLike) -> FloatArray:
    """Apply a 2 x 3 affine transform in pixels to points.

    Parameters
    ----------
    points_xy : array_like, shape (N, 2)
        ``x, y`` in pixels.
    affine_2x3 : array_like, shape (2, 3)
        ``[A | t]``: each point ``p`` goes to ``A @ p + t`` (OpenCV's ``warpAffine``
        matrix layout).

    Returns
    -------
    ndarray, shape (N, 2), float64
        The moved points (a new array).

    Examples
    --------
    >>> move_points([[1.0, 2.0]], [[1.0, 0.0, 0.5], [0.0, 1.0, -1.0]]).tolist()
    [[1.5, 1.0]]
    """
    points = _check_points("points_xy", points_xy)
    affine = np.asarray(affine_2x3, dtype=np.float64)
    if affine.shape != (2, 3):
        raise InputError(f"affine_2x3: expected shape (2, 3), got {affine.shape}")
    if not np.all(np.isfinite(affine)):
        raise InputError("affine_2x3: expected finite values, got NaN or infinity")
    moved: FloatArray = points @ affine[:, :2].T + affine[:, 2]
    return moved


def rigid_affine(
    *,
    dx_px: float = 0.0,
    dy_px: float = 0.0,
    angle_deg: float = 0.0,
    centre_xy: tuple[float, float] = (0.0, 0.0),
) -> FloatArray:
    """A rotation about a centre followed by a translation, as a 2 x 3 affine.

    ``p -> R(angle) @ (p - centre) + centre + (dx, dy)`` with
    ``R = [[cos, -sin], [sin, cos]]`` in image coordinates (``y`` down): a positive
    angle turns ``+x`` towards ``+y``, **clockwise as the image is displayed**, as image
    angles are everywhere in gripsight. It equals ``cv2.getRotationMatrix2D(centre,
    -angle_deg, 1.0)`` plus the translation.

    Parameters
    ----------
    dx_px, dy_px : float
        Translation in pixels, applied after the rotation.
    angle_deg : float
        Rotation in degrees, positive clockwise on the displayed image.
    centre_xy : (float, float)
        ``x, y`` of the fixed point of the rotation, pixels.

    Returns
    -------
    ndarray, shape (2, 3), float64

    Examples
    --------
    >>> np.round(move_points([[1.0, 0.0]], rigid_affine(angle_deg=90.0)), 12).tolist()
    [[0.0, 1.0]]
    """
    dx = _check_finite("dx_px", dx_px)
    dy = _check_finite("dy_px", dy_px)
    angle = math.radians(_check_finite("angle_deg", angle_deg))
    if not isinstance(centre_xy, tuple | list) or len(centre_xy) != 2:
        raise InputError(f"centre_xy: expected (x, y), got {centre_xy}")
    cx = _check_finite("centre_xy[0]", centre_xy[0])
    cy = _check_finite("centre_xy[1]", centre_xy[1])
    c, s = math.cos(angle), math.sin(angle)
    rotation = np.array([[c, -s], [s, c]], dtype=np.float64)
    centre = np.array([cx, cy], dtype=np.float64)
    offset = centre - rotation @ centre + np.array([dx, dy], dtype=np.float64)
    return np.column_stack([rotation, offset])


# --------------------------------------------------------------------------------------
# Rendering


def _coverage_image(
    centres: FloatArray, height: int, width: int, radius_px: float, edge_px: float
) -> NDArray[np.float32]:
    """How much of each pixel the markers cover, 0-1 (the largest where they overlap)."""
    coverage = np.zeros((height, width), dtype=np.float32)
    half = int(math.ceil(radius_px + _EDGE_EXTENT * edge_px)) + 1
    # Only markers whose patch reaches into the image.
    inside = (
        (centres[:, 0] > -half)
        & (centres[:, 0] < width - 1 + half)
        & (centres[:, 1] > -half)
        & (centres[:, 1] < height - 1 + half)
    )
    near = centres[inside]
    if near.shape[0] == 0:
        return coverage
    offsets = np.arange(-half, half + 1, dtype=np.float64)
    base = np.rint(near).astype(np.int64)  # (M, 2): each patch's centre pixel
    fraction = near - base  # in [-0.5, 0.5]
    dx = (offsets[None, :] - fraction[:, 0, None])[:, None, :]  # (M, 1, P)
    dy = (offsets[None, :] - fraction[:, 1, None])[:, :, None]  # (M, P, 1)
    distance = np.sqrt(dx * dx + dy * dy).astype(np.float32)
    patches = np.float32(0.5) * (
        np.float32(1.0) - np.tanh((distance - np.float32(radius_px)) / np.float32(edge_px))
    )
    # Paste each patch, clipped by the image borders.
    for (col, row), patch in zip(base.tolist(), patches, strict=True):
        x0, y0 = col - half, row - half
        cx0, cy0 = max(x0, 0), max(y0, 0)
        cx1, cy1 = min(x0 + patch.shape[1], width), min(y0 + patch.shape[0], height)
        if cx1 <= cx0 or cy1 <= cy0:
            continue
        target = coverage[cy0:cy1, cx0:cx1]
        np.maximum(target, patch[cy0 - y0 : cy1 - y0, cx0 - x0 : cx1 - x0], out=target)
    return coverage


def render_pin_array(
    centres_xy: ArrayLike,
    *,
    size_px: tuple[int, int] = (240, 320),
    radius_px: float = 4.0,
    edge_px: float = 0.8,
    marker: MarkerPolarity = "dark",
    background_rgb: tuple[int, int, int] | None = None,
    marker_rgb: tuple[int, int, int] | None = None,
    background_gradient: float = 0.1,
    brightness_gain: float = 1.0,
    noise_std: float = 0.0,
    seed: int = 0,
) -> NDArray[np.uint8]:
    """Draw an array of round markers on a smooth skin.

    Each marker covers a pixel at distance ``d`` from its centre by
    ``0.5 * (1 - tanh((d - radius_px) / edge_px))``, computed from the exact subpixel
    centre, so the marker is radially symmetric about it and the intensity centroid of
    the marker sits on its centre (to a few thousandths of a pixel before noise).
    Markers partly or wholly outside the image are clipped by it.

    Parameters
    ----------
    centres_xy : array_like, shape (N, 2)
        Marker centres ``x, y`` in pixels (pixel centres at integers); any finite values,
        also outside the image. N may be 0.
    size_px : (int, int)
        Image ``(height, width)`` in pixels.
    radius_px : float
        Marker radius in pixels (where the coverage is one half).
    edge_px : float
        Width of the marker's soft edge in pixels.
    marker : {"dark", "bright"}
        Markers darker than the skin (GelSight's black dots) or brighter (the TacTip's
        and S1's white pins).
    background_rgb, marker_rgb : (int, int, int) or None
        Colours of the skin and the markers; None: a grey-blue skin with near-black dots
        for ``"dark"``, a dark skin with near-white pins for ``"bright"``. The markers'
        grey level must lie on the side of the skin's that ``marker`` names.
    background_gradient : float
        The skin's brightness ramps linearly across the image by this fraction in all
        (from ``1 - g/2`` at the top left to ``1 + g/2`` at the bottom right); 0 is flat.
    brightness_gain : float
        The whole image (skin and markers) is multiplied by this before noise.
    noise_std : float
        Standard deviation of Gaussian noise added to each channel, grey levels.
    seed : int
        Seed of the noise (``np.random.default_rng(seed)``).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        The image in RGB order.

    Examples
    --------
    >>> image = render_pin_array([[10.0, 10.0]], size_px=(21, 21), background_gradient=0.0)
    >>> int(image[10, 10, 0]) < int(image[0, 0, 0])
    True
    """
    centres = _check_points("centres_xy", centres_xy)
    height, width = _check_size(size_px)
    radius = _check_positive("radius_px", radius_px)
    edge = _check_positive("edge_px", edge_px)
    if marker not in ("dark", "bright"):
        raise InputError(f"marker: expected 'dark' or 'bright', got {marker!r}")
    dark = marker == "dark"
    default_skin, default_ink = (
        (_DARK_BACKGROUND_RGB, _DARK_MARKER_RGB)
        if dark
        else (_BRIGHT_BACKGROUND_RGB, _BRIGHT_MARKER_RGB)
    )
    skin = _check_rgb("background_rgb", default_skin if background_rgb is None else background_rgb)
    ink = _check_rgb("marker_rgb", default_ink if marker_rgb is None else marker_rgb)
    skin_grey, ink_grey = float(skin.mean()), float(ink.mean())
    if (dark and ink_grey >= skin_grey) or (not dark and ink_grey <= skin_grey):
        side = "darker" if dark else "brighter"
        raise InputError(
            f"marker_rgb: expected {side} than background_rgb {tuple(int(v) for v in skin)} "
            f"for marker={marker!r}, got {tuple(int(v) for v in ink)}"
        )
    gradient = _check_finite("background_gradient", background_gradient)
    if not 0.0 <= gradient < 2.0:
        raise InputError(f"background_gradient: expected in [0, 2), got {background_gradient}")
    gain = _check_finite("brightness_gain", brightness_gain)
    if gain < 0:
        raise InputError(f"brightness_gain: expected >= 0, got {brightness_gain}")
    noise = _check_finite("noise_std", noise_std)
    if noise < 0:
        raise InputError(f"noise_std: expected >= 0, got {noise_std}")

    coverage = _coverage_image(centres, height, width, radius, edge)[..., None]
    ramp_x = (np.arange(width, dtype=np.float32) + 0.5) / width - 0.5
    ramp_y = (np.arange(height, dtype=np.float32) + 0.5) / height - 0.5
    shade = 1.0 + np.float32(gradient / 2.0) * (ramp_x[None, :] + ramp_y[:, None])
    # The gain scales skin and markers alike (folded into the colours).
    background = shade[..., None] * (gain * skin).astype(np.float32)[None, None, :]
    image = background + coverage * ((gain * ink).astype(np.float32)[None, None, :] - background)
    if noise > 0:
        rng = np.random.default_rng(seed)
        image += rng.standard_normal(image.shape, dtype=np.float32) * np.float32(noise)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------------------
# A moving scene


@dataclass(frozen=True)
class TactileScene:
    """Everything that defines a synthetic tactile sequence (S1's two movements).

    Both movements run at once; set an amplitude to 0 for one movement alone, as S1
    recorded them. Frame ``i`` is stamped ``t = i / fps``; before ``t = 0`` the head is
    at rest (no rotation, no press).

    Parameters
    ----------
    frames : int
        Number of frames (S1 §3: 30 s videos at 10 Hz, 300 frames).
    fps : float
        Frame rate (S1 §2.2: 10 Hz).
    size_px : (int, int)
        Image ``(height, width)`` in pixels.
    pitch_px, margin_px : float
        Marker array at rest, see :func:`pin_centres`.
    hexagonal : bool
        Hexagonal marker array instead of a square grid.
    radius_px, edge_px : float
        Marker radius and soft-edge width, pixels.
    marker : {"dark", "bright"}
        Marker polarity; S1's pins are white (``"bright"``).
    rotation_amplitude_deg : float
        Head rotation about the pillow's y axis, ``A sin(2 pi t / rotation_period_s)``
        (S1 §2.2 movement 1: about 12 degrees either side).
    rotation_period_s : float
        Period of the rotation, seconds.
    press_amplitude_m : float
        Deepest press into the pillow; the press is ``A (1 - cos(2 pi t / period)) / 2``
        (S1 §2.2 movement 2: 3 mm).
    press_period_s : float
        Period of the press, seconds.
    px_per_deg : float
        Marker shift along image x per degree of head rotation, pixels.
    twist_per_deg : float
        In-image rotation of the marker array about the image centre per degree of head
        rotation (degrees per degree, positive clockwise on the displayed image); 0 for
        a pure shift.
    brightness_per_mm : float
        Change of the image's brightness gain per millimetre of press (0.05: 5 % brighter
        per mm); negative to darken.
    hysteresis_s : float
        The brightness follows the press this many seconds late, a pure delay standing
        for the silicone's hysteresis (S1 §3: a lag of about 2 s).
    noise_std : float
        Gaussian image noise, grey levels.
    seed : int
        Seed of the noise; frame ``i`` draws from ``SeedSequence([seed, i])``.
    """

    frames: int = 300
    fps: float = 10.0
    size_px: tuple[int, int] = (240, 320)
    pitch_px: float = 24.0
    margin_px: float = 12.0
    hexagonal: bool = False
    radius_px: float = 4.0
    edge_px: float = 0.8
    marker: MarkerPolarity = "bright"
    rotation_amplitude_deg: float = 12.0
    rotation_period_s: float = 10.0
    press_amplitude_m: float = 0.003
    press_period_s: float = 15.0
    px_per_deg: float = 1.5
    twist_per_deg: float = 0.0
    brightness_per_mm: float = 0.05
    hysteresis_s: float = 2.0
    noise_std: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.frames, bool) or not isinstance(self.frames, int) or self.frames < 1:
            raise InputError(f"scene: expected frames >= 1, got {self.frames}")
        # Stored as a tuple of ints, so the scene stays hashable.
        object.__setattr__(self, "size_px", _check_size(self.size_px))
        for name in (
            "fps",
            "pitch_px",
            "radius_px",
            "edge_px",
            "rotation_period_s",
            "press_period_s",
        ):
            _check_positive(f"scene: {name}", getattr(self, name))
        for name in ("margin_px", "px_per_deg", "twist_per_deg", "brightness_per_mm"):
            _check_finite(f"scene: {name}", getattr(self, name))
        for name in ("press_amplitude_m", "hysteresis_s", "noise_std"):
            if _check_finite(f"scene: {name}", getattr(self, name)) < 0:
                raise InputError(f"scene: expected {name} >= 0, got {getattr(self, name)}")
        amplitude = _check_finite("scene: rotation_amplitude_deg", self.rotation_amplitude_deg)
        if not 0.0 <= amplitude < 90.0:
            raise InputError(f"scene: expected rotation_amplitude_deg in [0, 90), got {amplitude}")
        if self.marker not in ("dark", "bright"):
            raise InputError(f"scene: expected marker 'dark' or 'bright', got {self.marker!r}")
        lowest_gain = 1.0 + min(0.0, self.brightness_per_mm * self.press_amplitude_m * 1e3)
        if lowest_gain <= 0:
            raise InputError(
                "scene: expected brightness_per_mm * press_amplitude_m (in mm) > -1 so the "
                f"brightness stays positive, got {self.brightness_per_mm} per mm over "
                f"{self.press_amplitude_m * 1e3} mm"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"scene: expected seed a non-negative integer, got {self.seed}")
        pin_centres(
            size_px=self.size_px,
            pitch_px=self.pitch_px,
            margin_px=self.margin_px,
            hexagonal=self.hexagonal,
        )

    @property
    def duration_s(self) -> float:
        """Length of the sequence, ``frames / fps`` seconds."""
        return self.frames / self.fps


@functools.lru_cache(maxsize=8)
def _rest_centres(scene: TactileScene) -> FloatArray:
    centres = pin_centres(
        size_px=scene.size_px,
        pitch_px=scene.pitch_px,
        margin_px=scene.margin_px,
        hexagonal=scene.hexagonal,
    )
    centres.flags.writeable = False
    return centres


def _check_index(scene: TactileScene, index: int) -> int:
    if isinstance(index, bool) or not isinstance(index, int | np.integer):
        raise InputError(f"index: expected an integer frame number, got {type(index).__name__}")
    if not 0 <= index < scene.frames:
        raise InputError(f"index: expected 0 <= index < {scene.frames}, got {index}")
    return int(index)


def _rotation_deg(scene: TactileScene, stamps_s: FloatArray) -> FloatArray:
    phase = 2.0 * np.pi * stamps_s / scene.rotation_period_s
    angle: FloatArray = np.where(stamps_s > 0, scene.rotation_amplitude_deg * np.sin(phase), 0.0)
    return angle


def _press_m(scene: TactileScene, stamps_s: FloatArray) -> FloatArray:
    phase = 2.0 * np.pi * stamps_s / scene.press_period_s
    press: FloatArray = np.where(
        stamps_s > 0, 0.5 * scene.press_amplitude_m * (1.0 - np.cos(phase)), 0.0
    )
    return press


def head_rotation_deg(scene: TactileScene, stamp_s: float) -> float:
    """The head's rotation about the pillow's y axis at ``stamp_s``, degrees.

    ``rotation_amplitude_deg * sin(2 pi t / rotation_period_s)`` for ``t > 0``, else 0.
    """
    stamp = _check_finite("stamp_s", stamp_s)
    return float(_rotation_deg(scene, np.array([stamp]))[0])


def press_depth_m(scene: TactileScene, stamp_s: float) -> float:
    """How deep the head presses into the pillow at ``stamp_s``, metres (pillow ``+z``).

    ``press_amplitude_m * (1 - cos(2 pi t / press_period_s)) / 2`` for ``t > 0``, else 0.
    """
    stamp = _check_finite("stamp_s", stamp_s)
    return float(_press_m(scene, np.array([stamp]))[0])


def scene_affine(scene: TactileScene, index: int) -> FloatArray:
    """How the markers have moved from rest at frame ``index``, a 2 x 3 affine in pixels.

    A shift along image x of ``px_per_deg * angle`` and an in-image rotation of
    ``twist_per_deg * angle`` about the image centre ``((W - 1) / 2, (H - 1) / 2)``,
    where ``angle`` is :func:`head_rotation_deg` at ``index / fps``.

    Returns
    -------
    ndarray, shape (2, 3), float64
        See :func:`rigid_affine`; apply with :func:`move_points`.
    """
    i = _check_index(scene, index)
    angle = head_rotation_deg(scene, i / scene.fps)
    height, width = scene.size_px
    return rigid_affine(
        dx_px=scene.px_per_deg * angle,
        angle_deg=scene.twist_per_deg * angle,
        centre_xy=((width - 1) / 2.0, (height - 1) / 2.0),
    )


def scene_marker_centres(scene: TactileScene, index: int) -> FloatArray:
    """True marker centres at frame ``index``, ``(N, 2)`` float64 ``x, y`` in pixels.

    Row ``k`` is the same marker in every frame; some may lie outside the image.
    """
    return move_points(_rest_centres(scene), scene_affine(scene, index))


def scene_brightness_gain(scene: TactileScene, index: int) -> float:
    """The image's brightness gain at frame ``index``.

    ``1 + brightness_per_mm * press_mm(t - hysteresis_s)`` with ``t = index / fps``: the
    press seen through a pure delay (S1 §3: the mean brightness lags the press by about
    2 s).
    """
    i = _check_index(scene, index)
    lagged_m = press_depth_m(scene, i / scene.fps - scene.hysteresis_s)
    return 1.0 + scene.brightness_per_mm * lagged_m * 1e3


def _robot_poses(scene: TactileScene, stamps_s: FloatArray) -> tuple[FloatArray, FloatArray]:
    angle_rad = np.radians(_rotation_deg(scene, stamps_s))
    press = _press_m(scene, stamps_s)
    # Pillow frame: rotation about y, translation +z into the pillow. In the robot frame
    # (C is its own inverse): rotation about x by the same angle, translation -z.
    positions_p = np.column_stack([np.zeros_like(press), np.zeros_like(press), press])
    positions_r: FloatArray = positions_p @ PILLOW_FROM_ROBOT  # rows: C.T @ p = C @ p
    rotvec_r = np.column_stack([angle_rad, np.zeros_like(angle_rad), np.zeros_like(angle_rad)])
    quaternions: FloatArray = np.asarray(Rotation.from_rotvec(rotvec_r).as_quat(), np.float64)
    return positions_r, quaternions


def robot_pose(scene: TactileScene, stamp_s: float) -> tuple[FloatArray, FloatArray]:
    """The robot's end-effector pose at ``stamp_s`` in the robot frame ``F_R``.

    The end effector's displacement from its neutral pose: a rotation about robot ``x``
    by :func:`head_rotation_deg` and a translation of ``-press`` along robot ``z``, so
    that through ``C`` (:data:`PILLOW_FROM_ROBOT`) the pillow-frame rotation
    ``C @ R @ C.T`` is about pillow ``y`` by the head's angle and the pillow-frame
    position ``C @ p`` is ``(0, 0, press)``. The rotation is about the end effector's own
    origin, so it does not move the position.

    Parameters
    ----------
    scene : TactileScene
    stamp_s : float
        Time in seconds from the first frame.

    Returns
    -------
    position_m : ndarray, shape (3,), float64
        Position in ``F_R``, metres.
    quaternion_xyzw : ndarray, shape (4,), float64
        Orientation in ``F_R``, unit quaternion, scalar last (scipy's order), ``w > 0``.

    Examples
    --------
    >>> position, quaternion = robot_pose(TactileScene(), 0.0)
    >>> position.tolist(), quaternion.tolist()
    ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    """
    stamp = _check_finite("stamp_s", stamp_s)
    positions, quaternions = _robot_poses(scene, np.array([stamp], dtype=np.float64))
    return positions[0], quaternions[0]


def robot_trajectory(
    scene: TactileScene, rate_hz: float = 10.0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The robot's end-effector poses sampled over the scene (S1 §2.2.2: 10 Hz).

    Parameters
    ----------
    scene : TactileScene
    rate_hz : float
        Sampling rate; samples at ``k / rate_hz`` for every ``k >= 0`` before
        ``scene.duration_s`` (at least one).

    Returns
    -------
    stamps_s : ndarray, shape (N,), float64
    positions_m : ndarray, shape (N, 3), float64
        In ``F_R``, see :func:`robot_pose`.
    quaternions_xyzw : ndarray, shape (N, 4), float64
        In ``F_R``, scalar last.
    """
    rate = _check_positive("rate_hz", rate_hz)
    count = max(1, math.ceil(scene.duration_s * rate - 1e-9))
    stamps = np.arange(count, dtype=np.float64) / rate
    positions, quaternions = _robot_poses(scene, stamps)
    return stamps, positions, quaternions


def render_tactile_frame(scene: TactileScene, index: int) -> NDArray[np.uint8]:
    """Render frame ``index`` of ``scene``: ``(H, W, 3)`` uint8 RGB.

    The markers sit at :func:`scene_marker_centres`, the whole image is scaled by
    :func:`scene_brightness_gain`; the same scene and index give the same image.

    Examples
    --------
    >>> render_tactile_frame(TactileScene(frames=2), 1).shape
    (240, 320, 3)
    """
    i = _check_index(scene, index)
    noise_seed = int(np.random.SeedSequence([scene.seed, i]).generate_state(1)[0])
    return render_pin_array(
        scene_marker_centres(scene, i),
        size_px=scene.size_px,
        radius_px=scene.radius_px,
        edge_px=scene.edge_px,
        marker=scene.marker,
        background_gradient=_SCENE_BACKGROUND_GRADIENT,
        brightness_gain=scene_brightness_gain(scene, i),
        noise_std=scene.noise_std,
        seed=noise_seed,
    )


class SyntheticTactileSource(SceneSource):
    """A generated tactile-sensor sequence with known marker motion, as a source.

    Frames carry colour only (``depth=None``), ``stamp_s = index / fps``.

    Parameters
    ----------
    scene : TactileScene, optional
        What to generate; the default :class:`TactileScene` when omitted.

    Examples
    --------
    >>> source = SyntheticTactileSource(TactileScene(frames=3))
    >>> [frame.stamp_s for frame in source]
    [0.0, 0.1, 0.2]
    """

    def __init__(self, scene: TactileScene | None = None) -> None:
        if scene is not None and not isinstance(scene, TactileScene):
            raise InputError(f"scene: expected TactileScene, got {type(scene).__name__}")
        self.scene = scene if scene is not None else TactileScene()
        s = self.scene
        height, width = s.size_px
        info = SourceInfo(
            path=None,
            fps=s.fps,
            frames=s.frames,
            width=width,
            height=height,
            has_depth=False,
            camera="eye-in-hand",
            object=ObjectInfo(
                name="synthetic mannequin head",
                textured=False,
                transparent=False,
                compliant=False,
            ),
            extra={"generator": "synthetic-tactile", "seed": s.seed, "marker": s.marker},
        )
        super().__init__(info)

    def frame_at(self, index: int) -> Frame:
        """Frame ``index``: :meth:`frame`."""
        return self.frame(index)

    def frame(self, index: int) -> Frame:
        """Frame ``index`` (see :func:`render_tactile_frame`)."""
        return Frame(
            colour=render_tactile_frame(self.scene, index),
            depth=None,
            stamp_s=index / self.scene.fps,
            index=index,
        )


# --------------------------------------------------------------------------------------
# TacTip-like presses and videos: a hexagonal pin array in a circular window


@dataclass(frozen=True)
class TacTipScene:
    """A TacTip-like sensor: bright pins on a dark skin, seen through a circular window.

    Several hundred pins sit on a hexagonal array of ``pitch_px``; the camera sees them
    through a circular window of ``window_radius_px`` (black outside), blurred, with the
    light falling off towards the rim and Gaussian noise. Frame ``i`` shows the array
    moved by a known similarity about the window centre: a shear translation
    ``(dx, dy)``, a small rotation and a dilation (a deeper press spreads the pins).

    ``mode="presses"``: every frame is an independent press with its own random shear
    (uniform in a disc of ``max_shear_fraction * pitch_px``), rotation and dilation;
    frame 0, the reference, has none. ``mode="video"``: the shear follows two slow
    sinusoids of that amplitude and the rotation and dilation drift smoothly; with
    ``skip_probability > 0`` frames of the underlying video are dropped at random, so
    that consecutive frames lie several steps apart.

    Parameters
    ----------
    frames : int
        Frames written.
    pitch_px : float
        Distance between neighbouring pins, pixels.
    pins : int
        About how many pins the window shows at rest; fixes the window radius.
    pin_radius_fraction : float
        Pin radius as a fraction of the pitch.
    blur_px : float
        Standard deviation of the Gaussian blur, pixels (the optics).
    falloff : float
        The light at the rim is ``1 - falloff`` of that at the centre (quadratic).
    noise_std : float
        Gaussian noise, grey levels.
    pin_grey, skin_grey : float
        Grey levels of a pin and of the skin at the window centre.
    max_shear_fraction : float
        Largest shear as a fraction of the pitch (0.5: half the pitch).
    max_rotation_deg : float
        Largest rotation of the array about the window centre, degrees.
    max_dilation : float
        Largest dilation (0.03: the array 3 % larger).
    mode : {"presses", "video"}
    skip_probability : float
        Video only: the chance that each underlying frame is left out.
    video_period_frames : float
        Video only: period of the shear's x sinusoid in underlying frames (y: 1.37 times
        it).
    seed : int
        Seeds the motions and the noise.
    """

    frames: int = 60
    pitch_px: float = 12.0
    pins: int = 331
    pin_radius_fraction: float = 0.28
    blur_px: float = 0.8
    falloff: float = 0.4
    noise_std: float = 3.0
    pin_grey: float = 210.0
    skin_grey: float = 35.0
    max_shear_fraction: float = 0.45
    max_rotation_deg: float = 1.0
    max_dilation: float = 0.02
    mode: Literal["presses", "video"] = "presses"
    skip_probability: float = 0.0
    video_period_frames: float = 80.0
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.frames, bool) or not isinstance(self.frames, int) or self.frames < 1:
            raise InputError(f"tactip scene: expected frames >= 1, got {self.frames}")
        if isinstance(self.pins, bool) or not isinstance(self.pins, int) or self.pins < 7:
            raise InputError(f"tactip scene: expected pins >= 7, got {self.pins}")
        for name in ("pitch_px", "pin_radius_fraction", "video_period_frames"):
            _check_positive(f"tactip scene: {name}", getattr(self, name))
        for name in (
            "blur_px",
            "noise_std",
            "max_shear_fraction",
            "max_rotation_deg",
            "max_dilation",
        ):
            if _check_finite(f"tactip scene: {name}", getattr(self, name)) < 0:
                raise InputError(f"tactip scene: expected {name} >= 0, got {getattr(self, name)}")
        if not 0.0 <= _check_finite("tactip scene: falloff", self.falloff) < 1.0:
            raise InputError(f"tactip scene: expected falloff in [0, 1), got {self.falloff}")
        if not 0.0 <= _check_finite("tactip scene: skip_probability", self.skip_probability) < 1:
            raise InputError(
                f"tactip scene: expected skip_probability in [0, 1), got {self.skip_probability}"
            )
        if not 0 <= self.skin_grey < self.pin_grey <= 255:
            raise InputError(
                "tactip scene: expected 0 <= skin_grey < pin_grey <= 255, "
                f"got {self.skin_grey} and {self.pin_grey}"
            )
        if self.mode not in ("presses", "video"):
            raise InputError(f"tactip scene: expected mode 'presses' or 'video', got {self.mode!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"tactip scene: expected seed a non-negative integer, got {self.seed}")

    @property
    def window_radius_px(self) -> float:
        """Radius of the circular window: ``pins`` hexagonal cells fill its area."""
        cell = self.pitch_px**2 * math.sqrt(3.0) / 2.0
        return math.sqrt(self.pins * cell / math.pi)

    @property
    def size_px(self) -> tuple[int, int]:
        """Image ``(height, width)``: the window and a margin of two pitches."""
        side = int(math.ceil(2.0 * (self.window_radius_px + 2.0 * self.pitch_px)))
        return side, side

    @property
    def centre_xy(self) -> tuple[float, float]:
        """The window centre, pixels."""
        height, width = self.size_px
        return (width - 1) / 2.0, (height - 1) / 2.0


def tactip_motion(scene: TacTipScene) -> FloatArray:
    """The known motion of every frame: ``(frames, 4)`` of ``dx_px, dy_px, angle_deg, scale``.

    The array moves by ``p -> c + scale * R(angle) @ (p - c) + (dx, dy)`` about the window
    centre ``c``, so ``(dx, dy)`` is the shear at the centre and the median displacement
    of the pins over the (symmetric) window. Row 0 is the reference: no motion.
    """
    rng = np.random.default_rng(np.random.SeedSequence([scene.seed, 7]))
    n = scene.frames
    amplitude = scene.max_shear_fraction * scene.pitch_px
    out = np.zeros((n, 4), dtype=np.float64)
    out[:, 3] = 1.0
    if n == 1:
        return out
    if scene.mode == "presses":
        radius = amplitude * np.sqrt(rng.random(n - 1))
        theta = rng.random(n - 1) * 2.0 * np.pi
        out[1:, 0] = radius * np.cos(theta)
        out[1:, 1] = radius * np.sin(theta)
        out[1:, 2] = rng.uniform(-scene.max_rotation_deg, scene.max_rotation_deg, n - 1)
        out[1:, 3] = 1.0 + rng.uniform(0.0, scene.max_dilation, n - 1)
        return out
    # A video, starting at rest (the reference): steps of the underlying clip.
    t = tactip_video_steps(scene).astype(np.float64)
    period = scene.video_period_frames
    out[:, 0] = amplitude * np.sin(2.0 * np.pi * t / period)
    out[:, 1] = amplitude * np.sin(2.0 * np.pi * t / (1.37 * period))
    out[:, 2] = scene.max_rotation_deg * np.sin(2.0 * np.pi * t / (1.9 * period))
    out[:, 3] = 1.0 + scene.max_dilation * 0.5 * (1.0 - np.cos(2.0 * np.pi * t / (2.3 * period)))
    return out


def tactip_video_steps(scene: TacTipScene) -> NDArray[np.int64]:
    """Video mode: the underlying frame each written frame shows (gaps where skipped)."""
    rng = np.random.default_rng(np.random.SeedSequence([scene.seed, 7]))
    steps = [0]
    while len(steps) < scene.frames:
        step = steps[-1] + 1
        while rng.random() < scene.skip_probability:
            step += 1
        steps.append(step)
    return np.asarray(steps, dtype=np.int64)


@functools.lru_cache(maxsize=8)
def _tactip_rest(scene: TacTipScene) -> FloatArray:
    """Pins at rest: a hexagonal array centred on the window, reaching past its rim."""
    cx, cy = scene.centre_xy
    reach = scene.window_radius_px + 2.0 * scene.pitch_px
    p = scene.pitch_px
    row = p * math.sqrt(3.0) / 2.0
    rows = int(math.ceil(reach / row))
    cols = int(math.ceil(reach / p)) + 1
    points = []
    for r in range(-rows, rows + 1):
        shift = 0.5 * p if r % 2 else 0.0
        xs = np.arange(-cols, cols + 1, dtype=np.float64) * p + shift
        ys = np.full(xs.shape, r * row)
        points.append(np.column_stack([xs, ys]))
    grid = np.concatenate(points)
    kept: FloatArray = np.asarray(grid[np.hypot(grid[:, 0], grid[:, 1]) <= reach] + [cx, cy])
    kept.flags.writeable = False
    return kept


def tactip_pin_centres(scene: TacTipScene, index: int) -> FloatArray:
    """True pin centres of frame ``index`` (row ``k`` the same pin in every frame)."""
    motion = tactip_motion(scene)
    if isinstance(index, bool) or not isinstance(index, int | np.integer):
        raise InputError(f"index: expected an integer frame number, got {type(index).__name__}")
    if not 0 <= index < scene.frames:
        raise InputError(f"index: expected 0 <= index < {scene.frames}, got {index}")
    dx, dy, angle, scale = motion[int(index)]
    a = math.radians(angle)
    c, s = math.cos(a), math.sin(a)
    centre = np.array(scene.centre_xy)
    linear = scale * np.array([[c, -s], [s, c]])
    moved: FloatArray = (_tactip_rest(scene) - centre) @ linear.T + centre + np.array([dx, dy])
    return moved


def render_tactip_frame(scene: TacTipScene, index: int) -> NDArray[np.uint8]:
    """Frame ``index`` of ``scene``: ``(H, W, 3)`` uint8, the same grey in each channel."""
    import cv2

    height, width = scene.size_px
    centres = tactip_pin_centres(scene, index)
    radius = scene.pin_radius_fraction * scene.pitch_px
    coverage = _coverage_image(centres, height, width, radius, max(0.3, 0.1 * radius))
    if scene.blur_px > 0:
        coverage = np.asarray(cv2.GaussianBlur(coverage, (0, 0), scene.blur_px), np.float32)
    cx, cy = scene.centre_xy
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
    r = np.hypot(xs - cx, ys - cy) / np.float32(scene.window_radius_px)
    light = 1.0 - np.float32(scene.falloff) * np.minimum(r, 1.0) ** 2
    # A soft-edged window: black beyond the rim.
    window = 0.5 * (1.0 - np.tanh((r - 1.0) * np.float32(scene.window_radius_px) / 1.5))
    grey = (scene.skin_grey + coverage * (scene.pin_grey - scene.skin_grey)) * light * window
    rng = np.random.default_rng(np.random.SeedSequence([scene.seed, 11, int(index)]))
    if scene.noise_std > 0:
        grey = grey + rng.standard_normal(grey.shape, dtype=np.float32) * np.float32(
            scene.noise_std
        )
    out = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
    return np.repeat(out[..., None], 3, axis=2)


class TacTipSource(SceneSource):
    """TacTip-like presses or a video with known shear, as a source (see :class:`TacTipScene`).

    Frames carry colour only; ``stamp_s`` is the underlying frame's time at 25 fps (in a
    video with skipped frames, the gaps show in the stamps). ``motion`` holds the truth:
    ``(frames, 4)`` of ``dx_px, dy_px, angle_deg, scale``.
    """

    fps = 25.0

    def __init__(self, scene: TacTipScene | None = None) -> None:
        if scene is not None and not isinstance(scene, TacTipScene):
            raise InputError(f"scene: expected TacTipScene, got {type(scene).__name__}")
        self.scene = scene if scene is not None else TacTipScene()
        height, width = self.scene.size_px
        self.motion = tactip_motion(self.scene)
        self.steps = (
            tactip_video_steps(self.scene)
            if self.scene.mode == "video"
            else np.arange(self.scene.frames, dtype=np.int64)
        )
        info = SourceInfo(
            path=None,
            fps=self.fps,
            frames=self.scene.frames,
            width=width,
            height=height,
            has_depth=False,
            camera="eye-in-hand",
            object=ObjectInfo(
                name="synthetic tactip press",
                textured=False,
                transparent=False,
                compliant=True,
            ),
            extra={"generator": "synthetic-tactip", "seed": self.scene.seed},
        )
        super().__init__(info)

    def frame_at(self, index: int) -> Frame:
        """Frame ``index``: :meth:`frame`."""
        return self.frame(index)

    def frame(self, index: int) -> Frame:
        """Frame ``index`` (see :func:`render_tactip_frame`)."""
        return Frame(
            colour=render_tactip_frame(self.scene, index),
            depth=None,
            stamp_s=float(self.steps[index]) / self.fps,
            index=index,
        )
