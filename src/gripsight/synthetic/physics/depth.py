"""A simple depth-sensor model applied to the ideal depth image of a renderer.

A renderer (PyBullet, a ray caster) gives the exact distance along the optical axis to
every surface. A stereo depth camera such as the Intel RealSense D4xx reports something
rougher: nothing nearer than its minimum range or beyond its working range, noise that
grows with the square of the distance, holes along depth discontinuities (where one
camera of the pair is occluded and the matcher fails) and isolated missing pixels.
:func:`apply_depth_model` adds these effects; :func:`linearise_depth_buffer` turns an
OpenGL depth buffer into the metric depth it expects.

References
----------
Intel RealSense D400 series product family datasheet: minimum depth distance (min-Z),
ideal range, depth accuracy. Grunnet-Jepsen et al., "Tuning depth cameras for best
performance" (Intel white paper): RMS error ``z**2 * subpixel / (focal_px * baseline)``.
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtri

from gripsight.errors import InputError

__all__ = ["DepthSensorParams", "apply_depth_model", "linearise_depth_buffer"]

FloatImage = NDArray[np.float32]
BoolImage = NDArray[np.bool_]

#: Levels of the inverse-CDF table the depth noise is drawn from (one uint16 per pixel).
_NORMAL_LEVELS = 1 << 16


def _check(ok: bool, name: str, expected: str, got: object) -> None:
    if not ok:
        raise InputError(f"simulate.depth.{name}: expected {expected}, got {got!r}")


def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


@dataclass(frozen=True)
class DepthSensorParams:
    """How the simulated depth sensor departs from the ideal depth image.

    The defaults follow the published behaviour of the Intel RealSense D4xx stereo
    cameras (D415 / D435 class).
    """

    #: Nearer than this the sensor reads nothing. Intel's D4xx figures: the D435's
    #: minimum depth distance (min-Z) is about 0.105 m at 424 x 240, more at higher
    #: resolutions (about 0.28 m at 1280 x 720).
    min_range_m: float = 0.105
    #: Beyond this the sensor reads nothing. D4xx datasheet: ideal range 0.3 m to 3 m.
    max_range_m: float = 3.0
    #: Standard deviation of the depth noise at 1 m; it grows with the square of the
    #: distance, ``sigma = noise_at_1m_m * z_m**2`` (the stereo error law). Intel's RMS
    #: formula with subpixel 0.08 gives about 1.5 mm at 1 m for a D415 at 1280 x 720
    #: (55 mm baseline, about 1000 px focal length) and about 3.6 mm for a D435 at
    #: 848 x 480 (50 mm, about 450 px); 2 mm lies between.
    noise_at_1m_m: float = 0.002
    #: A depth step between neighbouring pixels larger than this is an edge (and so is a
    #: surface next to a pixel with no surface).
    edge_jump_m: float = 0.02
    #: Holes are grown this many pixels around the chosen edge pixels. D4xx images show
    #: invalid bands a few pixels wide along occluding edges.
    edge_hole_px: int = 2
    #: Fraction of the edge pixels that become holes, chosen at random, then grown.
    edge_hole_fraction: float = 0.5
    #: Fraction of all pixels that are missing at random, isolated (failed matches on
    #: weakly textured or specular spots).
    speckle_fraction: float = 0.002

    def __post_init__(self) -> None:
        for name in ("min_range_m", "max_range_m", "noise_at_1m_m", "edge_jump_m"):
            value = getattr(self, name)
            _check(_is_number(value), name, "a number", value)
            _check(math.isfinite(value) and value >= 0, name, ">= 0", value)
        _check(
            self.min_range_m < self.max_range_m,
            "min_range_m",
            f"< max_range_m = {self.max_range_m!r}",
            self.min_range_m,
        )
        value = self.edge_hole_px
        integer = isinstance(value, numbers.Integral) and not isinstance(value, bool)
        _check(integer, "edge_hole_px", "an integer", value)
        _check(value >= 0, "edge_hole_px", ">= 0", value)
        for name in ("edge_hole_fraction", "speckle_fraction"):
            value = getattr(self, name)
            _check(_is_number(value), name, "a number", value)
            _check(0 <= value <= 1, name, "in [0, 1]", value)


@functools.cache
def _normal_quantiles() -> FloatImage:
    """Standard-normal quantiles at the centres of ``_NORMAL_LEVELS`` equal bins.

    Indexing it with uniform random uint16 values draws from a standard normal
    distribution discretised to 65536 levels and cut at +-4.32 sigma (standard
    deviation 0.99999): about 5x faster than ``Generator.standard_normal``, and the
    lost tail holds 1.5e-5 of the draws (some 5 pixels of a 640 x 480 image).
    """
    centres = (np.arange(_NORMAL_LEVELS, dtype=np.float64) + 0.5) / _NORMAL_LEVELS
    table = np.asarray(ndtri(centres), dtype=np.float32)
    table.setflags(write=False)
    return table


def _edges(depth_m: NDArray[np.float32], jump_m: float) -> BoolImage:
    """Pixels on either side of a step larger than ``jump_m`` to a 4-neighbour.

    Pixels without a surface (NaN, inf) count as infinitely far, so a surface's outline
    against empty space is an edge too; two pixels without a surface are not.
    """
    finite = np.isfinite(depth_m)
    far = np.where(finite, depth_m, np.float32(np.inf))
    # |inf - inf| is NaN between two empty pixels, and NaN > jump_m is false.
    across = np.asarray(cv2.absdiff(far[:, 1:], far[:, :-1])) > jump_m
    down = np.asarray(cv2.absdiff(far[1:, :], far[:-1, :])) > jump_m
    edges = np.zeros(depth_m.shape, dtype=bool)
    edges[:, 1:] |= across
    edges[:, :-1] |= across
    edges[1:, :] |= down
    edges[:-1, :] |= down
    edges &= finite
    return edges


def apply_depth_model(
    depth_m: NDArray[np.floating],
    rng: np.random.Generator,
    params: DepthSensorParams = DepthSensorParams(),
) -> FloatImage:
    """What a stereo depth sensor reports for an ideal depth image.

    In order: holes at depth edges (a random ``edge_hole_fraction`` of the edge pixels,
    grown by ``edge_hole_px``), isolated random holes (``speckle_fraction`` of all
    pixels), Gaussian noise of standard deviation ``noise_at_1m_m * z_m**2`` (drawn
    from a 65536-level inverse-CDF table, so cut at 4.3 sigma), and no reading wherever
    the noisy reading lies outside ``[min_range_m, max_range_m]``.

    Parameters
    ----------
    depth_m : ndarray, shape (H, W), floating
        Ideal depth along the optical axis in metres; NaN or inf where there is no
        surface. Not modified.
    rng : numpy.random.Generator
        Source of every random choice; the same state gives the same image.
    params : DepthSensorParams
        The sensor's range, noise and hole model.

    Returns
    -------
    ndarray, shape (H, W), float32
        Depth in metres, NaN where the sensor gives no reading.

    Raises
    ------
    InputError
        When ``depth_m`` is not a 2-D floating-point array.

    References
    ----------
    Intel RealSense D400 series datasheet (range, RMS error); the stereo error law
    ``sigma_z = z**2 * sigma_disparity / (focal_px * baseline_m)``.

    Examples
    --------
    >>> ideal = np.full((4, 6), 0.5, dtype=np.float32)
    >>> out = apply_depth_model(ideal, np.random.default_rng(0))
    >>> out.shape, out.dtype
    ((4, 6), dtype('float32'))
    """
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    if not isinstance(params, DepthSensorParams):
        raise InputError(f"params: expected DepthSensorParams, got {type(params).__name__}")
    depth = np.asarray(depth_m)
    if depth.ndim != 2:
        raise InputError(f"depth_m: expected shape (H, W), got {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise InputError(f"depth_m: expected a floating-point dtype, got {depth.dtype}")
    out = depth.astype(np.float32)  # always a copy: the input is never written
    shape, count = out.shape, out.size
    if count == 0:
        return out

    holes = np.zeros(shape, dtype=np.uint8)
    if params.edge_hole_fraction > 0:
        edge_index = np.flatnonzero(_edges(out, params.edge_jump_m))
        picked = edge_index[rng.random(edge_index.size) < params.edge_hole_fraction]
        holes.flat[picked] = 1
        if params.edge_hole_px > 0:
            size = 2 * int(params.edge_hole_px) + 1
            kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
            holes = np.asarray(cv2.dilate(holes, kernel), dtype=np.uint8)
    if params.speckle_fraction > 0:
        speckles = rng.binomial(count, params.speckle_fraction)
        holes.flat[rng.choice(count, size=speckles, replace=False)] = 1

    if params.noise_at_1m_m > 0:
        # The stereo error law: sigma = noise_at_1m_m * z**2.
        levels = rng.integers(0, _NORMAL_LEVELS, size=shape, dtype=np.uint16)
        noise: FloatImage = np.take(_normal_quantiles(), levels, axis=0)
        with np.errstate(invalid="ignore", over="ignore"):  # NaN / inf: dropped below
            noise *= np.float32(params.noise_at_1m_m)
            noise *= out
            noise *= out
            out += noise
    # NaN compares false, so pixels without a surface fail the range test too.
    with np.errstate(invalid="ignore"):
        valid = (out >= params.min_range_m) & (out <= params.max_range_m)
    valid &= holes == 0
    np.copyto(out, np.float32(np.nan), where=~valid)
    return out


def linearise_depth_buffer(buffer: NDArray[np.floating], near_m: float, far_m: float) -> FloatImage:
    """Metric depth along the optical axis from an OpenGL-style depth buffer.

    Parameters
    ----------
    buffer : ndarray, floating
        Non-linear depth buffer values in ``[0, 1]``, as PyBullet's ``getCameraImage``
        returns them (0 at the near plane, 1 at the far plane); any shape.
    near_m, far_m : float
        The projection's near and far clipping planes in metres, ``0 < near_m < far_m``.

    Returns
    -------
    ndarray, same shape, float32
        ``far_m * near_m / (far_m - (far_m - near_m) * buffer)`` in metres; NaN where the
        buffer is 1 (nothing drawn: the far plane), outside ``[0, 1]`` or not finite.

    Raises
    ------
    InputError
        For near or far planes that are not ``0 < near_m < far_m``.

    References
    ----------
    The OpenGL perspective projection (``gluPerspective``) with the default depth range
    ``[0, 1]``; PyBullet Quickstart Guide, ``getCameraImage``.

    Examples
    --------
    >>> linearise_depth_buffer(np.array([0.0, 1.0]), 0.1, 10.0).tolist()
    [0.10000000149011612, nan]
    """
    for name, value in (("near_m", near_m), ("far_m", far_m)):
        if not _is_number(value) or not math.isfinite(value) or value <= 0:
            raise InputError(f"{name}: expected a positive number, got {value!r}")
    if near_m >= far_m:
        raise InputError(f"near_m: expected < far_m = {far_m!r}, got {near_m!r}")
    values = np.asarray(buffer, dtype=np.float64)
    valid = np.isfinite(values) & (values >= 0) & (values < 1)
    z = np.where(valid, values, 0.0)
    depth = far_m * near_m / (far_m - (far_m - near_m) * z)
    return np.where(valid, depth, np.nan).astype(np.float32)
