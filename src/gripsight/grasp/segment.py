"""Lab colour segmentation of the gripper and its calibration from masked images (S2 §2-3).

S2 converts the RGB image to Lab and keeps the pixels whose three components each lie
in an interval set for the gripper (S2 Algorithm 1); the intervals come from "a
Lab-component analysis of the robot gripper under different illumination conditions"
on about five images (S2 §2, §3). Here the analysis takes percentiles of the gripper
pixels, so a few mislabelled mask pixels cannot widen the range.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import LabCalibrationParams, LabRange
from gripsight.errors import InputError

__all__ = [
    "SeparationReport",
    "rgb_to_lab",
    "segment_lab",
    "segment_gripper_colour",
    "gripper_colour_mask",
    "gripper_colour_by_table",
    "normalise_chroma",
    "gripper_colour_image",
    "lab_bounds",
    "calibrate_lab_range",
    "separation_report",
    "check_colour",
]

ColourImage = NDArray[np.uint8]
BoolImage = NDArray[np.bool_]


@dataclass(frozen=True, kw_only=True)
class SeparationReport:
    """How well a Lab range separates the gripper from the background on masked images.

    Parameters
    ----------
    true_positive_rate : float
        Fraction of the gripper pixels (mask 255) inside the range.
    false_positive_rate : float
        Fraction of the background pixels (mask 0) inside the range; NaN without any.
    iou : float
        Intersection over union of the in-range pixels and the gripper pixels.
    gripper_pixels, background_pixels : int
        Pixel counts over all images.
    per_image_iou : tuple of float
        ``iou`` of each image on its own, in input order.
    """

    true_positive_rate: float
    false_positive_rate: float
    iou: float
    gripper_pixels: int
    background_pixels: int
    per_image_iou: tuple[float, ...]


def check_colour(colour: object, name: str = "colour") -> ColourImage:
    """``colour`` as an ``(H, W, 3)`` uint8 array, or :class:`InputError` saying what is wrong."""
    if not isinstance(colour, np.ndarray) or colour.dtype != np.uint8:
        got = getattr(colour, "dtype", type(colour).__name__)
        raise InputError(f"{name}: expected uint8 RGB array, got {got}")
    if colour.ndim != 3 or colour.shape[2] != 3:
        raise InputError(f"{name}: expected shape (H, W, 3), got {colour.shape}")
    return colour


def rgb_to_lab(colour: ColourImage) -> ColourImage:
    """RGB to OpenCV 8-bit Lab.

    Parameters
    ----------
    colour : ndarray, shape (H, W, 3), uint8
        RGB image.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        ``L = L* * 255 / 100``, ``a = a* + 128``, ``b = b* + 128``.

    References
    ----------
    S2 §2-3: Lab is the colour space least sensitive to illumination.

    Examples
    --------
    >>> rgb_to_lab(np.full((1, 1, 3), 255, np.uint8))[0, 0].tolist()
    [255, 128, 128]
    """
    return np.asarray(cv2.cvtColor(check_colour(colour), cv2.COLOR_RGB2Lab), dtype=np.uint8)


#: Lightness the chroma is scaled to, and the least lightness it is divided by (8-bit
#: Lab units; *gripsight*): below it, dark pixels' chroma noise would be amplified.
_REFERENCE_L = 100.0
_FLOOR_L = 20.0


def normalise_chroma(lab: ColourImage) -> ColourImage:
    """Lab with a and b scaled to one lightness: ``128 + (a - 128) * 100 / max(L, 20)``.

    Under a dimmer light a coloured surface keeps its hue, but its Lab chroma shrinks
    with its lightness, so one a/b interval cannot hold it under several lightings
    without also holding duller surfaces (a brown table for an orange gripper). Divided
    by lightness, the chroma of one surface stays nearly constant.

    Parameters
    ----------
    lab : ndarray, shape (H, W, 3), uint8
        OpenCV 8-bit Lab.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        L unchanged; a and b scaled, clipped to ``[0, 255]``.

    References
    ----------
    *gripsight*; S2 §2 chooses Lab for its robustness to illumination.

    Examples
    --------
    >>> lab = np.array([[[50, 148, 108], [100, 148, 108]]], np.uint8)
    >>> normalise_chroma(lab)[0].tolist()
    [[50, 168, 88], [100, 148, 108]]
    """
    index = lab[..., 0].astype(np.uint16) << 8
    out = np.empty_like(lab)
    out[..., 0] = lab[..., 0]
    out[..., 1] = _SCALED_CHROMA[index | lab[..., 1]]
    out[..., 2] = _SCALED_CHROMA[index | lab[..., 2]]
    return out


def _scaled_chroma_table() -> NDArray[np.uint8]:
    """``table[L << 8 | c]``: chroma channel value ``c`` scaled as :func:`normalise_chroma`."""
    lightness = np.arange(256, dtype=np.float64)[:, None]
    value = np.arange(256, dtype=np.float64)[None, :]
    scaled = (value - 128) * _REFERENCE_L / np.maximum(lightness, _FLOOR_L) + 128
    return np.clip(np.rint(scaled), 0, 255).astype(np.uint8).ravel()


_SCALED_CHROMA = _scaled_chroma_table()


def gripper_colour_image(colour: ColourImage, *, chroma_normalised: bool) -> ColourImage:
    """The image the gripper's colour range applies to: Lab, with
    :func:`normalise_chroma` when ``chroma_normalised``."""
    lab = rgb_to_lab(colour)
    return normalise_chroma(lab) if chroma_normalised else lab


def lab_bounds(lab_range: LabRange) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """The range's low and high corners as ``(3,)`` uint8 arrays (L, a, b)."""
    low = np.array([lab_range.l_min, lab_range.a_min, lab_range.b_min], dtype=np.uint8)
    high = np.array([lab_range.l_max, lab_range.a_max, lab_range.b_max], dtype=np.uint8)
    return low, high


def segment_lab(lab: ColourImage, *, lab_range: LabRange) -> BoolImage:
    """Pixels whose three Lab components lie in the gripper's range (bounds included).

    Parameters
    ----------
    lab : ndarray, shape (H, W, 3), uint8
        OpenCV 8-bit Lab (see :func:`rgb_to_lab`).
    lab_range : LabRange

    Returns
    -------
    ndarray, shape (H, W), bool

    References
    ----------
    S2 Algorithm 1: ``L_min <= L <= L_max && a_min <= a <= a_max && b_min <= b <= b_max``.
    """
    low, high = lab_bounds(lab_range)
    return np.asarray(cv2.inRange(lab, low, high), dtype=np.uint8).view(np.bool_)


def segment_gripper_colour(
    colour: ColourImage, *, lab_range: LabRange, chroma_normalised: bool
) -> BoolImage:
    """The gripper-coloured pixels of an RGB image: :func:`gripper_colour_mask` of its Lab.

    Parameters
    ----------
    colour : ndarray, shape (H, W, 3), uint8
        RGB image.
    lab_range : LabRange
    chroma_normalised : bool
        Whether ``lab_range`` applies to :func:`normalise_chroma` of the Lab image.

    Returns
    -------
    ndarray, shape (H, W), bool

    Examples
    --------
    A red in full light and in shade, and a grey: with the chroma normalised one a range
    holds both reds.

    >>> from gripsight.config import LabRange
    >>> rng = LabRange(l_min=0, l_max=255, a_min=165, a_max=185, b_min=0, b_max=255)
    >>> image = np.array([[[200, 60, 40], [100, 30, 20], [120, 120, 120]]], np.uint8)
    >>> segment_gripper_colour(image, lab_range=rng, chroma_normalised=True).tolist()
    [[True, True, False]]
    >>> segment_gripper_colour(image, lab_range=rng, chroma_normalised=False).tolist()
    [[True, False, False]]
    """
    return gripper_colour_mask(
        rgb_to_lab(colour), lab_range=lab_range, chroma_normalised=chroma_normalised
    )


def gripper_colour_mask(
    lab: ColourImage, *, lab_range: LabRange, chroma_normalised: bool
) -> BoolImage:
    """The pixels of a Lab image in the gripper's range, chroma normalised or not, in one pass.

    The same pixels as ``segment_lab(normalise_chroma(lab), lab_range=...)`` (or
    ``segment_lab(lab, ...)``), without building the normalised image: at a given
    lightness L the scaling of :func:`normalise_chroma` is monotonic in a and in b, so
    the range of the normalised chroma is an interval of the raw a and b at that L.
    Those intervals are tabled once per range (256 lightnesses, empty outside the L
    range), and each pixel's a and b are tested against its lightness's row
    (:func:`cv2.inRange` with per-pixel bounds, one channel at a time).

    Parameters
    ----------
    lab : ndarray, shape (H, W, 3), uint8
        OpenCV 8-bit Lab (see :func:`rgb_to_lab`).
    lab_range : LabRange
    chroma_normalised : bool
        Whether ``lab_range`` applies to :func:`normalise_chroma` of ``lab``.

    Returns
    -------
    ndarray, shape (H, W), bool
    """
    if not chroma_normalised:
        return segment_lab(lab, lab_range=lab_range)
    lightness, a, b = (np.asarray(plane, dtype=np.uint8) for plane in cv2.split(lab))
    return _normalised_mask_of_planes(lightness, a, b, lab_range)


def _normalised_mask_of_planes(
    lightness: ColourImage, a: ColourImage, b: ColourImage, lab_range: LabRange
) -> BoolImage:
    """:func:`gripper_colour_mask` with the chroma normalised, of Lab's three planes."""
    a_low, a_high, b_low, b_high = _normalised_bounds(lab_range)
    in_a = cv2.inRange(a, cv2.LUT(lightness, a_low), cv2.LUT(lightness, a_high))
    in_b = cv2.inRange(b, cv2.LUT(lightness, b_low), cv2.LUT(lightness, b_high))
    return np.asarray(cv2.bitwise_and(in_a, in_b), dtype=np.uint8).view(np.bool_)


def gripper_colour_by_table(
    colour: ColourImage, *, lab_range: LabRange, chroma_normalised: bool
) -> tuple[BoolImage, ColourImage]:
    """The gripper-coloured pixels of an RGB image and their Lab lightness, by lookup.

    The same mask as ``gripper_colour_mask(rgb_to_lab(colour), ...)`` and the same L as
    ``rgb_to_lab(colour)[..., 0]``, bit for bit: both are read from tables of all 2^24
    RGB colours, made by those two functions: the Lab of every colour once (48 MiB,
    about 0.7 s on one core), the mask and L of every colour once per range (32 MiB,
    about 0.05 s; the last two ranges' are kept). An image then costs one table read a
    pixel: on a 640x480 frame, one core, 0.8 ms against 2.4 ms for the conversion and the
    test.

    Parameters
    ----------
    colour : ndarray, shape (H, W, 3), uint8
        RGB image (rows may be a view into a larger image).
    lab_range : LabRange
    chroma_normalised : bool
        Whether ``lab_range`` applies to :func:`normalise_chroma` of the Lab image.

    Returns
    -------
    mask : ndarray, shape (H, W), bool
    lightness : ndarray, shape (H, W), uint8
        OpenCV 8-bit Lab L.

    Examples
    --------
    >>> from gripsight.config import LabRange
    >>> rng = LabRange(l_min=0, l_max=255, a_min=165, a_max=185, b_min=0, b_max=255)
    >>> image = np.array([[[200, 60, 40], [100, 30, 20], [120, 120, 120]]], np.uint8)
    >>> mask, lightness = gripper_colour_by_table(image, lab_range=rng, chroma_normalised=True)
    >>> mask.tolist(), lightness.tolist() == rgb_to_lab(image)[..., 0].tolist()
    ([[True, True, False]], True)
    """
    codes = _rgb_codes(check_colour(colour))
    # One read a pixel: each (little-endian) entry holds L in its first byte and the
    # mask in its second.
    both = np.take(_range_table(lab_range, chroma_normalised), codes, mode="clip")
    lightness, in_range = cv2.split(both.view(np.uint8).reshape(*codes.shape, 2))
    mask: BoolImage = np.asarray(in_range, dtype=np.uint8).view(np.bool_)
    return mask, np.asarray(lightness, dtype=np.uint8)


def _rgb_codes(colour: ColourImage) -> NDArray[np.uint32]:
    """``R << 16 | G << 8 | B`` of each pixel: its index in the tables of every colour."""
    bgra = np.ascontiguousarray(cv2.cvtColor(colour, cv2.COLOR_RGB2BGRA))
    # The bytes B, G, R, A read as one little-endian word: A << 24 | R << 16 | G << 8 | B.
    words = bgra.view(np.dtype("<u4"))[..., 0]
    codes: NDArray[np.uint32] = np.bitwise_and(words, np.uint32(0xFFFFFF), dtype=np.uint32)
    return codes


@lru_cache(maxsize=1)
def _every_colour_lab() -> tuple[ColourImage, ColourImage, ColourImage]:
    """Lab L, a and b of every RGB colour, each ``(2^24,)`` in the order of
    :func:`_rgb_codes`."""
    code = np.arange(1 << 24, dtype=np.uint32)
    rgb = np.empty((1 << 24, 3), dtype=np.uint8)
    rgb[:, 0] = code >> 16
    rgb[:, 1] = (code >> 8) & 0xFF
    rgb[:, 2] = code & 0xFF
    planes = cv2.split(rgb_to_lab(rgb.reshape(4096, 4096, 3)))
    out = tuple(np.asarray(plane, dtype=np.uint8).ravel() for plane in planes)
    for plane in out:
        plane.setflags(write=False)
    return out[0], out[1], out[2]


@lru_cache(maxsize=2)
def _range_table(lab_range: LabRange, chroma_normalised: bool) -> NDArray[np.uint16]:
    """:func:`gripper_colour_mask` (high byte, 0 or 1) and Lab L (low byte) of every RGB
    colour, by :func:`_rgb_codes`."""
    planes = [plane.reshape(4096, 4096) for plane in _every_colour_lab()]
    if chroma_normalised:
        mask = _normalised_mask_of_planes(planes[0], planes[1], planes[2], lab_range)
    else:  # segment_lab's test, one plane at a time (bounds included)
        low, high = lab_bounds(lab_range)
        inside = [
            cv2.inRange(plane, int(lo), int(hi))
            for plane, lo, hi in zip(planes, low, high, strict=True)
        ]
        both = cv2.bitwise_and(cv2.bitwise_and(inside[0], inside[1]), inside[2])
        mask = np.asarray(both, dtype=np.uint8).view(np.bool_)
    # Little-endian words, so that their bytes read L, mask on any machine.
    table = np.left_shift(mask.ravel().view(np.uint8), 8, dtype=np.uint16).astype("<u2")
    table |= planes[0].ravel()
    table.setflags(write=False)
    return table


@lru_cache(maxsize=16)
def _normalised_bounds(
    lab_range: LabRange,
) -> tuple[ColourImage, ColourImage, ColourImage, ColourImage]:
    """Per lightness, the raw a and b bounds whose normalised chroma is in ``lab_range``.

    Four ``(256,)`` uint8 tables for :func:`cv2.LUT`, indexed by L: a's lower and upper
    bound, b's lower and upper bound. An empty interval (and every L outside
    ``l_min``-``l_max``) is ``low = 255, high = 0``.
    """
    table = _SCALED_CHROMA.reshape(256, 256)  # [L, raw] -> normalised
    outside_l = np.ones(256, dtype=bool)
    outside_l[lab_range.l_min : lab_range.l_max + 1] = False
    tables: list[ColourImage] = []
    for lo, hi in ((lab_range.a_min, lab_range.a_max), (lab_range.b_min, lab_range.b_max)):
        inside = (table >= lo) & (table <= hi)
        first = np.argmax(inside, axis=1)
        last = 255 - np.argmax(inside[:, ::-1], axis=1)
        empty = ~inside.any(axis=1) | outside_l
        lower = np.where(empty, 255, first).astype(np.uint8)
        upper = np.where(empty, 0, last).astype(np.uint8)
        lower.setflags(write=False)
        upper.setflags(write=False)
        tables += [lower, upper]
    return tables[0], tables[1], tables[2], tables[3]


def _check_pairs(
    images: Sequence[ColourImage], masks: Sequence[NDArray[np.generic]]
) -> list[BoolImage]:
    if len(images) == 0:
        raise InputError("images: expected at least one calibration image, got none")
    if len(images) != len(masks):
        raise InputError(f"masks: expected one mask per image ({len(images)}), got {len(masks)}")
    out: list[BoolImage] = []
    for i, (image, mask) in enumerate(zip(images, masks, strict=True)):
        check_colour(image, f"images[{i}]")
        if not isinstance(mask, np.ndarray) or mask.shape != image.shape[:2]:
            got = getattr(mask, "shape", type(mask).__name__)
            raise InputError(
                f"masks[{i}]: expected shape {image.shape[:2]} like images[{i}], got {got}"
            )
        if mask.dtype == np.bool_:
            out.append(np.asarray(mask, dtype=np.bool_))
            continue
        if mask.dtype != np.uint8:
            raise InputError(f"masks[{i}]: expected uint8 (0 or 255) or bool, got {mask.dtype}")
        odd = (mask != 0) & (mask != 255)
        if odd.any():
            raise InputError(
                f"masks[{i}]: expected only 0 and 255, got {int(odd.sum())} pixels with other "
                f"values (e.g. {int(mask[odd][0])})"
            )
        out.append(mask == 255)
    return out


def calibrate_lab_range(
    images: Sequence[ColourImage],
    masks: Sequence[NDArray[np.generic]],
    *,
    low_percentile: float = LabCalibrationParams.low_percentile,
    high_percentile: float = LabCalibrationParams.high_percentile,
    margin: int = LabCalibrationParams.margin,
    mad_k: float = LabCalibrationParams.mad_k,
    chroma_normalised: bool = LabCalibrationParams.chroma_normalised,
) -> tuple[LabRange, SeparationReport]:
    """Derive the gripper's Lab range from images and their gripper masks.

    Each channel's interval runs from the ``low_percentile`` to the ``high_percentile``
    of the gripper pixels of all images together (rounded outwards) and is widened on
    each side by ``margin`` plus ``mad_k`` times the channel's median absolute deviation
    (so a spread-out calibration, several lightings, gets a wider margin), clipped to
    ``[0, 255]``.

    Parameters
    ----------
    images : sequence of ndarray, shape (H, W, 3), uint8
        RGB images of the gripper, ideally under different lighting (S2 §2: five).
    masks : sequence of ndarray, shape (H, W), uint8 or bool
        255 (or True) = gripper, 0 = background; one per image, same size.
    low_percentile, high_percentile : float
        Percentiles of the gripper pixels that bound the range, in ``[0, 100]``.
    margin : int
        Widening on each side, 8-bit Lab units.
    mad_k : float
        Further widening on each side, in channel MADs.
    chroma_normalised : bool
        Calibrate on :func:`normalise_chroma` (the range then applies to it).

    Returns
    -------
    lab_range : LabRange
    report : SeparationReport
        How well ``lab_range`` separates gripper from background on these images.

    Raises
    ------
    InputError
        No images, a mask of the wrong size or with values other than 0 and 255, no
        gripper pixels at all, percentiles out of order, or a range that holds none of
        the gripper pixels.

    References
    ----------
    S2 §2 (five images under different conditions) and §3 (an interval per Lab
    component from a Lab-component analysis of the gripper).
    """
    if not 0 <= low_percentile < high_percentile <= 100:
        raise InputError(
            "low_percentile, high_percentile: expected 0 <= low < high <= 100, "
            f"got {low_percentile}, {high_percentile}"
        )
    if margin < 0:
        raise InputError(f"margin: expected >= 0, got {margin}")
    if not mad_k >= 0:
        raise InputError(f"mad_k: expected >= 0, got {mad_k}")
    bools = _check_pairs(images, masks)
    labs = [gripper_colour_image(image, chroma_normalised=chroma_normalised) for image in images]
    gripper = np.concatenate([lab[mask] for lab, mask in zip(labs, bools, strict=True)])
    if len(gripper) == 0:
        raise InputError("masks: expected some gripper pixels (255), got none in any mask")
    low = np.percentile(gripper, low_percentile, axis=0)
    high = np.percentile(gripper, high_percentile, axis=0)
    mad = np.median(np.abs(gripper - np.median(gripper, axis=0)), axis=0)
    widen = margin + mad_k * mad
    lo = [max(0, math.floor(float(v - w))) for v, w in zip(low, widen, strict=True)]
    hi = [min(255, math.ceil(float(v + w))) for v, w in zip(high, widen, strict=True)]
    lab_range = LabRange(
        l_min=lo[0], l_max=hi[0], a_min=lo[1], a_max=hi[1], b_min=lo[2], b_max=hi[2]
    )
    report = _report(labs, bools, lab_range)
    if report.true_positive_rate == 0:
        raise InputError(f"masks: the calibrated range {lab_range} holds no gripper pixel")
    return lab_range, report


def separation_report(
    images: Sequence[ColourImage],
    masks: Sequence[NDArray[np.generic]],
    *,
    lab_range: LabRange,
    chroma_normalised: bool = LabCalibrationParams.chroma_normalised,
) -> SeparationReport:
    """How well ``lab_range`` separates the gripper (mask 255) from the rest.

    Parameters
    ----------
    images : sequence of ndarray, shape (H, W, 3), uint8
    masks : sequence of ndarray, shape (H, W), uint8 (0 or 255) or bool
    lab_range : LabRange
    chroma_normalised : bool
        Whether ``lab_range`` applies to :func:`normalise_chroma`.

    Returns
    -------
    SeparationReport
    """
    bools = _check_pairs(images, masks)
    labs = [gripper_colour_image(image, chroma_normalised=chroma_normalised) for image in images]
    return _report(labs, bools, lab_range)


def _report(
    labs: Sequence[ColourImage], masks: Sequence[BoolImage], lab_range: LabRange
) -> SeparationReport:
    tp = fp = gripper = background = union = 0
    per_image: list[float] = []
    for lab, mask in zip(labs, masks, strict=True):
        inside = segment_lab(lab, lab_range=lab_range)
        i_tp = int(np.count_nonzero(inside & mask))
        i_gripper = int(np.count_nonzero(mask))
        i_inside = int(np.count_nonzero(inside))
        i_union = i_gripper + i_inside - i_tp
        per_image.append(i_tp / i_union if i_union else math.nan)
        tp += i_tp
        fp += i_inside - i_tp
        gripper += i_gripper
        background += mask.size - i_gripper
        union += i_union
    return SeparationReport(
        true_positive_rate=tp / gripper if gripper else math.nan,
        false_positive_rate=fp / background if background else math.nan,
        iou=tp / union if union else math.nan,
        gripper_pixels=gripper,
        background_pixels=background,
        per_image_iou=tuple(per_image),
    )
