"""Tests of the simulated depth sensor: noise law, range, edge holes, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.typing import NDArray

from gripsight.errors import InputError
from gripsight.synthetic.physics.depth import (
    DepthSensorParams,
    apply_depth_model,
    linearise_depth_buffer,
)

H, W = 480, 640
#: No holes of any kind: only noise and range.
NOISE_ONLY = DepthSensorParams(edge_hole_fraction=0.0, speckle_fraction=0.0)


def _flat(depth_m: float, shape: tuple[int, int] = (H, W)) -> NDArray[np.float32]:
    return np.full(shape, depth_m, dtype=np.float32)


def _step(near_m: float = 0.6, far_m: float = 1.2) -> NDArray[np.float32]:
    """Left half at ``near_m``, right half at ``far_m``: one vertical depth edge."""
    depth = _flat(far_m)
    depth[:, : W // 2] = near_m
    return depth


# ------------------------------------------------------------------------------ noise


@pytest.mark.parametrize("depth_m", [0.5, 1.0, 2.0])
def test_noise_sd_follows_the_square_law(depth_m: float) -> None:
    params = DepthSensorParams()
    out = apply_depth_model(_flat(depth_m), np.random.default_rng(1), params)
    expected = params.noise_at_1m_m * depth_m**2
    measured = float(np.nanstd(out))
    assert measured == pytest.approx(expected, rel=0.15)
    assert float(np.nanmean(out)) == pytest.approx(depth_m, abs=4 * expected / np.sqrt(H * W))


def test_noise_ratio_between_half_and_one_metre_is_four() -> None:
    near = apply_depth_model(_flat(0.5), np.random.default_rng(2), NOISE_ONLY)
    far = apply_depth_model(_flat(1.0), np.random.default_rng(3), NOISE_ONLY)
    ratio = float(np.std(far)) / float(np.std(near))
    assert ratio == pytest.approx(4.0, rel=0.15)


def test_noise_is_gaussian_like() -> None:
    out = apply_depth_model(_flat(1.0), np.random.default_rng(4), NOISE_ONLY)
    z = (out.astype(np.float64) - 1.0) / NOISE_ONLY.noise_at_1m_m
    # Standard normal: 68.3 % within 1 sigma, 95.4 % within 2, 99.7 % within 3.
    assert np.mean(np.abs(z) < 1) == pytest.approx(0.683, abs=0.01)
    assert np.mean(np.abs(z) < 2) == pytest.approx(0.954, abs=0.005)
    assert np.mean(np.abs(z) < 3) == pytest.approx(0.9973, abs=0.002)


def test_zero_noise_returns_the_ideal_depth() -> None:
    params = dataclasses.replace(NOISE_ONLY, noise_at_1m_m=0.0)
    ideal = np.linspace(0.2, 2.5, H * W, dtype=np.float32).reshape(H, W)
    out = apply_depth_model(ideal, np.random.default_rng(0), params)
    np.testing.assert_array_equal(out, ideal)


# ------------------------------------------------------------------------------ range


def test_nothing_read_outside_the_range() -> None:
    params = DepthSensorParams()
    ideal = np.linspace(0.0, 5.0, H * W, dtype=np.float32).reshape(H, W)
    out = apply_depth_model(ideal, np.random.default_rng(5), params)
    read = np.isfinite(out)
    assert np.all(out[read] >= params.min_range_m)
    assert np.all(out[read] <= params.max_range_m)
    # Well outside the range nothing is read; well inside nearly everything is.
    assert not np.any(read[ideal < params.min_range_m - 0.01])
    assert not np.any(read[ideal > params.max_range_m + 0.1])
    inside = (ideal > 0.2) & (ideal < 2.8)
    assert np.mean(read[inside]) > 0.99


def test_custom_range_is_applied() -> None:
    params = dataclasses.replace(NOISE_ONLY, min_range_m=0.5, max_range_m=1.0)
    ideal = np.tile(np.array([0.3, 0.7, 1.5], dtype=np.float32), (10, 10))
    out = apply_depth_model(ideal, np.random.default_rng(6), params)
    assert np.all(np.isnan(out[:, 0::3]))
    assert np.all(np.isfinite(out[:, 1::3]))
    assert np.all(np.isnan(out[:, 2::3]))


def test_no_surface_stays_no_reading() -> None:
    ideal = _flat(1.0, (40, 50))
    ideal[5:10, 5:10] = np.nan
    ideal[20:25, 20:25] = np.inf
    ideal[30:35, 30:35] = -np.inf
    out = apply_depth_model(ideal, np.random.default_rng(7), NOISE_ONLY)
    assert np.all(np.isnan(out[~np.isfinite(ideal)]))
    assert np.all(np.isfinite(out[np.isfinite(ideal)]))


# ------------------------------------------------------------------------------ holes


def test_holes_along_a_depth_step_only_near_it() -> None:
    params = dataclasses.replace(DepthSensorParams(), speckle_fraction=0.0)
    out = apply_depth_model(_step(), np.random.default_rng(8), params)
    holes = np.isnan(out)
    cols = np.nonzero(holes.any(axis=0))[0]
    # Edge pixels are columns W/2 - 1 and W/2; holes grow edge_hole_px around them.
    reach = params.edge_hole_px
    assert cols.min() >= W // 2 - 1 - reach
    assert cols.max() <= W // 2 + reach
    # Half the edge pixels seed holes, grown by 2 px: a nearly solid band at the step.
    assert np.mean(holes[:, W // 2 - 1 : W // 2 + 1]) > 0.9


def test_edge_hole_fraction_of_edge_pixels() -> None:
    params = DepthSensorParams(edge_hole_px=0, edge_hole_fraction=0.3, speckle_fraction=0.0)
    out = apply_depth_model(_step(), np.random.default_rng(15), params)
    holes = np.isnan(out)
    assert np.mean(holes[:, W // 2 - 1 : W // 2 + 1]) == pytest.approx(0.3, abs=0.05)
    assert holes.sum() == holes[:, W // 2 - 1 : W // 2 + 1].sum()


def test_small_step_is_not_an_edge() -> None:
    params = dataclasses.replace(DepthSensorParams(), speckle_fraction=0.0)
    ideal = _step(near_m=1.0, far_m=1.0 + params.edge_jump_m / 2)
    out = apply_depth_model(ideal, np.random.default_rng(9), params)
    assert not np.any(np.isnan(out))


def test_holes_around_an_object_against_empty_space() -> None:
    params = dataclasses.replace(DepthSensorParams(), speckle_fraction=0.0)
    ideal = np.full((200, 200), np.nan, dtype=np.float32)
    ideal[50:150, 50:150] = 0.8
    out = apply_depth_model(ideal, np.random.default_rng(10), params)
    object_holes = np.isnan(out[50:150, 50:150])
    assert object_holes[0, :].mean() > 0.5  # the top border row
    assert not np.any(object_holes[10:90, 10:90])  # the inside, away from the border


def test_flat_plane_has_only_speckle() -> None:
    params = DepthSensorParams()
    out = apply_depth_model(_flat(1.0), np.random.default_rng(11), params)
    missing = float(np.mean(np.isnan(out)))
    # Speckles are isolated: binomial count, no growth.
    assert missing == pytest.approx(params.speckle_fraction, rel=0.15)
    none = apply_depth_model(_flat(1.0), np.random.default_rng(11), NOISE_ONLY)
    assert not np.any(np.isnan(none))


def test_zero_edge_growth_holes_only_on_edge_pixels() -> None:
    params = DepthSensorParams(edge_hole_px=0, edge_hole_fraction=1.0, speckle_fraction=0.0)
    out = apply_depth_model(_step(), np.random.default_rng(12), params)
    expected = np.zeros((H, W), dtype=bool)
    expected[:, W // 2 - 1 : W // 2 + 1] = True
    np.testing.assert_array_equal(np.isnan(out), expected)


# ------------------------------------------------------------------------------ determinism


def test_same_seed_same_image_other_seed_other_image() -> None:
    ideal = _step()
    a = apply_depth_model(ideal, np.random.default_rng(123))
    b = apply_depth_model(ideal, np.random.default_rng(123))
    c = apply_depth_model(ideal, np.random.default_rng(124))
    np.testing.assert_array_equal(a, b)  # NaN positions equal too
    assert not np.array_equal(np.isnan(a), np.isnan(c))
    both = np.isfinite(a) & np.isfinite(c)
    assert np.mean(a[both] != c[both]) > 0.9


def test_output_dtype_and_input_untouched() -> None:
    ideal = _step().astype(np.float64)
    before = ideal.copy()
    out = apply_depth_model(ideal, np.random.default_rng(13))
    assert out.dtype == np.float32 and out.shape == ideal.shape
    np.testing.assert_array_equal(ideal, before)


def test_empty_image() -> None:
    out = apply_depth_model(np.zeros((0, 5)), np.random.default_rng(0))
    assert out.shape == (0, 5) and out.dtype == np.float32


# ------------------------------------------------------------------------------ errors


@pytest.mark.parametrize("shape", [(10,), (4, 5, 1), (2, 3, 4)])
def test_non_2d_input_raises(shape: tuple[int, ...]) -> None:
    with pytest.raises(InputError, match=r"depth_m: expected shape \(H, W\)"):
        apply_depth_model(np.ones(shape), np.random.default_rng(0))


def test_integer_input_raises() -> None:
    with pytest.raises(InputError, match="depth_m: expected a floating-point dtype"):
        apply_depth_model(np.ones((4, 4), dtype=np.uint16), np.random.default_rng(0))


def test_bad_rng_and_params_raise() -> None:
    with pytest.raises(InputError, match="rng: expected numpy.random.Generator"):
        apply_depth_model(_flat(1.0, (4, 4)), 0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="params: expected DepthSensorParams"):
        apply_depth_model(_flat(1.0, (4, 4)), np.random.default_rng(0), {})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("min_range_m", -1, "simulate.depth.min_range_m: expected >= 0, got -1"),
        ("max_range_m", -0.5, "simulate.depth.max_range_m: expected >= 0, got -0.5"),
        ("noise_at_1m_m", -0.001, "simulate.depth.noise_at_1m_m: expected >= 0"),
        ("noise_at_1m_m", float("nan"), "simulate.depth.noise_at_1m_m: expected >= 0"),
        ("edge_jump_m", -0.02, "simulate.depth.edge_jump_m: expected >= 0"),
        ("edge_hole_px", -1, "simulate.depth.edge_hole_px: expected >= 0, got -1"),
        ("edge_hole_px", 1.5, "simulate.depth.edge_hole_px: expected an integer"),
        ("edge_hole_fraction", 1.5, r"simulate.depth.edge_hole_fraction: expected in \[0, 1\]"),
        ("edge_hole_fraction", -0.1, r"simulate.depth.edge_hole_fraction: expected in \[0, 1\]"),
        ("speckle_fraction", 2.0, r"simulate.depth.speckle_fraction: expected in \[0, 1\]"),
        ("speckle_fraction", "a", "simulate.depth.speckle_fraction: expected a number"),
    ],
)
def test_params_validation(field: str, value: object, message: str) -> None:
    with pytest.raises(InputError, match=message):
        DepthSensorParams(**{field: value})  # type: ignore[arg-type]


def test_min_range_must_be_below_max_range() -> None:
    with pytest.raises(InputError, match="simulate.depth.min_range_m: expected < max_range_m"):
        DepthSensorParams(min_range_m=2.0, max_range_m=1.0)
    with pytest.raises(InputError, match="simulate.depth.min_range_m"):
        DepthSensorParams(min_range_m=1.0, max_range_m=1.0)


def test_params_error_is_one_line() -> None:
    with pytest.raises(InputError) as info:
        DepthSensorParams(min_range_m=-1)
    assert str(info.value) == "simulate.depth.min_range_m: expected >= 0, got -1"


# ------------------------------------------------------------------------------ depth buffer


def _buffer_from_depth(
    depth_m: NDArray[np.float64], near_m: float, far_m: float
) -> NDArray[np.float64]:
    """The inverse of the linearisation: the OpenGL depth buffer value of a depth."""
    return far_m * (depth_m - near_m) / (depth_m * (far_m - near_m))


@pytest.mark.parametrize(("near_m", "far_m"), [(0.01, 10.0), (0.1, 3.0), (0.5, 100.0)])
def test_linearise_round_trips_a_known_depth(near_m: float, far_m: float) -> None:
    depth = np.geomspace(near_m, far_m * 0.99, 500).reshape(20, 25)
    buffer = _buffer_from_depth(depth, near_m, far_m)
    assert buffer.min() >= 0.0 and buffer.max() < 1.0
    out = linearise_depth_buffer(buffer, near_m, far_m)
    assert out.dtype == np.float32 and out.shape == depth.shape
    np.testing.assert_allclose(out, depth, rtol=1e-6)


def test_linearise_ends_and_far_plane() -> None:
    out = linearise_depth_buffer(np.array([0.0, 1.0, 0.5], dtype=np.float32), 0.1, 10.0)
    assert out[0] == pytest.approx(0.1)
    assert np.isnan(out[1])
    # b = 0.5: 10 * 0.1 / (10 - 9.9 * 0.5) = 1 / 5.05.
    assert out[2] == pytest.approx(1.0 / 5.05, rel=1e-6)


def test_linearise_bad_values_become_nan() -> None:
    out = linearise_depth_buffer(np.array([-0.1, 1.5, np.nan, np.inf]), 0.1, 10.0)
    assert np.all(np.isnan(out))


def test_linearised_buffer_feeds_the_sensor_model() -> None:
    near_m, far_m = 0.01, 10.0
    depth = _step(0.4, 0.9).astype(np.float64)
    buffer = _buffer_from_depth(depth, near_m, far_m).astype(np.float32)
    buffer[:10] = 1.0  # nothing drawn in the top rows
    metric = linearise_depth_buffer(buffer, near_m, far_m)
    out = apply_depth_model(metric, np.random.default_rng(14), NOISE_ONLY)
    assert np.all(np.isnan(out[:10]))
    np.testing.assert_allclose(np.nanmean(out[20:, : W // 2]), 0.4, atol=1e-4)


@pytest.mark.parametrize(
    ("near_m", "far_m", "message"),
    [
        (0.0, 10.0, "near_m: expected a positive number"),
        (-1.0, 10.0, "near_m: expected a positive number"),
        (0.1, float("inf"), "far_m: expected a positive number"),
        (2.0, 1.0, "near_m: expected < far_m"),
        (1.0, 1.0, "near_m: expected < far_m"),
    ],
)
def test_linearise_bad_planes_raise(near_m: float, far_m: float, message: str) -> None:
    with pytest.raises(InputError, match=message):
        linearise_depth_buffer(np.zeros((2, 2)), near_m, far_m)
