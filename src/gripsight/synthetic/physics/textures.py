"""Generated textures for simulated objects, tables and rooms, as uint8 RGB images.

Object textures (:func:`make_texture`) are busy at the scale of a few pixels, so that
optical flow and corner trackers find structure everywhere on an object; the room and
table textures are calmer, as real backgrounds are. Every texture is drawn from the
generator it is given: the same generator state gives the same image.
"""

from __future__ import annotations

import colorsys
import numbers

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.errors import InputError

__all__ = [
    "TEXTURE_KINDS",
    "make_texture",
    "plain_colour",
    "background_texture",
    "table_texture",
    "SURFACE_FAMILIES",
    "surface_texture",
]

RgbImage = NDArray[np.uint8]
FloatImage = NDArray[np.float32]

#: The kinds of object texture :func:`make_texture` draws.
TEXTURE_KINDS: tuple[str, ...] = ("noise", "stripes", "checker", "label", "speckle")

_MIN_SIZE_PX = 16
# Noise octaves: cell sizes in pixels of the random grids, finest first, and weights.
_NOISE_CELLS_PX = (2, 4, 8, 16, 32)
_NOISE_WEIGHTS = (1.0, 0.8, 0.6, 0.5, 0.4)
# Noise texture: mean grey levels per channel, and spreads of brightness and colour.
_NOISE_BASE_RANGE = (90.0, 165.0)
_NOISE_BRIGHTNESS_SD = 45.0
_NOISE_COLOUR_SD = 30.0
# Stripe widths and checker cells, pixels (fine enough to be seen at a distance).
_STRIPE_WIDTH_RANGE_PX = (3, 14)
_CHECKER_CELL_RANGE_PX = (4, 20)
# Speckle: fraction of pixels that seed a dot.
_SPECKLE_DENSITY_RANGE = (0.12, 0.25)
# Light and dark ranges of luma (ITU-R BT.601 grey, as cv2.COLOR_RGB2GRAY computes it, in
# [0, 1]) for colours that must stay apart in grey for a tracker.
_LIGHT_LUMA = (0.65, 0.95)
_DARK_LUMA = (0.06, 0.32)
_LUMA_WEIGHTS = (0.299, 0.587, 0.114)
# Saturation of plain colours: high enough not to look grey.
_PLAIN_SATURATION = (0.55, 1.0)
_PLAIN_VALUE = (0.45, 1.0)
# Height of a capital in cv2.FONT_HERSHEY_SIMPLEX at font scale 1, pixels (about 22).
_FONT_HEIGHT_PX = 22.0


def _check_size(size_px: int) -> int:
    if (
        not isinstance(size_px, numbers.Integral)
        or isinstance(size_px, bool)
        or size_px < _MIN_SIZE_PX
    ):
        raise InputError(f"size_px: expected an integer >= {_MIN_SIZE_PX}, got {size_px!r}")
    return int(size_px)


def _check_rng(rng: object) -> None:
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")


def _hsv_colour(
    rng: np.random.Generator,
    saturation: tuple[float, float],
    value: tuple[float, float],
    hue: tuple[float, float] = (0.0, 1.0),
) -> tuple[float, float, float]:
    """A random RGB colour in [0, 1] with hue, saturation and value in the given ranges."""
    h = float(rng.uniform(*hue))
    s = float(rng.uniform(*saturation))
    v = float(rng.uniform(*value))
    return colorsys.hsv_to_rgb(h, s, v)


def _luma_colour(
    rng: np.random.Generator, luma: tuple[float, float], saturation: tuple[float, float]
) -> tuple[float, float, float]:
    """A random RGB colour in [0, 1] of random hue whose grey level lies in ``luma``.

    A fully bright colour of the drawn hue and saturation is darkened, or mixed with
    white, to the drawn grey level (both keep its hue).
    """
    r, g, b = _hsv_colour(rng, saturation, (1.0, 1.0))
    target = float(rng.uniform(*luma))
    wr, wg, wb = _LUMA_WEIGHTS
    grey = wr * r + wg * g + wb * b
    if target <= grey:
        k = target / grey
        return r * k, g * k, b * k
    k = (target - grey) / (1.0 - grey) if grey < 1.0 else 0.0
    return r + (1 - r) * k, g + (1 - g) * k, b + (1 - b) * k


def _rgb255(colour: tuple[float, float, float]) -> NDArray[np.float32]:
    return np.asarray(colour, dtype=np.float32) * np.float32(255.0)


def _to_uint8(image: NDArray[np.floating]) -> RgbImage:
    return np.ascontiguousarray(np.clip(np.rint(image), 0, 255).astype(np.uint8))


def _smooth_noise(
    rng: np.random.Generator,
    size_px: int,
    cell_px: tuple[float, float],
    channels: int = 1,
) -> FloatImage:
    """Standard-normal values on a grid of ``cell_px`` (rows, cols), cubic-interpolated.

    Returns shape ``(size_px, size_px)`` or ``(size_px, size_px, channels)``, float32,
    roughly zero mean and unit spread.
    """
    rows = max(2, round(size_px / cell_px[0]) + 1)
    cols = max(2, round(size_px / cell_px[1]) + 1)
    grid = rng.standard_normal((rows, cols, channels), dtype=np.float32)
    image = np.asarray(
        cv2.resize(grid, (size_px, size_px), interpolation=cv2.INTER_CUBIC), dtype=np.float32
    )
    return image if channels > 1 else image.reshape(size_px, size_px)


def _noise_texture(rng: np.random.Generator, size_px: int) -> RgbImage:
    """Smooth multi-scale noise: a shared brightness part and a coarser colour part."""
    brightness = np.zeros((size_px, size_px), dtype=np.float32)
    for cell, weight in zip(_NOISE_CELLS_PX, _NOISE_WEIGHTS, strict=True):
        brightness += np.float32(weight) * _smooth_noise(rng, size_px, (cell, cell))
    colour = np.zeros((size_px, size_px, 3), dtype=np.float32)
    for cell, weight in zip(_NOISE_CELLS_PX[2:], _NOISE_WEIGHTS[2:], strict=True):
        colour += np.float32(weight) * _smooth_noise(rng, size_px, (cell, cell), 3)
    brightness /= max(float(brightness.std()), 1e-6)
    colour /= max(float(colour.std()), 1e-6)
    base = rng.uniform(*_NOISE_BASE_RANGE, size=3).astype(np.float32)
    image = (
        base
        + np.float32(_NOISE_BRIGHTNESS_SD) * brightness[:, :, None]
        + np.float32(_NOISE_COLOUR_SD) * colour
    )
    return _to_uint8(image)


def _contrasting_colours(rng: np.random.Generator, count: int) -> NDArray[np.float32]:
    """``count`` random RGB colours (0-255) alternating light and dark."""
    colours = [
        _rgb255(_luma_colour(rng, _LIGHT_LUMA if i % 2 == 0 else _DARK_LUMA, (0.2, 1.0)))
        for i in range(count)
    ]
    return np.stack(colours)


def _stripes_texture(rng: np.random.Generator, size_px: int) -> RgbImage:
    """Stripes of random colours and widths at a random angle."""
    count = int(rng.integers(2, 7)) * 2  # even, so light and dark alternate around
    palette = _contrasting_colours(rng, count)
    angle = float(rng.uniform(0.0, np.pi))
    yy, xx = np.mgrid[0:size_px, 0:size_px].astype(np.float32)
    along = xx * np.float32(np.cos(angle)) + yy * np.float32(np.sin(angle))
    along -= along.min()
    # Enough random widths to cover the image's extent across the stripes.
    max_extent = float(along.max()) + 1.0
    widths = rng.uniform(*_STRIPE_WIDTH_RANGE_PX, size=int(max_extent / 3) + 2)
    bounds = np.cumsum(widths)
    index = np.searchsorted(bounds, along, side="right") % count
    return _to_uint8(palette[index])


def _checker_texture(rng: np.random.Generator, size_px: int) -> RgbImage:
    """A checkerboard of two random colours (one light, one dark), random cell size."""
    palette = _contrasting_colours(rng, 2)[rng.permutation(2)]
    cell = int(rng.integers(_CHECKER_CELL_RANGE_PX[0], _CHECKER_CELL_RANGE_PX[1] + 1))
    offset = rng.integers(0, cell, size=2)
    yy, xx = np.mgrid[0:size_px, 0:size_px]
    index = ((yy + offset[0]) // cell + (xx + offset[1]) // cell) % 2
    return _to_uint8(palette[index])


def _colour_tuple(colour: NDArray[np.float32]) -> tuple[int, int, int]:
    r, g, b = (int(round(float(c))) for c in colour)
    return r, g, b


def _label_texture(rng: np.random.Generator, size_px: int) -> RgbImage:
    """A product label: base colour, rectangles, circles, text lines and a bar code."""
    s = size_px
    base = _rgb255(_hsv_colour(rng, (0.3, 0.9), (0.55, 0.95)))
    image = np.empty((s, s, 3), dtype=np.uint8)
    image[:] = np.rint(base).astype(np.uint8)
    for _ in range(int(rng.integers(3, 7))):
        x0, y0 = (int(v) for v in rng.integers(0, s, size=2))
        w, h = (int(v) for v in rng.integers(s // 10, s // 3, size=2))
        colour = _colour_tuple(_rgb255(_hsv_colour(rng, (0.2, 1.0), (0.1, 1.0))))
        cv2.rectangle(image, (x0, y0), (x0 + w, y0 + h), colour, thickness=cv2.FILLED)
    for _ in range(int(rng.integers(2, 5))):
        cx, cy = (int(v) for v in rng.integers(0, s, size=2))
        radius = int(rng.integers(max(2, s // 20), max(3, s // 6)))
        colour = _colour_tuple(_rgb255(_hsv_colour(rng, (0.2, 1.0), (0.1, 1.0))))
        cv2.circle(image, (cx, cy), radius, colour, thickness=cv2.FILLED, lineType=cv2.LINE_AA)
    # Lines of small "text": random letters, dark or light against the patch under them.
    letters = np.array(list("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"))
    line_px = max(6, round(s / 24))
    font_scale = line_px / _FONT_HEIGHT_PX
    for row in range(line_px, s, line_px + max(2, line_px // 3)):
        text = "".join(rng.choice(letters, size=int(rng.integers(8, 24))))
        x = int(rng.integers(0, max(1, s // 4)))
        ink = (20, 20, 20) if rng.random() < 0.5 else (245, 245, 245)
        cv2.putText(
            image,
            text,
            (x, row),
            cv2.FONT_HERSHEY_SIMPLEX,
            font_scale,
            ink,
            thickness=1,
            lineType=cv2.LINE_AA,
        )
    # The bar code: black bars of random widths on a white box.
    bw, bh = max(8, s // 3), max(6, s // 5)
    bx = int(rng.integers(0, s - bw + 1))
    by = int(rng.integers(0, s - bh + 1))
    cv2.rectangle(image, (bx, by), (bx + bw - 1, by + bh - 1), (255, 255, 255), cv2.FILLED)
    x = bx + 2
    while x < bx + bw - 2:
        width = int(rng.integers(1, 4))
        if rng.random() < 0.55:
            image[by + 2 : by + bh - 2, x : min(x + width, bx + bw - 2)] = 0
        x += width
    # Printing grain, so that no patch of the label is perfectly flat.
    grain = rng.normal(0.0, 6.0, size=(s, s, 1)).astype(np.float32)
    return _to_uint8(image.astype(np.float32) + grain)


def _speckle_texture(rng: np.random.Generator, size_px: int) -> RgbImage:
    """Fine random dots of one or two contrasting colours on a base colour."""
    light_base = rng.random() < 0.5
    base = _rgb255(_luma_colour(rng, _LIGHT_LUMA if light_base else _DARK_LUMA, (0.2, 0.9)))
    dot_luma = _DARK_LUMA if light_base else _LIGHT_LUMA
    dots = np.stack([_rgb255(_luma_colour(rng, dot_luma, (0.0, 1.0))) for _ in range(2)])
    density = float(rng.uniform(*_SPECKLE_DENSITY_RANGE))
    seeds = rng.random((size_px, size_px)) < density
    which = rng.integers(0, 2, size=(size_px, size_px))
    image = np.empty((size_px, size_px, 3), dtype=np.float32)
    image[:] = base
    image[seeds] = dots[which[seeds]]
    # A light blur makes the dots small blobs a tracker can follow between frames.
    blurred = np.asarray(cv2.GaussianBlur(image, (3, 3), 0.6), dtype=np.float32)
    return _to_uint8(blurred)


_MAKERS = {
    "noise": _noise_texture,
    "stripes": _stripes_texture,
    "checker": _checker_texture,
    "label": _label_texture,
    "speckle": _speckle_texture,
}


def make_texture(kind: str, rng: np.random.Generator, size_px: int = 256) -> RgbImage:
    """A square object texture of the given kind.

    Parameters
    ----------
    kind : {"noise", "stripes", "checker", "label", "speckle"}
        ``noise``: smooth multi-scale coloured noise; ``stripes``: stripes of random
        colours, widths and angle; ``checker``: a checkerboard of two random colours with
        a random cell size; ``label``: a product label (base colour, rectangles,
        circles, lines of text and a bar code); ``speckle``: fine random dots on a base
        colour. See :data:`TEXTURE_KINDS`.
    rng : numpy.random.Generator
        Source of every random choice; the same state gives the same texture.
    size_px : int
        Side of the square texture in pixels, at least 16.

    Returns
    -------
    ndarray, shape (size_px, size_px, 3), uint8
        RGB texture with strong local structure (corners and gradients at the scale of a
        few pixels) for optical flow and corner tracking.

    Raises
    ------
    InputError
        For an unknown ``kind``, a bad ``size_px`` or ``rng``.

    Examples
    --------
    >>> texture = make_texture("checker", np.random.default_rng(0), size_px=64)
    >>> texture.shape, texture.dtype
    ((64, 64, 3), dtype('uint8'))
    """
    if kind not in _MAKERS:
        raise InputError(f"kind: expected one of {list(TEXTURE_KINDS)}, got {kind!r}")
    _check_rng(rng)
    return _MAKERS[kind](rng, _check_size(size_px))


def plain_colour(rng: np.random.Generator) -> tuple[float, float, float, float]:
    """A random saturated RGBA colour for an untextured object.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the hue, saturation (0.55-1) and value (0.45-1).

    Returns
    -------
    (float, float, float, float)
        Red, green, blue in ``[0, 1]`` and alpha 1.0, as PyBullet's ``rgbaColor`` takes.

    Examples
    --------
    >>> plain_colour(np.random.default_rng(0))[3]
    1.0
    """
    _check_rng(rng)
    r, g, b = _hsv_colour(rng, _PLAIN_SATURATION, _PLAIN_VALUE)
    return (r, g, b, 1.0)


def background_texture(rng: np.random.Generator, size_px: int = 512) -> RgbImage:
    """A room or wall: a pale colour, smooth low-contrast blotches and a few large shapes.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of every random choice; the same state gives the same texture.
    size_px : int
        Side of the square texture in pixels, at least 16.

    Returns
    -------
    ndarray, shape (size_px, size_px, 3), uint8
        RGB texture: shelves, door and picture frames as rectangles and a few circles
        of slightly different colours over gently varying paint, with fine grain.
    """
    _check_rng(rng)
    s = _check_size(size_px)
    base = _rgb255(_hsv_colour(rng, (0.02, 0.25), (0.65, 0.9)))
    image = np.empty((s, s, 3), dtype=np.float32)
    image[:] = base
    blotches = _smooth_noise(rng, s, (s / 4, s / 4)) + 0.5 * _smooth_noise(rng, s, (s / 12, s / 12))
    image += (np.float32(10.0) * blotches)[:, :, None]
    canvas = _to_uint8(image)
    for _ in range(int(rng.integers(2, 6))):
        x0, y0 = (int(v) for v in rng.integers(-s // 8, s, size=2))
        w = int(rng.integers(s // 8, s // 2))
        h = int(rng.integers(s // 8, s // 2))
        shade = base * np.float32(rng.uniform(0.6, 1.2)) + rng.uniform(-25, 25, size=3)
        colour = _colour_tuple(np.clip(shade, 0, 255).astype(np.float32))
        filled = rng.random() < 0.6
        thickness = cv2.FILLED if filled else max(2, s // 64)
        cv2.rectangle(canvas, (x0, y0), (x0 + w, y0 + h), colour, thickness)
    for _ in range(int(rng.integers(0, 3))):
        cx, cy = (int(v) for v in rng.integers(0, s, size=2))
        radius = int(rng.integers(s // 16, s // 5))
        tint = base * np.float32(rng.uniform(0.7, 1.15))
        colour = _colour_tuple(np.clip(tint, 0, 255).astype(np.float32))
        cv2.circle(canvas, (cx, cy), radius, colour, cv2.FILLED, lineType=cv2.LINE_AA)
    grain = rng.normal(0.0, 2.5, size=(s, s, 1)).astype(np.float32)
    return _to_uint8(canvas.astype(np.float32) + grain)


def table_texture(rng: np.random.Generator, size_px: int = 512) -> RgbImage:
    """A wooden table top: grain lines along the rows from stretched noise.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of every random choice; the same state gives the same texture.
    size_px : int
        Side of the square texture in pixels, at least 16.

    Returns
    -------
    ndarray, shape (size_px, size_px, 3), uint8
        RGB texture: light and dark brown growth rings running along the x axis
        (columns), bent by smooth noise, with fine streaks.
    """
    _check_rng(rng)
    s = _check_size(size_px)
    # Noise stretched along x (long cells across the columns) bends the rings.
    warp = _smooth_noise(rng, s, (s / 6, s / 1.5)) + 0.3 * _smooth_noise(rng, s, (s / 24, s / 4))
    rows = np.arange(s, dtype=np.float32)[:, None]
    rings_per_px = np.float32(rng.uniform(10.0, 22.0) / s)
    phase = (rows + np.float32(s / 10.0) * warp) * rings_per_px
    rings = np.float32(0.5) + np.float32(0.5) * np.sin(np.float32(2 * np.pi) * phase)
    rings = rings**3  # thin dark late-wood lines between wide light bands
    streaks = _smooth_noise(rng, s, (1.5, s / 3))  # fine grain along the rows
    light = _rgb255(_hsv_colour(rng, (0.35, 0.55), (0.65, 0.85), hue=(0.06, 0.10)))
    dark = light * np.float32(rng.uniform(0.45, 0.65))
    mix = np.clip(rings + np.float32(0.12) * streaks, 0.0, 1.0)[:, :, None]
    image = light * (1 - mix) + dark * mix
    return _to_uint8(image)


#: The table and wall texture families :func:`surface_texture` draws.
SURFACE_FAMILIES: tuple[str, ...] = (
    "wood",
    "paint",
    "tiles",
    "brick",
    "fabric",
    "concrete",
    "panels",
    "wallpaper",
)


def _shade(pattern: NDArray[np.floating]) -> FloatImage:
    """A pattern scaled to mean 1, for multiplying a colour with."""
    out = np.asarray(pattern, dtype=np.float32)
    return out / np.float32(max(float(out.mean()), 1e-6))


def _grey(image: RgbImage) -> FloatImage:
    return np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), dtype=np.float32)


def _tiles_shade(rng: np.random.Generator, s: int) -> FloatImage:
    cell = int(rng.integers(s // 8, s // 3))
    grout = max(1, cell // 14)
    yy, xx = np.mgrid[0:s, 0:s]
    per_tile = rng.uniform(0.85, 1.1, size=(s // cell + 2, s // cell + 2)).astype(np.float32)
    shade = per_tile[yy // cell, xx // cell]
    lines = ((yy % cell) < grout) | ((xx % cell) < grout)
    shade = np.where(lines, np.float32(rng.uniform(0.45, 0.7)), shade)
    return np.asarray(
        shade + np.float32(0.03) * _smooth_noise(rng, s, (3.0, 3.0)), dtype=np.float32
    )


def _brick_shade(rng: np.random.Generator, s: int) -> FloatImage:
    row = int(rng.integers(s // 16, s // 8))
    length = row * int(rng.integers(2, 4))
    mortar = max(1, row // 8)
    yy, xx = np.mgrid[0:s, 0:s]
    course = yy // row
    shifted = xx + (course % 2) * (length // 2)
    brick = shifted // length
    per_brick = rng.uniform(0.75, 1.15, size=(s // row + 2, s // length + 3)).astype(np.float32)
    shade = per_brick[course, brick]
    joints = ((yy % row) < mortar) | ((shifted % length) < mortar)
    shade = np.where(joints, np.float32(rng.uniform(1.2, 1.5)), shade)
    return np.asarray(
        shade + np.float32(0.06) * _smooth_noise(rng, s, (2.0, 2.0)), dtype=np.float32
    )


def _fabric_shade(rng: np.random.Generator, s: int) -> FloatImage:
    period = float(rng.uniform(3.0, 7.0))
    yy, xx = np.mgrid[0:s, 0:s].astype(np.float32)
    weave = np.sin(2 * np.pi * xx / period) * np.sin(2 * np.pi * yy / period)
    folds = _smooth_noise(rng, s, (s / 3, s / 3))
    return np.asarray(
        np.float32(1.0) + np.float32(0.12) * weave + np.float32(0.08) * folds, dtype=np.float32
    )


def _concrete_shade(rng: np.random.Generator, s: int) -> FloatImage:
    shade = np.ones((s, s), dtype=np.float32)
    for cell, weight in ((2.0, 0.05), (8.0, 0.05), (s / 6, 0.08)):
        shade += np.float32(weight) * _smooth_noise(rng, s, (cell, cell))
    pits = rng.random((s, s)) < 0.01
    return np.asarray(np.where(pits, np.float32(0.6), shade), dtype=np.float32)


def _panels_shade(rng: np.random.Generator, s: int) -> FloatImage:
    width = int(rng.integers(s // 10, s // 4))
    gap = max(1, width // 20)
    xx = np.mgrid[0:s, 0:s][1]
    per_panel = rng.uniform(0.9, 1.08, size=s // width + 2).astype(np.float32)
    shade = per_panel[xx // width]
    shade = np.where((xx % width) < gap, np.float32(0.55), shade)
    return np.asarray(
        shade + np.float32(0.05) * _smooth_noise(rng, s, (1.5, s / 4)), dtype=np.float32
    )


def _wallpaper_shade(rng: np.random.Generator, s: int) -> FloatImage:
    width = float(rng.uniform(s / 24, s / 8))
    xx = np.mgrid[0:s, 0:s][1].astype(np.float32)
    stripes = (np.floor(xx / np.float32(width)) % 2).astype(np.float32)
    return np.asarray(
        np.float32(1.0) - np.float32(rng.uniform(0.1, 0.3)) * stripes, dtype=np.float32
    )


def surface_texture(
    family: str,
    rng: np.random.Generator,
    colour: tuple[float, float, float],
    size_px: int = 256,
) -> RgbImage:
    """A table or wall texture of one family, in one colour.

    Parameters
    ----------
    family : str
        One of :data:`SURFACE_FAMILIES`: ``wood`` (growth rings), ``paint`` (a wall with
        blotches and shapes), ``tiles`` (square tiles and grout), ``brick`` (courses and
        mortar), ``fabric`` (a fine weave with folds), ``concrete`` (multi-scale
        mottling and pits), ``panels`` (vertical boards), ``wallpaper`` (broad stripes).
    rng : numpy.random.Generator
        Source of every random choice; the same state gives the same texture.
    colour : (float, float, float)
        The surface's mean RGB colour in ``[0, 1]``; the pattern shades it.
    size_px : int
        Side of the square texture in pixels, at least 16.

    Returns
    -------
    ndarray, shape (size_px, size_px, 3), uint8

    Raises
    ------
    InputError
        For an unknown ``family``, a bad ``size_px`` or ``rng``.

    Examples
    --------
    >>> surface_texture("tiles", np.random.default_rng(0), (0.5, 0.4, 0.3), 32).shape
    (32, 32, 3)
    """
    if family not in SURFACE_FAMILIES:
        raise InputError(f"family: expected one of {list(SURFACE_FAMILIES)}, got {family!r}")
    _check_rng(rng)
    s = _check_size(size_px)
    if family == "wood":
        shade = _shade(_grey(table_texture(rng, s)))
    elif family == "paint":
        shade = _shade(_grey(background_texture(rng, s)))
    else:
        maker = {
            "tiles": _tiles_shade,
            "brick": _brick_shade,
            "fabric": _fabric_shade,
            "concrete": _concrete_shade,
            "panels": _panels_shade,
            "wallpaper": _wallpaper_shade,
        }[family]
        shade = _shade(maker(rng, s))
    return _to_uint8(_rgb255(colour)[None, None, :] * shade[:, :, None])
