import cv2
import numpy as np
import pytest

from gripsight.config import EllipseParams, MorphologyParams
from gripsight.slip.masks import Ellipse, clean_mask, ellipse_mask, fit_object_ellipse


def draw(ellipse: Ellipse, shape: tuple[int, int] = (240, 320)) -> np.ndarray:
    img = np.zeros(shape, np.uint8)
    cv2.ellipse(img, ellipse.as_cv(), 255, -1)
    return img


def test_known_ellipse_is_recovered() -> None:
    truth = Ellipse((160.0, 110.0), (80.0, 140.0), 30.0)
    fit = fit_object_ellipse(draw(truth))
    assert fit is not None
    assert fit.centre_px == pytest.approx(truth.centre_px, abs=1.0)
    assert sorted(fit.axes_px) == pytest.approx(sorted(truth.axes_px), abs=2.0)
    # 80 is the shorter axis at 30°: the fit may report it as the first or second axis.
    angle = fit.angle_deg if fit.axes_px[0] < fit.axes_px[1] else fit.angle_deg - 90
    assert angle % 180 == pytest.approx(30.0, abs=1.5)


def test_largest_contour_wins_over_a_speck() -> None:
    img = draw(Ellipse((100.0, 100.0), (60.0, 60.0), 0.0))
    img[10:30, 280:300] = 255
    fit = fit_object_ellipse(img)
    assert fit is not None and fit.centre_px == pytest.approx((100.0, 100.0), abs=1.0)


def test_half_dome_mirrors_an_object_at_the_bottom() -> None:
    # A box held at the bottom of the image: rows 140..239, columns 100..219.
    box = np.zeros((240, 320), np.uint8)
    box[140:, 100:220] = 255
    dome = fit_object_ellipse(box, params=EllipseParams(half_dome=True))
    plain = fit_object_ellipse(box, params=EllipseParams(half_dome=False))
    assert dome is not None and plain is not None
    # Mirrored by a 180° rotation about its bottom centre: the ellipse sits on the bottom
    # edge and its upper half covers the box.
    assert dome.centre_px == pytest.approx((159.5, 239.0), abs=1.5)
    top = 239.0 - max(dome.axes_px) / 2
    assert 100 < top < 145
    # Without mirroring the ellipse is centred in the box itself.
    assert plain.centre_px[1] == pytest.approx(189.5, abs=3.0)


def test_half_dome_leaves_a_floating_object_alone() -> None:
    img = draw(Ellipse((160.0, 100.0), (60.0, 90.0), 0.0))
    a = fit_object_ellipse(img, params=EllipseParams(half_dome=True))
    b = fit_object_ellipse(img, params=EllipseParams(half_dome=False))
    assert a == b


def test_too_small_is_no_object() -> None:
    img = np.zeros((100, 100), np.uint8)
    img[50:55, 50:55] = 255
    assert fit_object_ellipse(img) is None
    assert fit_object_ellipse(np.zeros((100, 100), np.uint8)) is None


def test_clean_mask_fills_holes_and_drops_specks() -> None:
    mask = np.zeros((120, 120), bool)
    mask[30:90, 30:90] = True
    mask[55:58, 55:58] = False  # hole inside
    mask[5, 5] = True  # speck outside
    cleaned = clean_mask(mask, params=MorphologyParams()) > 0
    assert cleaned[56, 56]
    assert not cleaned[5, 5]
    # Size is restored to within a few pixels of the original square.
    assert abs(int(cleaned.sum()) - 60 * 60) < 60 * 4 * 3


def test_ellipse_mask_area() -> None:
    e = Ellipse((150.0, 150.0), (200.0, 100.0), 0.0)
    area = ellipse_mask(e, (300, 300)).sum()
    assert area == pytest.approx(np.pi * 100 * 50, rel=0.03)
