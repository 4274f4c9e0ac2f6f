"""Morphology, largest contour and the ellipse mask of the grasped object (S0 §2.2)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import EllipseParams, MorphologyParams

__all__ = ["Ellipse", "clean_mask", "fit_object_ellipse", "ellipse_mask"]


@dataclass(frozen=True)
class Ellipse:
    """An ellipse in image coordinates, as :func:`cv2.fitEllipse` returns it.

    Parameters
    ----------
    centre_px : (float, float)
        Centre (x, y) in pixels.
    axes_px : (float, float)
        Full lengths of the two axes in pixels.
    angle_deg : float
        Rotation of the first axis from +x towards +y, degrees.
    """

    centre_px: tuple[float, float]
    axes_px: tuple[float, float]
    angle_deg: float

    def as_cv(self) -> tuple[tuple[float, float], tuple[float, float], float]:
        """The ``RotatedRect`` tuple OpenCV's drawing functions take."""
        return (self.centre_px, self.axes_px, self.angle_deg)


def clean_mask(
    mask: NDArray[np.bool_], *, params: MorphologyParams = MorphologyParams()
) -> NDArray[np.uint8]:
    """Dilate, erode, dilate: fill holes inside the object, drop specks outside, restore size.

    Parameters
    ----------
    mask : ndarray, shape (H, W), bool
    params : MorphologyParams

    Returns
    -------
    ndarray, shape (H, W), uint8
        0 or 255.

    References
    ----------
    S0 §2.2: "Initially, the image was dilated ... Subsequently, erosion ... Finally,
    another dilation".
    """
    kernel = cv2.getStructuringElement(
        cv2.MORPH_ELLIPSE, (params.kernel_px, params.kernel_px)
    )
    img = np.asarray(mask, dtype=np.uint8) * 255
    for op, iterations in (
        (cv2.dilate, params.dilate_iterations),
        (cv2.erode, params.erode_iterations),
        (cv2.dilate, params.restore_iterations),
    ):
        img = np.asarray(op(img, kernel, iterations=iterations), dtype=np.uint8)
    return img


def fit_object_ellipse(
    mask: NDArray[np.uint8], *, params: EllipseParams = EllipseParams()
) -> Ellipse | None:
    """Fit an ellipse to the largest outer contour of ``mask``.

    When ``params.half_dome`` is set and the contour reaches the image bottom, the contour
    is joined with its 180° point rotation about its bottom centre before fitting, so the
    ellipse is centred on the bottom edge and its visible part is a half-dome (S0 Fig. 4:
    the object sits in a gripper at the bottom of the image).

    Parameters
    ----------
    mask : ndarray, shape (H, W), uint8
        Nonzero = object.
    params : EllipseParams

    Returns
    -------
    Ellipse or None
        None when there is no contour of at least ``params.min_area_px``.

    References
    ----------
    S0 §2.2 and Fig. 4.
    """
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    areas = [cv2.contourArea(c) for c in contours]
    best = int(np.argmax(areas))
    if areas[best] < params.min_area_px:
        return None
    points = contours[best].reshape(-1, 2).astype(np.float32)
    bottom = mask.shape[0] - 1
    if params.half_dome and points[:, 1].max() >= bottom - params.bottom_margin_px:
        centre_x = float(points[:, 0].mean())
        rotated = np.column_stack((2.0 * centre_x - points[:, 0], 2.0 * bottom - points[:, 1]))
        points = np.vstack((points, rotated.astype(np.float32)))
    if len(points) < 5:
        return None
    (cx, cy), (w, h), angle = cv2.fitEllipse(points)
    if not (np.isfinite(w) and np.isfinite(h)) or min(w, h) < 1.0:
        return None
    return Ellipse((float(cx), float(cy)), (float(w), float(h)), float(angle))


def ellipse_mask(ellipse: Ellipse, shape: tuple[int, int]) -> NDArray[np.bool_]:
    """Rasterise ``ellipse`` (filled) into a boolean mask of ``shape`` (H, W)."""
    img = np.zeros(shape, dtype=np.uint8)
    cv2.ellipse(img, ellipse.as_cv(), 255, thickness=-1)
    return img.astype(bool)
