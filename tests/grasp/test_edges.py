"""Depth edges with missing-depth borders, and raw contact points (S2 §3, Fig. 6-7)."""

from __future__ import annotations

import numpy as np
import pytest

from gripsight.errors import InputError
from gripsight.grasp.edges import (
    contact_points,
    depth_edges,
    find_contact_points,
    find_depth_edges,
    valid_depth,
)

from .conftest import step_depth


def test_a_jump_above_one_centimetre_is_an_edge_on_both_sides() -> None:
    edges = find_depth_edges(step_depth(1.00, 1.02))
    assert edges[:, 14].all() and edges[:, 15].all()
    assert not edges[:, :14].any() and not edges[:, 16:].any()


def test_a_jump_below_the_threshold_is_no_edge() -> None:
    assert not find_depth_edges(step_depth(1.000, 1.008)).any()
    # ... and the threshold is the S2 default that can be changed.
    assert find_depth_edges(step_depth(1.000, 1.008), depth_threshold_m=0.005).any()


def test_diagonal_neighbours_count() -> None:
    depth = np.ones((5, 5), np.float32)
    depth[0, 0] = 1.5
    edges = find_depth_edges(depth)
    assert edges[1, 1] and edges[0, 0]
    assert edges.sum() == 4  # (0, 0) and its three neighbours


def test_a_smooth_slope_has_no_edges() -> None:
    # A table receding 5 mm per row: steep, but never a 1 cm leap between neighbours.
    rows = np.arange(100, dtype=np.float32)[:, None] * np.float32(0.005)
    depth = np.broadcast_to(0.8 + rows, (100, 60)).astype(np.float32)
    assert not find_depth_edges(depth).any()


@pytest.mark.parametrize("missing", [np.nan, 0.0])
def test_borders_of_missing_depth_are_edges_on_both_sides(missing: float) -> None:
    depth = np.full((30, 30), 1.0, np.float32)
    depth[10:20, 10:20] = missing
    edges = find_depth_edges(depth)
    ring_outside = np.zeros((30, 30), bool)
    ring_outside[9:21, 9:21] = True
    ring_outside[10:20, 10:20] = False
    ring_inside = np.zeros((30, 30), bool)
    ring_inside[10:20, 10:20] = True
    ring_inside[11:19, 11:19] = False
    assert np.array_equal(edges, ring_outside | ring_inside)
    assert not valid_depth(depth)[10:20, 10:20].any()


def test_nan_and_zero_give_the_same_edges() -> None:
    rng = np.random.default_rng(1)
    depth = (1.0 + 0.2 * (rng.random((40, 50)) > 0.7)).astype(np.float32)
    holes = rng.random((40, 50)) < 0.1
    with_nan, with_zero = depth.copy(), depth.copy()
    with_nan[holes], with_zero[holes] = np.nan, 0.0
    assert np.array_equal(find_depth_edges(with_nan), find_depth_edges(with_zero))


def test_image_borders_are_not_missing_depth() -> None:
    assert not find_depth_edges(np.full((8, 8), 0.7, np.float32)).any()


def test_contact_points_are_jumps_between_one_and_five_centimetres() -> None:
    near = find_contact_points(step_depth(1.00, 1.03), contact_radius_px=1)
    assert near[:, 14].all() and near[:, 15].all() and near.sum() == 2 * 20
    # An occlusion 20 cm deep is an edge but no contact; 5 mm is no edge at all.
    assert find_depth_edges(step_depth(1.00, 1.20)).any()
    assert not find_contact_points(step_depth(1.00, 1.20)).any()
    assert not find_contact_points(step_depth(1.000, 1.005)).any()


def test_contact_radius_bridges_a_column_without_depth() -> None:
    depth = step_depth(1.00, 1.03, column=16)
    depth[:, 15] = np.nan  # a one-pixel seam without depth between the two surfaces
    assert not find_contact_points(depth, contact_radius_px=1).any()
    bridged = find_contact_points(depth, contact_radius_px=2)
    assert bridged[:, 14].all() and bridged[:, 16].all()
    assert not bridged[:, 15].any()  # no depth, no contact point


def test_contacts_inside_a_box_match_the_whole_image() -> None:
    rng = np.random.default_rng(2)
    depth = (1.0 + 0.03 * (rng.random((40, 60)) > 0.5)).astype(np.float32)
    cues = depth_edges(depth)
    whole = contact_points(cues)
    box = (10, 5, 30, 20)
    part = contact_points(cues, box=box)
    assert np.array_equal(part[5:25, 10:40], whole[5:25, 10:40])
    part[5:25, 10:40] = False
    assert not part.any()


def test_inputs_are_not_changed() -> None:
    depth = step_depth(1.0, 1.03)
    depth[0, 0] = np.nan
    before = depth.copy()
    find_contact_points(depth)
    np.testing.assert_array_equal(depth, before)


@pytest.mark.parametrize(
    "depth, message",
    [
        (np.zeros((4, 4, 1), np.float32), r"expected an \(H, W\) array"),
        (np.zeros((4, 4), np.uint16), "expected a float array in metres, got uint16"),
        ([[1.0]], r"expected an \(H, W\) array"),
    ],
)
def test_bad_depth_is_refused(depth: object, message: str) -> None:
    with pytest.raises(InputError, match=message):
        find_depth_edges(depth)  # type: ignore[arg-type]


def test_bad_thresholds_are_refused() -> None:
    with pytest.raises(InputError, match="depth_threshold_m"):
        find_depth_edges(step_depth(1.0, 1.1), depth_threshold_m=0.0)
    with pytest.raises(InputError, match="contact_radius_px"):
        find_contact_points(step_depth(1.0, 1.1), contact_radius_px=0)


def _edges_by_definition(depth: np.ndarray, threshold_m: float) -> np.ndarray:
    """Edges pixel by pixel: a valid 8-neighbour more than the threshold away, or a
    3 x 3 window holding pixels with and without depth."""
    valid = np.isfinite(depth) & (depth > 0)
    height, width = depth.shape
    out = np.zeros_like(valid)
    for y in range(height):
        for x in range(width):
            window = (slice(max(y - 1, 0), y + 2), slice(max(x - 1, 0), x + 2))
            v = valid[window]
            if v.any() and not v.all():
                out[y, x] = True
            elif valid[y, x]:
                out[y, x] = bool((np.abs(depth[window][v] - depth[y, x]) > threshold_m).any())
    return out


def test_edges_match_their_definition_with_holes_zeros_and_infinities() -> None:
    rng = np.random.default_rng(7)
    for trial in range(6):
        depth = rng.uniform(0.40, 0.46, (30, 40)).astype(np.float32)
        depth[:, 20:] += 0.02 * trial
        depth[rng.random(depth.shape) < 0.08] = np.nan
        depth[rng.random(depth.shape) < 0.04] = 0.0
        depth[rng.random(depth.shape) < 0.02] = np.inf
        np.testing.assert_array_equal(
            depth_edges(depth, depth_threshold_m=0.01).edges, _edges_by_definition(depth, 0.01)
        )
