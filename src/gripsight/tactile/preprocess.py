"""Tactile image preprocessing: grey levels, brightening, a region mask, binarising.

References
----------
S1 §2.3: "Each frame was cropped to focus the FOV on the pin array using a mask ... The
webcam had a rectangular mask, whilst the fibroscope had a circular mask"; the fibrescope's
grey frames were brightened; binary frames by a threshold (50 fibrescope, 100 webcam), then
opened and closed with a k x k kernel of ones (2 fibrescope, 4 webcam).
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import RegionParams, TactilePreprocessParams
from gripsight.errors import InputError

__all__ = [
    "to_grey",
    "region_mask",
    "preprocess_tactile",
    "normalise_contrast",
    "estimate_pitch_px",
]

GreyImage = NDArray[np.uint8]
BoolImage = NDArray[np.bool_]


def to_grey(image: NDArray[np.uint8]) -> GreyImage:
    """The grey levels of an RGB ``(H, W, 3)`` or grey ``(H, W)`` uint8 image (a new array)."""
    if image.dtype != np.uint8:
        raise InputError(f"image: expected uint8, got {image.dtype}")
    if image.ndim == 2:
        return image.copy()
    if image.ndim == 3 and image.shape[2] == 3:
        return np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), dtype=np.uint8)
    raise InputError(f"image: expected shape (H, W) or (H, W, 3), got {image.shape}")


def region_mask(shape_hw: tuple[int, int], params: RegionParams = RegionParams()) -> BoolImage:
    """The pixels of an image of ``shape_hw`` that show the marker array.

    Parameters
    ----------
    shape_hw : (int, int)
        Image height and width in pixels.
    params : RegionParams
        ``"none"`` (every pixel), ``"rectangle"`` (``box_px``) or ``"circle"``
        (``centre_px``, ``radius_px``; the image centre and the largest circle inside the
        image when left empty or 0).

    Returns
    -------
    ndarray, shape (H, W), bool

    Examples
    --------
    >>> from gripsight.config import RegionParams
    >>> int(region_mask((10, 20), RegionParams(shape="rectangle", box_px=(2, 3, 6, 5))).sum())
    8
    """
    height, width = shape_hw
    if params.shape == "none":
        return np.ones((height, width), dtype=bool)
    if params.shape == "rectangle":
        x0, y0, x1, y1 = params.box_px
        if x0 >= width or y0 >= height:
            raise InputError(
                f"tactile region: box_px {list(params.box_px)} lies outside the "
                f"{width}x{height} image"
            )
        mask = np.zeros((height, width), dtype=bool)
        mask[y0:y1, x0:x1] = True
        return mask
    cx, cy = params.centre_px if params.centre_px else ((width - 1) / 2.0, (height - 1) / 2.0)
    radius = params.radius_px if params.radius_px > 0 else min(width, height) / 2.0
    ys, xs = np.ogrid[:height, :width]
    mask = (xs - cx) ** 2 + (ys - cy) ** 2 <= radius**2
    if not mask.any():
        raise InputError(
            f"tactile region: the circle at ({cx}, {cy}) with radius {radius} px holds no "
            f"pixel of the {width}x{height} image"
        )
    return np.asarray(mask)


def preprocess_tactile(
    image: NDArray[np.uint8],
    *,
    params: TactilePreprocessParams = TactilePreprocessParams(),
    mask: BoolImage | None = None,
) -> GreyImage:
    """S1's preprocessing of one tactile frame.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3) or (H, W), uint8
        The camera frame (RGB) or its grey levels.
    params : TactilePreprocessParams
        Brightening, binarising and morphology settings.
    mask : ndarray, shape (H, W), bool, optional
        The region to keep (see :func:`region_mask`); pixels outside it become 0.

    Returns
    -------
    ndarray, shape (H, W), uint8
        Grey levels, or 0/255 when ``params.binary``.

    References
    ----------
    S1 §2.3.
    """
    grey = to_grey(image)
    if params.brighten_gain != 1.0 or params.brighten_offset != 0.0:
        grey = np.asarray(
            cv2.convertScaleAbs(grey, alpha=params.brighten_gain, beta=params.brighten_offset),
            dtype=np.uint8,
        )
    if params.binary:
        _, binary = cv2.threshold(grey, params.threshold, 255, cv2.THRESH_BINARY)
        kernel = np.ones((params.kernel_px, params.kernel_px), dtype=np.uint8)
        binary = cv2.morphologyEx(binary, cv2.MORPH_OPEN, kernel)
        grey = np.asarray(cv2.morphologyEx(binary, cv2.MORPH_CLOSE, kernel), dtype=np.uint8)
    if mask is not None:
        if mask.shape != grey.shape:
            raise InputError(f"mask: expected shape {grey.shape} like the image, got {mask.shape}")
        grey = np.where(mask, grey, np.uint8(0)).astype(np.uint8)
    return grey


#: Grey level and spread a standardised frame is mapped to (*gripsight*).
_NORMAL_MEAN = 128.0
_NORMAL_STD = 40.0


def normalise_contrast(image: GreyImage, mask: BoolImage | None = None) -> GreyImage:
    """``image`` with its region standardised to mean 128 and standard deviation 40.

    A global change of exposure or gain (a camera adapting, a light dimming) moves every
    grey level alike; after this it no longer reads as motion to the trackers. Pixels
    outside ``mask`` stay 0.
    """
    values = image[mask] if mask is not None else image
    if values.size == 0:
        return image.copy()
    std = float(values.std())
    scale = _NORMAL_STD / std if std > 1e-6 else 1.0
    out = (image.astype(np.float32) - float(values.mean())) * scale + _NORMAL_MEAN
    result: GreyImage = np.clip(out, 0, 255).astype(np.uint8)
    if mask is not None:
        result[~mask] = 0
    return result


def estimate_pitch_px(image: GreyImage, mask: BoolImage | None = None) -> float | None:
    """The spacing of a regular marker array: the first ring of its autocorrelation, pixels.

    The image (its region's mean removed, zero outside ``mask``) is correlated with
    itself through the FFT; the radial mean of the autocorrelation falls from its
    central peak to a first trough and rises to the first ring of neighbours, whose
    radius is the pitch of a square or hexagonal array. Returns None when there is no
    such ring (a featureless image).

    Examples
    --------
    >>> dots = np.zeros((96, 96), dtype=np.uint8)
    >>> dots[4::8, 4::8] = 255
    >>> round(estimate_pitch_px(cv2.GaussianBlur(dots, (0, 0), 1.5)))
    8
    """
    values = image.astype(np.float32)
    inside = mask if mask is not None else np.ones(image.shape, dtype=bool)
    if inside.sum() < 16:
        return None
    values = np.where(inside, values - float(values[inside].mean()), 0.0).astype(np.float32)
    height, width = values.shape
    spectrum = np.fft.rfft2(values, s=(2 * height, 2 * width))
    corr = np.fft.fftshift(np.fft.irfft2(np.abs(spectrum) ** 2, s=(2 * height, 2 * width)))
    cy, cx = height, width
    limit = min(height, width) // 3
    ys, xs = np.ogrid[-cy : corr.shape[0] - cy, -cx : corr.shape[1] - cx]
    radius = np.rint(np.hypot(ys, xs)).astype(np.int64)
    near = radius <= limit
    sums = np.bincount(radius[near], weights=corr[near], minlength=limit + 1)
    counts = np.bincount(radius[near], minlength=limit + 1)
    profile = sums / np.maximum(counts, 1)
    if profile[0] <= 0:
        return None
    profile = profile / profile[0]
    # the first trough, then the highest point after it within two troughs' reach
    trough = next((r for r in range(1, limit) if profile[r + 1] > profile[r]), None)
    if trough is None or trough >= limit - 1:
        return None
    ring = trough + int(np.argmax(profile[trough : min(limit + 1, 3 * trough + 2)]))
    if ring <= trough or profile[ring] - profile[trough] < 0.05:
        return None
    # sub-pixel: a parabola through the ring's samples
    if 0 < ring < limit:
        a, b, c = profile[ring - 1], profile[ring], profile[ring + 1]
        denom = a - 2 * b + c
        offset = 0.5 * (a - c) / denom if denom < 0 else 0.0
        return float(ring + np.clip(offset, -0.5, 0.5))
    return float(ring)
