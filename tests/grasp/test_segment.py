"""Lab segmentation and its calibration from masked images (S2 §2-3)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from gripsight.config import LabRange
from gripsight.errors import InputError
from gripsight.grasp.segment import (
    calibrate_lab_range,
    gripper_colour_by_table,
    gripper_colour_mask,
    normalise_chroma,
    rgb_to_lab,
    segment_lab,
    separation_report,
)
from gripsight.synthetic.head import GRIPPER_RGB, render_calibration_images


def _images_and_masks(**kwargs: object) -> tuple[list[np.ndarray], list[np.ndarray]]:
    pairs = render_calibration_images(**kwargs)  # type: ignore[arg-type]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def test_rgb_to_lab_matches_opencv_8bit_units() -> None:
    colour = np.array([[[255, 255, 255], [0, 0, 0], [255, 0, 0]]], dtype=np.uint8)
    lab = rgb_to_lab(colour)
    assert lab[0, 0].tolist() == [255, 128, 128]  # white: L* 100, a* = b* = 0
    assert lab[0, 1].tolist() == [0, 128, 128]
    # Pure red: L* 53, a* +80, b* +67 -> 136, 208, 195 in 8-bit units.
    assert lab[0, 2].tolist() == pytest.approx([136, 208, 195], abs=1)
    # RGB order, not OpenCV's BGR.
    bgr = cv2.cvtColor(colour[..., ::-1].copy(), cv2.COLOR_BGR2Lab)
    assert np.array_equal(lab, bgr)


def test_segment_lab_bounds_are_inclusive_on_every_channel() -> None:
    lab = np.array(
        [[[100, 150, 160], [99, 150, 160], [100, 151, 160], [100, 150, 161], [120, 140, 150]]],
        dtype=np.uint8,
    )
    lab_range = LabRange(l_min=100, l_max=120, a_min=140, a_max=150, b_min=150, b_max=160)
    assert segment_lab(lab, lab_range=lab_range).tolist() == [[True, False, False, False, True]]


def test_calibration_recovers_the_gripper_from_five_images() -> None:
    images, masks = _images_and_masks(count=5, seed=3)
    lab_range, report = calibrate_lab_range(images, masks)
    assert report.true_positive_rate > 0.97
    assert report.false_positive_rate < 0.001
    assert report.iou > 0.95
    assert len(report.per_image_iou) == 5
    assert report.gripper_pixels == sum(int((m == 255).sum()) for m in masks)
    # The gripper's nominal colour lies inside the range (in the units the range is
    # calibrated in: chroma scaled by lightness).
    nominal = normalise_chroma(rgb_to_lab(np.array([[GRIPPER_RGB]], dtype=np.uint8)))
    lightness, a, b = nominal[0, 0].tolist()
    assert lab_range.l_min <= lightness <= lab_range.l_max
    assert lab_range.a_min <= a <= lab_range.a_max
    assert lab_range.b_min <= b <= lab_range.b_max


def test_a_few_outlier_pixels_do_not_blow_the_range_up() -> None:
    images, masks = _images_and_masks(count=5, seed=4)
    clean, _ = calibrate_lab_range(images, masks)
    # Twenty mislabelled pixels per image: white wall and black tray marked as gripper.
    dirty_masks = []
    for image, mask in zip(images, masks, strict=True):
        dirty = mask.copy()
        rows, cols = np.nonzero(mask == 0)
        pick = np.random.default_rng(0).choice(len(rows), size=20, replace=False)
        dirty[rows[pick], cols[pick]] = 255
        image[rows[pick[:10]], cols[pick[:10]]] = (255, 255, 255)
        image[rows[pick[10:]], cols[pick[10:]]] = (0, 0, 0)
        dirty_masks.append(dirty)
    robust, report = calibrate_lab_range(images, dirty_masks)
    for name in ("l_min", "l_max", "a_min", "a_max", "b_min", "b_max"):
        assert abs(getattr(robust, name) - getattr(clean, name)) <= 1, name
    # Raw min/max (the 0th and 100th percentiles) is what the percentiles protect from.
    raw, _ = calibrate_lab_range(images, dirty_masks, low_percentile=0.0, high_percentile=100.0)
    assert raw.l_min <= 2 and raw.l_max >= 253
    assert report.false_positive_rate < 0.001


def test_margin_widens_the_range() -> None:
    images, masks = _images_and_masks(count=2, seed=5)
    tight, _ = calibrate_lab_range(images, masks, margin=0)
    wide, _ = calibrate_lab_range(images, masks, margin=5)
    assert wide.l_min == max(tight.l_min - 5, 0) and wide.l_max == min(tight.l_max + 5, 255)
    assert wide.a_min == tight.a_min - 5 and wide.b_max == tight.b_max + 5


def test_separation_report_counts_exactly() -> None:
    # 2 x 4 image: left half gripper-coloured and marked; one background pixel also
    # gripper-coloured; one marked pixel not.
    orange = np.array(GRIPPER_RGB, dtype=np.uint8)
    grey = np.array((128, 128, 128), dtype=np.uint8)
    image = np.empty((2, 4, 3), dtype=np.uint8)
    image[:] = grey
    image[:, :2] = orange
    image[0, 3] = orange  # background in range: a false positive
    mask = np.zeros((2, 4), dtype=np.uint8)
    mask[:, :2] = 255
    mask[1, 2] = 255  # marked but grey: a miss
    report = separation_report([image], [mask], lab_range=LabRange())
    assert report.gripper_pixels == 5 and report.background_pixels == 3
    assert report.true_positive_rate == pytest.approx(4 / 5)
    assert report.false_positive_rate == pytest.approx(1 / 3)
    assert report.iou == pytest.approx(4 / 6)


def test_background_free_images_report_nan_false_positive_rate() -> None:
    image = np.full((3, 3, 3), GRIPPER_RGB, dtype=np.uint8)
    mask = np.full((3, 3), 255, dtype=np.uint8)
    _, report = calibrate_lab_range([image], [mask])
    assert report.true_positive_rate == 1.0
    assert math.isnan(report.false_positive_rate)


@pytest.mark.parametrize(
    "images, masks, message",
    [
        ([], [], "at least one calibration image"),
        ([np.zeros((4, 4, 3), np.uint8)], [], r"one mask per image \(1\), got 0"),
        ([np.zeros((4, 4, 3), np.uint8)], [np.zeros((4, 5), np.uint8)],
         r"masks\[0\]: expected shape \(4, 4\)"),
        ([np.zeros((4, 4, 3), np.uint8)], [np.full((4, 4), 7, np.uint8)],
         "expected only 0 and 255, got 16 pixels with other values"),
        ([np.zeros((4, 4, 3), np.uint8)], [np.zeros((4, 4), np.uint16)],
         "expected uint8"),
        ([np.zeros((4, 4, 3), np.uint8)], [np.zeros((4, 4), np.uint8)],
         "some gripper pixels"),
        ([np.zeros((4, 4), np.uint8)], [np.zeros((4, 4), np.uint8)],
         r"images\[0\]: expected shape \(H, W, 3\)"),
        ([np.zeros((4, 4, 3), np.float32)], [np.zeros((4, 4), np.uint8)],
         r"images\[0\]: expected uint8"),
    ],
)
def test_bad_calibration_inputs_say_what_is_wrong(
    images: list[np.ndarray], masks: list[np.ndarray], message: str
) -> None:
    with pytest.raises(InputError, match=message):
        calibrate_lab_range(images, masks)


def test_bad_percentiles_are_refused() -> None:
    image = np.zeros((2, 2, 3), np.uint8)
    mask = np.full((2, 2), 255, np.uint8)
    with pytest.raises(InputError, match="low < high"):
        calibrate_lab_range([image], [mask], low_percentile=60.0, high_percentile=40.0)
    with pytest.raises(InputError, match="margin"):
        calibrate_lab_range([image], [mask], margin=-1)


@pytest.mark.parametrize("normalised", [True, False])
def test_one_pass_colour_mask_is_the_mask_of_the_normalised_image(normalised: bool) -> None:
    """The per-lightness bounds give the very pixels of segmenting the normalised Lab."""
    rng = np.random.default_rng(4)
    lab = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    lab[:60, :, 1:] = rng.integers(100, 180, (60, 160, 2))  # chroma near the ranges
    for _ in range(60):
        l0, l1 = sorted(int(v) for v in rng.integers(0, 256, 2))
        a0, a1 = sorted(int(v) for v in rng.integers(90, 200, 2))
        b0, b1 = sorted(int(v) for v in rng.integers(90, 200, 2))
        lab_range = LabRange(l_min=l0, l_max=l1, a_min=a0, a_max=a1, b_min=b0, b_max=b1)
        image = normalise_chroma(lab) if normalised else lab
        expected = segment_lab(image, lab_range=lab_range)
        got = gripper_colour_mask(lab, lab_range=lab_range, chroma_normalised=normalised)
        assert got.dtype == np.bool_
        np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize(
    "lab_range",
    [
        LabRange(l_min=70, l_max=200, a_min=150, a_max=176, b_min=158, b_max=182),
        LabRange(l_min=0, l_max=255, a_min=0, a_max=255, b_min=100, b_max=101),
        LabRange(l_min=255, l_max=255, a_min=120, a_max=136, b_min=0, b_max=30),
    ],
)
def test_one_pass_colour_mask_on_every_lab_value(lab_range: LabRange) -> None:
    """All 256**3 Lab values: the tables agree with segmenting the normalised image."""
    axis = np.arange(256, dtype=np.uint8)
    lab = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(4096, 4096, 3)
    expected = segment_lab(normalise_chroma(lab), lab_range=lab_range)
    got = gripper_colour_mask(lab, lab_range=lab_range, chroma_normalised=True)
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("normalised", [True, False])
def test_colour_by_table_is_the_lab_conversion_and_mask_bit_for_bit(normalised: bool) -> None:
    """On random colours, a rendered gripper view and a view into a larger image: the
    tables give the mask and L of converting to Lab, for two ranges."""
    rng = np.random.default_rng(7)
    noise = rng.integers(0, 256, (97, 131, 3), dtype=np.uint8)
    view = _images_and_masks()[0][0]
    ranges = [
        LabRange(l_min=40, l_max=230, a_min=150, a_max=200, b_min=140, b_max=210),
        LabRange(l_min=0, l_max=255, a_min=100, a_max=140, b_min=0, b_max=255),
    ]
    for image in (noise, view, view[13:200, 21:300]):
        lab = rgb_to_lab(np.ascontiguousarray(image))
        for lab_range in ranges:
            mask, lightness = gripper_colour_by_table(
                image, lab_range=lab_range, chroma_normalised=normalised
            )
            assert mask.dtype == np.bool_ and lightness.dtype == np.uint8
            expected = gripper_colour_mask(lab, lab_range=lab_range, chroma_normalised=normalised)
            np.testing.assert_array_equal(mask, expected)
            np.testing.assert_array_equal(lightness, lab[..., 0])
    assert gripper_colour_by_table(view, lab_range=ranges[0], chroma_normalised=normalised)[
        0
    ].any(), "the rendered gripper is in the first range"


def test_colour_by_table_refuses_what_is_not_an_rgb_image() -> None:
    lab_range = LabRange(l_min=0, l_max=255, a_min=0, a_max=255, b_min=0, b_max=255)
    with pytest.raises(InputError, match="colour"):
        gripper_colour_by_table(
            np.zeros((4, 4), np.uint8), lab_range=lab_range, chroma_normalised=False
        )


@pytest.mark.parametrize("normalised", [True, False])
def test_colour_by_table_on_every_rgb_colour(normalised: bool) -> None:
    """All 256**3 RGB colours: the tables give the mask and L of the Lab conversion."""
    code = np.arange(1 << 24, dtype=np.uint32)
    rgb = np.stack([code >> 16, (code >> 8) & 0xFF, code & 0xFF], axis=-1).astype(np.uint8)
    rgb = rgb.reshape(4096, 4096, 3)
    lab = rgb_to_lab(rgb)
    lab_range = LabRange(l_min=30, l_max=220, a_min=100, a_max=150, b_min=90, b_max=200)
    mask, lightness = gripper_colour_by_table(
        rgb, lab_range=lab_range, chroma_normalised=normalised
    )
    expected = gripper_colour_mask(lab, lab_range=lab_range, chroma_normalised=normalised)
    assert 0 < int(expected.sum()) < expected.size
    np.testing.assert_array_equal(mask, expected)
    np.testing.assert_array_equal(lightness, lab[..., 0])
