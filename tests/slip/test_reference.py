"""The wrist-camera detector (slip.method = "reference"): geometry, cues, settling."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator

import cv2
import numpy as np
import pytest

from gripsight.config import ReferenceParams, SlipParams, preset_config
from gripsight.events import SlipEvent
from gripsight.frames import Frame, GripperState, Intrinsics
from gripsight.slip.detector import SlipDetector
from gripsight.slip.reference import (
    ReferenceSlipDetector,
    Settling,
    _sample_index,
    chromaticity,
    depth_cue_pixels,
    depth_patch_shift_mm,
    depth_shift_mm,
    fill_near_holes,
    find_object_geometry,
    fit_support_plane,
    measure_displacement,
    normalise_brightness,
    run_shift_px,
    see_through_hole,
    slip_detector_for,
    smooth_depth,
    top_edge_column_shifts,
    top_edge_rows,
    top_edge_shift_px,
)
from gripsight.synthetic.grasp import GraspScene, SyntheticGraspSource, demo_scene

K = Intrinsics(width=320, height=240, fx=300.0, fy=300.0, cx=160.0, cy=120.0)


def table_and_box(
    *, box_rows: slice = slice(40, 133), tilt: float = 0.6, height_m: float = 0.12
) -> np.ndarray:
    """Depth of a table plane seen from above at an angle, a box standing on it in the
    middle (its face at 0.2 m, down to the row where the table is at 0.2 m), and nothing
    beyond 1 m (far wall)."""
    h, w = K.height, K.width
    v = (np.arange(h, dtype=np.float32)[:, None] - K.cy) / K.fy
    # The plane y*cos + z*sin = d, seen at a downward tilt: nearer at the image bottom.
    d, c, s = height_m, np.cos(tilt), np.sin(tilt)
    with np.errstate(divide="ignore"):
        z = d / (v * c + s)
    depth = np.broadcast_to(np.where((z > 0) & (z < 1.0), z, 0.0), (h, w)).astype(np.float32)
    depth = depth.copy()
    depth[box_rows, 120:200] = 0.2  # the box's front face, between the fingers
    return depth


def test_the_support_plane_is_found_among_outliers() -> None:
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.2, 0.2, size=(400, 2))
    z = 0.5 + 0.3 * xy[:, 0] - 0.1 * xy[:, 1] + rng.normal(0, 0.002, 400)
    pts = np.column_stack([xy, z]).astype(np.float32)
    pts[:80] = rng.uniform(0.0, 0.3, size=(80, 3))  # outliers
    plane = fit_support_plane(pts, tolerance_m=0.01, min_inliers=0.5)
    assert plane is not None
    n = np.asarray(plane.normal)
    expected = np.array([0.3, -0.1, -1.0]) / np.linalg.norm([0.3, -0.1, -1.0])
    assert abs(abs(float(n @ expected)) - 1.0) < 1e-3
    assert plane.offset_m > 0  # the camera on the positive side
    assert 0.75 < plane.inlier_fraction < 0.85
    assert fit_support_plane(pts[:80], tolerance_m=0.001, min_inliers=0.9) is None


def test_the_table_never_joins_the_object() -> None:
    depth = table_and_box()
    found = find_object_geometry(depth, K)
    assert found.mask is not None and found.plane is not None
    box = np.zeros_like(found.mask)
    box[40:133, 120:200] = True
    assert (found.mask & ~box).sum() < 0.02 * box.sum()  # no table
    # Only the strip within plane_tolerance_m of the table is cut from its base.
    assert (found.mask & box).sum() > 0.7 * box.sum()
    assert found.depth_m == pytest.approx(0.2)


def test_the_palm_along_the_image_bottom_is_not_taken_for_the_object() -> None:
    # A palm block at 8 cm across the whole gap band at the image bottom, bigger in the
    # band than the object standing above it, 20 cm away, between the fingers.
    depth = np.zeros((K.height, K.width), np.float32)
    depth[140:, 60:260] = 0.08
    depth[40:140, 140:180] = 0.2
    found = find_object_geometry(depth, K, params=ReferenceParams(mask_step_px=1))
    assert found.mask is not None
    assert found.depth_m == pytest.approx(0.2)
    assert found.mask[40:138, 142:178].all() and not found.mask[150:, :].any()
    # Nothing above it in the gap: the near surface along the bottom is the object.
    alone = np.zeros_like(depth)
    alone[140:, 60:260] = 0.08
    found = find_object_geometry(alone, K, params=ReferenceParams(mask_step_px=1))
    assert found.depth_m == pytest.approx(0.08)


def test_the_palm_is_found_through_depth_holes_and_only_under_the_object() -> None:
    params = ReferenceParams(mask_step_px=1)
    # Speckle: every 40th pixel of the palm's bottom row has no reading.
    depth = np.zeros((K.height, K.width), np.float32)
    depth[140:, 60:260] = 0.08
    depth[40:140, 140:180] = 0.2
    depth[-1, 60:260:40] = 0.0
    found = find_object_geometry(depth, K, params=params)
    assert found.depth_m == pytest.approx(0.2)
    # A farther surface beside the palm's narrower top (the table at its side, in the
    # gap band), not above it, is not the object: the palm with the object on it is.
    beside = np.zeros_like(depth)
    beside[220:, 60:260] = 0.08  # the palm's base along the bottom
    beside[60:220, 130:190] = 0.08  # its top and the object on it: one near surface
    beside[80:215, 113:125] = 0.3  # the table at its side
    found = find_object_geometry(beside, K, params=params)
    assert found.depth_m == pytest.approx(0.08)


def test_a_palm_that_stops_short_of_the_image_bottom_is_found() -> None:
    # A camera tilted down sees the table below the palm: the palm block's lowest row
    # is 12 rows (5 %) above the image bottom. The object standing on it (a row of
    # missing readings along the depth edge between them, as a stereo camera leaves) is
    # taken; a surface above that does not touch the palm is not.
    params = ReferenceParams(mask_step_px=1)
    depth = np.zeros((K.height, K.width), np.float32)
    depth[228:, :] = 0.35  # the table below the palm, beyond a depth step
    depth[140:228, 60:260] = 0.08
    depth[40:139, 140:180] = 0.2
    depth[139, 140:180] = np.nan
    found = find_object_geometry(depth, K, params=params)
    assert found.mask is not None and found.depth_m == pytest.approx(0.2)
    assert found.mask[40:138, 142:178].all() and not found.mask[150:, :].any()
    # On the image bottom's palm, the object is taken as before.
    down = depth.copy()
    down[228:, 60:260] = 0.08
    assert find_object_geometry(down, K, params=params).depth_m == pytest.approx(0.2)
    apart = depth.copy()
    apart[134:140, 140:180] = np.nan  # 6 rows between the object and the palm
    found = find_object_geometry(apart, K, params=params)
    assert found.depth_m == pytest.approx(0.08)
    # Higher than a tenth of the image above the bottom, the block is not a palm.
    high = np.zeros_like(depth)
    high[200:, :] = 0.35
    high[112:200, 60:260] = 0.08
    high[12:111, 140:180] = 0.2
    high[111, 140:180] = np.nan
    found = find_object_geometry(high, K, params=params)
    assert found.depth_m == pytest.approx(0.08)


def test_a_face_filling_the_gap_is_not_taken_for_the_support() -> None:
    # No table: the object's flat face is the largest plane; it must stay the object.
    depth = np.zeros((K.height, K.width), np.float32)
    depth[20:240, 60:260] = 0.25
    found = find_object_geometry(depth, K)
    assert found.mask is not None and found.mask.sum() > 0.9 * 220 * 200


def test_a_plane_cutting_through_the_object_is_not_its_support() -> None:
    # A slanted face (45 degrees, a bar or arm beside the object) fills the view outside
    # the gap; its plane runs through the middle of the box's face at 0.2 m.
    params = ReferenceParams(mask_step_px=1)
    u = (np.arange(K.width, dtype=np.float32) - K.cx) / K.fx
    depth = np.zeros((K.height, K.width), np.float32)
    outside = np.r_[:110, 210 : K.width]
    depth[:200, outside] = (0.2 / (1.0 - u[outside]))[None, :]
    box = np.zeros(depth.shape, dtype=bool)
    box[40:133, 120:200] = True
    depth[box] = 0.2
    # Before the reference, the face is taken for the support and cuts the box in two.
    taken = find_object_geometry(depth, K, params=params)
    assert taken.plane is not None and taken.mask is not None
    assert (taken.mask & box).sum() < 0.6 * box.sum()
    # Following the object, the face holds most of it: no support, none of it is cut.
    found = find_object_geometry(depth, K, params=params, follow=box)
    assert found.plane is None and found.mask is not None
    assert found.mask[box].all()
    off = find_object_geometry(
        depth, K, params=dataclasses.replace(params, support_max_cut=1.0), follow=box
    )
    assert off.plane is not None
    # A table under the box holds none of the box as found on it, and stays the support.
    table = table_and_box()
    first = find_object_geometry(table, K)
    on_table = find_object_geometry(table, K, follow=first.mask)
    assert on_table.plane is not None and on_table.plane == first.plane


def test_frames_without_usable_depth_are_refused_with_a_reason() -> None:
    none = find_object_geometry(np.zeros((K.height, K.width), np.float32), K)
    assert none.mask is None and none.reason == "no depth readings"
    far = find_object_geometry(np.full((K.height, K.width), 2.0, np.float32), K)
    assert far.mask is None and far.reason == "nothing within 0.6 m"


def test_brightness_normalising_cancels_a_change_of_light() -> None:
    rng = np.random.default_rng(1)
    grey = rng.integers(40, 200, size=(60, 80)).astype(np.uint8)
    mask = np.ones(grey.shape, bool)
    dim = (grey.astype(np.float32) * 0.6 + 5).astype(np.uint8)
    a, b = normalise_brightness(grey, mask), normalise_brightness(dim, mask)
    assert np.abs(a.astype(int) - b.astype(int)).mean() < 1.5
    assert np.abs(grey.astype(int) - dim.astype(int)).mean() > 30


def test_the_top_edge_shift_is_measured_in_pixels() -> None:
    ref = np.zeros((120, 160), bool)
    ref[30:120, 50:110] = True  # cut by the image bottom
    columns = slice(40, 120)
    rows = top_edge_rows(ref, columns)
    assert top_edge_shift_px(rows, ref, columns) == pytest.approx(0.0)
    down = np.zeros_like(ref)
    down[36:120, 50:110] = True  # slid down by 6 px
    assert top_edge_shift_px(rows, down, columns) == pytest.approx(6.0)
    # Something passing over a few columns moves only those: the majority still.
    passing = ref.copy()
    passing[5:30, 50:60] = True
    assert top_edge_shift_px(rows, passing, columns) == pytest.approx(0.0)


def test_a_piece_apart_above_the_object_is_not_its_top_edge() -> None:
    ref = np.zeros((120, 160), bool)
    ref[30:120, 50:110] = True
    columns = slice(40, 120)
    rows = top_edge_rows(ref, columns)
    line = np.zeros_like(ref)
    line[10:14, :] = True  # a line of missing readings, joined to the mask elsewhere
    for top, expected in ((30, 30), (36, 36), (24, 24)):  # still, slid down, slid up
        now = line.copy()
        now[top:120, 50:110] = True
        edge = top_edge_rows(now, columns, from_rows=rows)
        assert np.all(edge[10:70] == expected)
        assert np.all(top_edge_rows(now, columns)[10:70] == 10)  # the first row
    # Columns the reference had no edge in take the first row; a run from the image
    # top is a cut.
    now = line.copy()
    now[30:120, 50:110] = True
    now[0:60, 100:110] = True
    edge = top_edge_rows(now, columns, from_rows=rows)
    assert np.all(edge[0:10] == 10) and np.all(np.isnan(edge[60:70]))


def test_the_top_edge_is_found_at_full_resolution_from_a_coarse_mask() -> None:
    # The object's face at 0.25 m from row 33 (odd), the background at 0.6 m above; the
    # mask, found on every second pixel, starts at row 34.
    depth = np.full((120, 160), 0.6, np.float32)
    depth[33:, 50:110] = 0.25
    mask = np.zeros((120, 160), bool)
    mask[34:, 50:110] = True
    columns = slice(40, 120)
    coarse = top_edge_rows(mask, columns)
    fine = top_edge_rows(mask, columns, depth_m=depth, refine_px=2)
    inside = np.isfinite(coarse)
    assert np.all(coarse[inside] == 34) and np.all(fine[inside] == 33)
    assert np.array_equal(np.isfinite(fine), inside)
    # A hole just above the edge and one in the face itself change nothing.
    depth[32, 60:70] = 0.0
    depth[33, 80:90] = 0.0
    holed = top_edge_rows(mask, columns, depth_m=depth, refine_px=2)
    assert np.all(holed[20:30] == 33) and np.all(holed[40:50] == 34)
    # A slide of one pixel is seen as one pixel, not as zero or two.
    slid = depth.copy()
    slid[33, 50:110] = 0.6
    assert top_edge_shift_px(fine, mask, columns, depth_m=slid, refine_px=2) == 1.0


def one_surface_with_the_palm(object_top_row: int) -> np.ndarray:
    """A palm 0.1 m away along the image bottom (60 % of the width), rising in one
    surface (a ramp: the fingers' faces) to a plain object 0.3 m away whose top edge is
    at ``object_top_row``; a far wall (0.9 m) around them."""
    depth = np.full((K.height, K.width), 0.9, np.float32)
    depth[160:, 64:256] = 0.1
    ramp = np.linspace(0.3, 0.1, 60, dtype=np.float32)
    depth[100:160, 120:200] = ramp[:, None]
    depth[object_top_row:100, 130:190] = 0.3
    return depth


@pytest.mark.parametrize("edge_depth, fires", [(True, True), (False, False)])
def test_the_outline_is_measured_at_the_edge_depth_not_the_palm(
    edge_depth: bool, fires: bool
) -> None:
    # The object slides 4 px down, 4 mm at 0.3 m; the mask's median depth is the
    # palm's (0.1 m), at which 4 px are 1.3 mm, under the 2 mm threshold.
    params = SlipParams()
    params = dataclasses.replace(
        params,
        reference=dataclasses.replace(params.reference, outline_edge_depth=edge_depth),
    )
    detector = ReferenceSlipDetector(params, intrinsics=K)
    grey = np.full((K.height, K.width, 3), 128, np.uint8)
    out = []
    for i in range(16):
        depth = one_surface_with_the_palm(40 if i < 8 else 44)
        out.append(detector.update(Frame(grey, depth, i / 30.0, i)))
    assert all(e.valid for e in out[3:]) and not any(e.slip for e in out[:8])
    assert any(e.slip for e in out[8:]) == fires
    if fires:
        assert max(e.displacement_mm or 0.0 for e in out) == pytest.approx(4.0, abs=0.5)


def test_the_flow_score_is_lateral_and_a_sloped_surface_adds_no_depth() -> None:
    """A textured surface that slopes steeply away (a cylinder's flank), shifted 1 px
    across the image: the flow reads about a pixel, 0.67 mm at 0.2 m; the depth at the
    pixels it matched differs by 10 mm, which the previous score added."""
    rng = np.random.default_rng(3)
    h, w = K.height, K.width
    grey = np.asarray(
        cv2.GaussianBlur(rng.integers(0, 255, size=(h, w)).astype(np.uint8), (0, 0), 1.5)
    )
    grey = cv2.normalize(grey, None, 0, 255, cv2.NORM_MINMAX)
    moved = np.roll(grey, 1, axis=1)
    slope = (0.2 + 0.01 * (np.arange(w, dtype=np.float32) - 160))[None, :]  # 10 mm a px
    depth = np.broadcast_to(slope, (h, w)).astype(np.float32).copy()
    mask = np.zeros((h, w), bool)
    mask[80:160, 140:180] = True
    index = np.flatnonzero(mask)
    box = (100, 40, 120, 160)
    params = ReferenceParams()
    now, _ = measure_displacement(grey, depth, index, moved, depth, box, K, params=params)
    assert now.image_px == pytest.approx(1.0, abs=0.2)
    assert now.depth_mm == pytest.approx(10.0, abs=1.0)
    assert now.majority_mm == pytest.approx(0.67, abs=0.15)
    legacy = dataclasses.replace(params, flow_depth_change=True)
    before, _ = measure_displacement(grey, depth, index, moved, depth, box, K, params=legacy)
    assert before.majority_mm == pytest.approx(np.hypot(0.67, 10.0), abs=1.0)


def fingers_and_object(object_top: int) -> np.ndarray:
    """Two wide static fingers (top at row 40) and, between them, a narrow object whose
    top edge is at ``object_top``: the object holds 20 of the gap's 80 columns."""
    mask = np.zeros((120, 160), bool)
    mask[40:, 40:70] = True
    mask[40:, 90:120] = True
    mask[object_top:, 70:90] = True
    return mask


def test_a_narrow_object_sliding_beside_static_fingers_moves_a_run_of_columns() -> None:
    columns = slice(40, 120)
    depth = np.full((120, 160), 0.2, np.float32)
    ref = fingers_and_object(20)
    rows = top_edge_rows(ref, columns)
    slid = fingers_and_object(32)  # the object slid down 12 px, the fingers did not
    # The fingers hold the majority of the columns, so the majority sees nothing ...
    assert top_edge_shift_px(rows, slid, columns) == pytest.approx(0.0)
    # ... while the object's 20 columns all moved by 12 px.
    shifts = top_edge_column_shifts(rows, slid, columns, depth, 0.17)
    assert run_shift_px([shifts, shifts], 15) == pytest.approx(12.0)
    # A run wider than the object is not held by it.
    assert run_shift_px([shifts], 25) == pytest.approx(0.0)
    # Up is a shift too.
    up = top_edge_column_shifts(rows, fingers_and_object(10), columns, depth, 0.17)
    assert run_shift_px([up], 15) == pytest.approx(10.0)


def test_something_in_front_of_the_edge_abstains_and_a_passing_bar_does_not_last() -> None:
    columns = slice(40, 120)
    ref = fingers_and_object(20)
    rows = top_edge_rows(ref, columns)
    depth = np.full((120, 160), 0.2, np.float32)
    # A bar nearer than the object joins the mask over the object's columns.
    bar = ref.copy()
    bar[2:, 70:90] = True
    near = depth.copy()
    near[:, 70:90] = 0.1
    assert np.isnan(top_edge_column_shifts(rows, bar, columns, near, 0.17)[30:50]).all()
    # At the object's depth it cannot be told from the object by depth; but it moves
    # on, so the same columns do not hold the shift on two frames.
    here = top_edge_column_shifts(rows, bar, columns, depth, 0.17)
    assert run_shift_px([here], 15) == pytest.approx(18.0)
    moved_on = ref.copy()
    moved_on[2:, 95:115] = True
    there = top_edge_column_shifts(rows, moved_on, columns, depth, 0.17)
    assert run_shift_px([here, there], 15) == pytest.approx(0.0)


def test_a_part_of_one_surface_that_moves_is_found_by_its_depth_patch() -> None:
    # The palm and fingers (static) and a plain object are one surface at 0.2 m; the
    # object's part, a quarter of the mask, comes 4 mm nearer.
    ref = np.full((120, 160), 0.2, np.float32)
    mask = np.zeros(ref.shape, bool)
    mask[20:120, 0:160] = True
    now = ref.copy()
    now[30:80, 50:110] -= 0.004
    index = np.flatnonzero(mask)
    assert depth_shift_mm(ref, now, index) == pytest.approx(0.0)  # outvoted
    kw = dict(min_side_cells=10, step_px=2, min_change_mm=1.0)
    assert depth_patch_shift_mm(ref, now, mask, **kw) == pytest.approx(4.0, abs=1e-3)
    # A patch of 5 x 5 cells holds no 10 x 10 square (the one above has 25 x 30): none.
    small = ref.copy()
    small[30:40, 50:60] -= 0.004
    assert depth_patch_shift_mm(ref, small, mask, **kw) == 0.0
    # Where the image changed (a bar at about the object's depth passing in front),
    # the cells are left out.
    changed = np.ones((60, 80), bool)
    changed[15:40, 25:55] = False
    assert depth_patch_shift_mm(ref, now, mask, same_look=changed, **kw) == 0.0
    # Something nearer than occlusion_m is in front, not the object.
    front = ref.copy()
    front[30:80, 50:110] = 0.15
    assert depth_patch_shift_mm(ref, front, mask, **kw) == 0.0
    # Changes of opposite signs are two patches, each measured on its own.
    both = now.copy()
    both[85:115, 10:150] += 0.003
    assert depth_patch_shift_mm(ref, both, mask, **kw) == pytest.approx(4.0, abs=1e-3)


def test_the_depth_smoothed_in_a_box_is_the_whole_frames_there() -> None:
    # Readings with holes (no reading: 0), boxes inside, on and across the frame's edges.
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.15, 0.6, (60, 80)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = 0.0
    whole = smooth_depth(depth)
    assert not np.allclose(whole, depth)  # it smooths
    for x, y, w, h in ((10, 12, 30, 20), (0, 0, 5, 7), (61, 40, 19, 20), (0, 30, 80, 1)):
        boxed = smooth_depth(depth, box=(x, y, w, h))
        np.testing.assert_array_equal(boxed[y : y + h, x : x + w], whole[y : y + h, x : x + w])
        outside = np.ones(depth.shape, bool)
        outside[y : y + h, x : x + w] = False
        assert not boxed[outside].any()


def test_the_depth_majority_counts_only_pixels_that_look_as_before() -> None:
    ref = np.full((60, 80), 0.2, np.float32)
    index = np.arange(ref.size)
    # A bar 15 mm in front (less than occlusion_m) over three quarters of the object.
    now = ref.copy()
    now[:, :60] -= 0.015
    assert depth_shift_mm(ref, now, index) == pytest.approx(15.0, abs=1e-3)
    looks_alike = np.ones(ref.shape, bool)
    looks_alike[:, :60] = False  # where the bar is, the image changed
    assert depth_shift_mm(ref, now, index, same_look=looks_alike.ravel()) == 0.0
    # A plain object that comes 5 mm nearer looks the same: it still counts.
    nearer = ref - np.float32(0.005)
    same = np.ones(ref.size, bool)
    assert depth_shift_mm(ref, nearer, index, same_look=same) == pytest.approx(5.0, abs=1e-3)


def test_the_look_is_compared_in_chromaticity_and_normalised_brightness() -> None:
    rng = np.random.default_rng(2)
    green = np.zeros((40, 40, 3), np.uint8)
    green[...] = (40, 160, 40)
    green = np.clip(green + rng.normal(0, 2, green.shape), 0, 255).astype(np.uint8)
    chroma = chromaticity(green)
    dim = (green * 0.6).astype(np.uint8)
    assert np.abs(chromaticity(dim) - chroma).max() < 0.03  # the light dimmed
    teal = np.zeros_like(green)
    teal[...] = (20, 130, 130)  # about as bright as the green
    assert np.abs(chromaticity(teal) - chroma).max() > 0.15


def test_settling_waits_for_the_closure_to_stop() -> None:
    settle = Settling(ReferenceParams(settle_frames=3, settle_tolerance=0.002))
    mask = np.ones((4, 4), bool)
    closures = [0.0, 0.1, 0.3, 0.5, 0.6, 0.6, 0.6, 0.6, 0.9]
    states = [settle.update(c, mask) for c in closures]
    assert states == [False] * 7 + [True, True]  # settled 3 frames after the closure stopped
    assert not Settling().update(0.0, mask)  # an open gripper never settles


def test_settling_without_readings_waits_for_a_still_mask() -> None:
    settle = Settling(ReferenceParams(settle_frames=2, settle_iou=0.9))
    a = np.zeros((20, 20), bool)
    a[5:15, 5:15] = True
    b = np.roll(a, 5, axis=1)
    states = [settle.update(None, m) for m in (a, b, b, b)]
    assert states == [False, False, False, True]


def events(scene: GraspScene, change: Callable[[Frame], Frame] = lambda f: f) -> list[SlipEvent]:
    source = SyntheticGraspSource(scene)
    detector = ReferenceSlipDetector(SlipParams(), intrinsics=source.info.intrinsics)
    return [detector.update(change(frame)) for frame in source]


@pytest.fixture(scope="module")
def small() -> GraspScene:
    return dataclasses.replace(demo_scene(), width=320, height=240, frames=130)


def test_the_demo_slip_is_found_within_five_frames_and_the_lift_is_quiet(
    small: GraspScene,
) -> None:
    out = events(small)
    fired = [e.frame for e in out if e.slip]
    assert fired and 95 <= fired[0] <= 100
    held = events(dataclasses.replace(small, slip_onset_frame=None))
    valid = [e for e in held if e.valid]
    assert not any(e.slip for e in held)
    assert len(valid) > 100 and max(e.displacement_mm or 0.0 for e in valid) < 1.0
    # Before the closure settles nothing is judged.
    assert all(not e.valid and e.reason == "grasp not settled" for e in held[:10])


def test_a_plain_object_is_found_by_its_outline(small: GraspScene) -> None:
    plain = dataclasses.replace(small, object_textured=False)
    fired = [e.frame for e in events(plain) if e.slip]
    assert fired and 95 <= fired[0] <= 102
    still = dataclasses.replace(plain, slip_onset_frame=None)
    assert not any(e.slip for e in events(still))


def test_a_dimming_light_is_not_slip(small: GraspScene) -> None:
    def dim(frame: Frame) -> Frame:
        gain = max(0.5, 1.0 - 0.04 * max(0, frame.index - 50))
        return dataclasses.replace(frame, colour=(frame.colour * gain).astype(np.uint8))

    still = dataclasses.replace(small, slip_onset_frame=None)
    assert not any(e.slip for e in events(still, dim))


def test_a_bar_passing_just_in_front_of_a_held_object_is_not_slip(small: GraspScene) -> None:
    def bar(frame: Frame) -> Frame:
        # Frames 60-65: a blue bar 15 mm in front of everything near in the middle columns.
        if not 60 <= frame.index < 66 or frame.depth is None:
            return frame
        depth, colour = frame.depth.copy(), frame.colour.copy()
        cols = slice(int(frame.width * 0.3), int(frame.width * 0.7))
        near = np.zeros(depth.shape, bool)
        near[:, cols] = (depth[:, cols] > 0) & (depth[:, cols] < 0.25)
        depth[near] -= np.float32(0.015)
        colour[near] = (30, 30, 200)
        return dataclasses.replace(frame, colour=colour, depth=depth)

    still = dataclasses.replace(small, slip_onset_frame=None)
    assert not any(e.slip for e in events(still, bar))
    # Without the look, the bar reads as 15 mm of depth change.
    source = SyntheticGraspSource(still)
    params = SlipParams()
    blind = dataclasses.replace(
        params, reference=dataclasses.replace(params.reference, depth_look=False)
    )
    detector = ReferenceSlipDetector(blind, intrinsics=source.info.intrinsics)
    fired = [e.frame for e in (detector.update(bar(f)) for f in source) if e.slip]
    assert fired and 60 <= fired[0] <= 62


def test_without_gripper_readings_the_mask_settles_the_grasp(small: GraspScene) -> None:
    out = events(small, lambda f: dataclasses.replace(f, gripper=None))
    fired = [e.frame for e in out if e.slip]
    assert fired and 95 <= fired[0] <= 100
    assert not any(e.valid for e in out[:3])  # the mask has to stay still first


def test_an_object_that_leaves_the_gap_is_lost_and_reported(small: GraspScene) -> None:
    source = SyntheticGraspSource(dataclasses.replace(small, slip_onset_frame=None))
    detector = ReferenceSlipDetector(SlipParams(), intrinsics=source.info.intrinsics)
    out = []
    for frame in source:
        if frame.index >= 60:
            assert frame.depth is not None
            # The box is gone: where it was, the far background is seen.
            gone = np.where(frame.depth < 0.3, 0.9, frame.depth).astype(np.float32)
            frame = dataclasses.replace(frame, depth=gone)
        out.append(detector.update(frame))
    assert not any(e.slip for e in out[:60])
    # Reported from the second frame without it on (persist_frames = 2).
    assert all(e.valid and e.slip and e.reason == "object lost" for e in out[61:])


@pytest.mark.parametrize("change", [0.1, 0.0])
def test_fingers_closing_past_the_object_lose_it_whatever_the_camera_sees(
    small: GraspScene, change: float
) -> None:
    # A stable grasp whose fingers run on towards closed from frame 60, as a
    # force-limited gripper does when the object leaves them; the camera still sees it.
    source = SyntheticGraspSource(dataclasses.replace(small, slip_onset_frame=None))
    params = dataclasses.replace(
        SlipParams(),
        reference=dataclasses.replace(ReferenceParams(), closure_lost_change=change),
    )
    detector = ReferenceSlipDetector(params, intrinsics=source.info.intrinsics)
    out, settled = [], None
    for frame in source:
        assert frame.gripper is not None
        if frame.index >= 60:
            closure = min(1.0, frame.gripper.closure + 0.05 * (frame.index - 59))
            frame = dataclasses.replace(frame, gripper=GripperState(closure, closure))
        event = detector.update(frame)
        if settled is None and event.valid:
            settled = frame.index
        out.append(event)
    assert settled is not None and settled < 60
    assert not any(e.slip for e in out[:60])
    lost = [e.frame for e in out if e.reason == "fingers closed past the object"]
    if change > 0:
        # 0.05 a frame: past 0.1 on frame 62, reported from the next (persist_frames 2).
        assert lost[0] == 62 and all(e.slip for e in out[63:])
    else:
        assert not lost and not any(e.slip for e in out)


def test_a_surface_too_near_to_measure_is_the_object() -> None:
    # A D435 reads nothing nearer than its minimum range: the box and the fingers are
    # one hole reaching the image bottom, the table is measured around it.
    depth = table_and_box(height_m=0.3)  # the table 0.33 m away or more
    depth[60:240, 110:210] = 0.0  # the box, too near, down to the image bottom
    depth[5:8, :] = 0.0  # a thin line of missing readings along a far edge
    filled, near = fill_near_holes(depth)
    assert near[100:240, 115:205].all() and not near[5:8, :].any()
    assert filled[150, 160] == pytest.approx(ReferenceParams().hole_depth_m)
    found = find_object_geometry(filled, K, not_support=near)
    assert found.mask is not None
    assert found.mask[100:240, 115:205].mean() > 0.95
    assert found.mask[:, :100].sum() < 200  # not the table beside it
    plain = ReferenceParams(holes_as_near=False)
    assert not fill_near_holes(depth, params=plain)[1].any()



def blobby_hole(
    depth: np.ndarray, rows: slice, cols: slice, *, missing: float, behind_m: float, seed: int
) -> np.ndarray:
    """A transparent object's look to a stereo camera: inside ``rows, cols``, blobs (4 px
    at 320 wide, as ``gripsight simulate`` draws them at 8 px on 640) of missing depth
    over ``missing`` of the pixels, and between them what lies behind it, at
    ``behind_m``."""
    rng = np.random.default_rng(seed)
    h, w = depth[rows, cols].shape
    coarse = rng.random((max(2, h // 4), max(2, w // 4))).astype(np.float32)
    blobs = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR)
    out = depth.copy()
    out[rows, cols] = np.where(blobs < np.quantile(blobs, missing), 0.0, behind_m)
    return out


def test_a_transparent_objects_blobs_are_one_hole() -> None:
    # Down to the image bottom between the fingers, 70 % of the pixels missing in blobs,
    # the table read through the rest: closed, the blobs are one hole; only the missing
    # pixels are filled, the readings between them are kept.
    rows, cols = slice(90, 240), slice(120, 200)
    depth = blobby_hole(table_and_box(height_m=0.3), rows, cols, missing=0.7, behind_m=0.5,
                        seed=4)  # fmt: skip
    missing = ~(depth > 0)
    filled, near = fill_near_holes(depth)
    assert near[rows, cols].sum() > 0.5 * missing[rows, cols].sum()
    assert not near[:80, :].any()  # not the far wall's holes
    assert not (near & (depth > 0)).any()
    assert np.array_equal(filled[~near], depth[~near])
    # Without the closing only the few blobs joined to the bottom row count.
    _, open_only = fill_near_holes(depth, params=ReferenceParams(hole_close_px=0))
    assert open_only[rows, cols].sum() < 0.2 * missing[rows, cols].sum()


def test_a_hole_above_the_palm_is_near_and_a_far_edge_beside_it_is_not() -> None:
    # A palm across the image bottom (0.08 m) and a transparent object's hole above it in
    # the gap, not reaching the bottom: near.
    band = slice(112, 209)
    depth = table_and_box(height_m=0.3)
    depth[200:, :] = 0.08  # the palm
    depth[110:200, 130:190] = 0.0  # the hole, on the palm
    filled, near = fill_near_holes(depth, band=band)
    assert near[112:200, 132:188].all()
    assert filled[150, 160] == pytest.approx(ReferenceParams().hole_depth_m)
    apart = ReferenceParams(hole_beside_gripper=False)
    assert not fill_near_holes(depth, params=apart, band=band)[1].any()
    # Above a far surface (nothing near reaches the bottom) it is not.
    far = depth.copy()
    far[200:, :] = 0.4
    assert not fill_near_holes(far, band=band)[1].any()
    # An opaque object on the palm, and the line of missing readings along a far edge
    # (10 px thick) that touches its top and runs across the whole width: not near.
    edge = table_and_box(height_m=0.3)
    edge[200:, :] = 0.08
    edge[110:200, 130:190] = 0.12  # the object, measured
    edge[100:110, :] = 0.0
    assert not fill_near_holes(edge, band=band)[1].any()


def test_a_filled_hole_above_a_palm_is_the_object_whatever_its_stand_in_depth() -> None:
    # A gripper of one surface at 0.18 m (a palm along the bottom, narrower than the
    # image, and two fingers rising from it) and a transparent object's hole between
    # the fingers above it. Filled, the hole reads 0.15 m, nearer than the palm: it is
    # not compared with the palm's depth, it is the object.
    band = slice(112, 209)
    depth = table_and_box(box_rows=slice(0, 0), height_m=0.3)
    depth[160:, 60:260] = 0.18  # the palm
    depth[80:160, 60:100] = 0.18  # the fingers
    depth[80:160, 220:260] = 0.18
    depth[110:160, 130:190] = 0.0  # the hole
    filled, near = fill_near_holes(depth, band=band)
    assert near[112:160, 132:188].all()
    found = find_object_geometry(filled, K, not_support=near, filled=near)
    assert found.mask is not None
    assert found.mask[112:158, 132:188].mean() > 0.95
    assert not found.mask[165:, :].any()  # not the palm
    # Told nothing of the filling, the stand-in depth is compared: the palm is taken.
    palm = find_object_geometry(filled, K, not_support=near)
    assert palm.mask is not None and palm.mask[165:, 70:250].mean() > 0.9


def test_the_pieces_a_depth_step_splits_the_object_into_stay_the_object() -> None:
    # A box face at 0.2 m, followed from its mask: a column read through it (what lies
    # behind, 0.5 m) splits it in two; both halves are the object, the table is not.
    params = ReferenceParams(mask_step_px=1)
    depth = table_and_box()
    box = find_object_geometry(depth, K, params=params).mask
    assert box is not None
    depth[40:133, 158:162] = 0.5
    found = find_object_geometry(depth, K, params=params, follow=box)
    assert found.mask is not None
    left, right = box.copy(), box.copy()
    left[:, 156:] = False
    right[:, :164] = False
    assert found.mask[left].all() and found.mask[right].all()
    assert not found.mask[:, :100].any()


def test_a_speckled_objects_textured_pixels_vote_inside_the_object() -> None:
    # A speckle: a third of the object's pixels textured, scattered, and a small patch
    # textured throughout. The voters are the textured pixels 3 px inside the object,
    # not only those whose whole 7x7 square is textured (the patch's 16).
    rng = np.random.default_rng(2)
    box = np.zeros((K.height, K.width), dtype=bool)
    box[40:140, 100:220] = True
    textured = box & (rng.random(box.shape) < 1 / 3)
    textured[80:90, 150:160] = True  # and one small patch textured throughout
    index = _sample_index(textured, 10_000, 3, within=box)
    rows, cols = np.unravel_index(index, box.shape)
    inner = textured[43:137, 103:217].sum()
    assert index.size == inner
    assert rows.min() >= 43 and rows.max() < 137 and cols.min() >= 103 and cols.max() < 217
    assert _sample_index(textured, 10_000, 3).size == 16
    # At most the limit, on a regular stride.
    assert _sample_index(textured, 500, 3, within=box).size <= 500


def test_a_hole_read_through_is_seen_through_and_a_solid_one_is_not() -> None:
    rows, cols = slice(90, 240), slice(120, 200)
    clear = blobby_hole(table_and_box(height_m=0.3), rows, cols, missing=0.7, behind_m=0.5,
                        seed=5)  # fmt: skip
    _, hole = fill_near_holes(clear)
    through = see_through_hole(hole, clear)
    # The closed hole: the hole and readings between its blobs, nothing outside.
    assert (through >= hole).all() and (through & (clear > 0)).sum() > 0.05 * through.sum()
    outside = np.ones_like(through)
    outside[rows.start - 3 :, cols.start - 3 : cols.stop + 3] = False
    assert not through[outside].any()
    solid = table_and_box(height_m=0.3)
    solid[90:240, 120:200] = 0.0  # too near to measure: no readings inside
    _, solid_hole = fill_near_holes(solid)
    assert solid_hole[100:240, 125:195].all()
    assert not see_through_hole(solid_hole, solid).any()
    # Readings nearer than the hole's depth + 5 cm are not "behind" it.
    near_readings = clear.copy()
    near_readings[rows, cols] = np.where(clear[rows, cols] > 0, 0.17, 0.0)
    assert not see_through_hole(hole, near_readings).any()


def test_the_depth_cue_keeps_clear_of_a_hole_read_through() -> None:
    # A transparent object down to the image bottom, and a measured rim (0.14 m) on each
    # side of it in the gap: the depth cue reads the rim only, 2 px clear of the hole.
    rows, cols = slice(90, 240), slice(130, 190)
    depth = table_and_box(box_rows=slice(0, 0), height_m=0.3)
    depth[90:240, 120:130] = 0.14
    depth[90:240, 190:200] = 0.14
    depth = blobby_hole(depth, rows, cols, missing=0.7, behind_m=0.5, seed=5)
    _, hole = fill_near_holes(depth)
    through = see_through_hole(hole, depth)
    assert through.any()
    gap = np.zeros_like(hole)
    gap[90:240, 120:200] = True
    kept = depth_cue_pixels(gap, through, min_fraction=0.1)
    assert kept.sum() > 0.1 * gap.sum()
    near = cv2.dilate(through.view(np.uint8), np.ones((5, 5), np.uint8)).view(bool)
    assert not (kept & near).any() and (kept <= gap).all()
    # A rim narrower than a tenth of the gap: no depth cue at all.
    assert not depth_cue_pixels(gap, through, min_fraction=0.5).any()
    # A solid hole is the object's own surface: every gap pixel is kept.
    solid = see_through_hole(hole, np.where(hole, 0.0, 0.14).astype(np.float32))
    assert np.array_equal(depth_cue_pixels(gap, solid, min_fraction=0.1), gap)


def test_bad_frames_are_not_judged_and_never_raise(small: GraspScene) -> None:
    source = SyntheticGraspSource(small)
    detector = ReferenceSlipDetector(SlipParams(), intrinsics=source.info.intrinsics)
    frames: Iterator[Frame] = iter(source)
    first = next(frames)
    assert first.depth is not None
    blank = dataclasses.replace(first, depth=np.zeros_like(first.depth))
    assert detector.update(blank).reason == "no depth readings"
    far = dataclasses.replace(first, depth=np.full_like(first.depth, 5.0))
    assert detector.update(far).reason == "nothing within 0.6 m"
    tiny = Frame(colour=np.zeros((4, 4, 3), np.uint8), depth=None, stamp_s=0.0, index=3)
    event = detector.update(tiny)
    assert not event.valid and "frame size changed" in (event.reason or "")
    assert not detector.update(dataclasses.replace(tiny, index=4)).valid


def test_the_method_chooses_the_detector() -> None:
    params = SlipParams()
    assert isinstance(slip_detector_for(params), ReferenceSlipDetector)
    assert isinstance(slip_detector_for(params, camera="external"), SlipDetector)
    assert isinstance(slip_detector_for(params, has_depth=False), SlipDetector)
    assert isinstance(slip_detector_for(preset_config("paper").slip), SlipDetector)


def seen_through_lift(
    *, frames: int = 60, object_slides: bool = False, params: ReferenceParams | None = None
) -> list[SlipEvent]:
    """A held object with no depth (one hole down to the image bottom) on a wrist
    camera that lifts from frame 20: the textured background moves down 1.5 px a frame.
    Transparent (``object_slides`` False): the object shows the background through it
    (shifted 3 px, a faint tint) and only its rim is its own; it stays. Opaque
    (``object_slides``): its own texture, and from frame 30 it slides down 0.5 px a
    frame, hole and all."""
    h, w = K.height, K.width
    rng = np.random.default_rng(7)
    back = cv2.GaussianBlur(rng.random((h + 120, w)).astype(np.float32), (0, 0), 2.0)
    back = cv2.normalize(back, None, 20, 235, cv2.NORM_MINMAX)
    own = cv2.GaussianBlur(rng.random((h + 40, w)).astype(np.float32), (0, 0), 2.0)
    own = cv2.normalize(own, None, 20, 235, cv2.NORM_MINMAX)
    table = table_and_box(height_m=0.3)
    detector = ReferenceSlipDetector(
        SlipParams(reference=params or ReferenceParams()), intrinsics=K
    )
    out = []
    for i in range(frames):
        lift = int(round(1.5 * max(0, i - 20)))
        slide = int(round(0.5 * max(0, i - 30))) if object_slides else 0
        scene = back[120 - lift : 120 - lift + h].copy()
        inside = np.zeros((h, w), dtype=bool)
        inside[60 + slide :, 120:200] = True
        if object_slides:
            scene[inside] = own[20 - slide : 20 - slide + h][inside]
        else:
            through = np.roll(scene, 3, axis=1)
            scene[inside] = 0.85 * through[inside] + 0.15 * 240.0
            rim = inside & ~cv2.erode(inside.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
            scene[rim] = 0.5 * scene[rim] + 0.5 * 240.0
        depth = table.copy()
        depth[inside] = 0.0
        colour = np.repeat(np.clip(scene, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)
        frame = Frame(colour, depth, i / 30.0, i, gripper=GripperState(0.5, 0.5))
        out.append(detector.update(frame))
    return out


def test_the_flow_on_a_hole_counts_only_as_far_as_its_outline_moved() -> None:
    # Seen through, the background's motion at lift-off is no slip; counted in full
    # (flow_within_outline off), it is.
    stays = seen_through_lift()
    assert sum(e.valid for e in stays) > 40
    assert not any(e.slip for e in stays)
    counted = seen_through_lift(params=ReferenceParams(flow_within_outline=False))
    assert any(e.slip for e in counted[20:])
    # An object with no depth that slides, outline and texture together, is found.
    slides = seen_through_lift(object_slides=True)
    fired = [e.frame for e in slides if e.slip]
    assert not any(e.slip for e in slides[:30])
    assert fired and fired[0] <= 40


def test_the_reference_hole_is_followed_once_nothing_near_touches_it() -> None:
    # A transparent object's hole above a near surface (the table it stood on) is near;
    # above a far one it is not, unless it is the reference's hole again.
    band = slice(112, 209)
    depth = table_and_box(height_m=0.3)
    depth[200:, :] = 0.4  # the table, after the lift
    depth[110:200, 130:190] = 0.0
    hole = ~(depth > 0)
    reference = np.zeros_like(hole)
    reference[110:200, 130:190] = True
    assert not fill_near_holes(depth, band=band)[1].any()
    _, near = fill_near_holes(depth, band=band, follow=reference)
    assert near[112:200, 132:188].all()
    assert not near[:100].any()  # not the far wall's holes
    off = ReferenceParams(hole_follow=False)
    assert not fill_near_holes(depth, params=off, band=band, follow=reference)[1].any()
    # Not a hole elsewhere, nor one that holds the reference's but is far larger.
    elsewhere = np.zeros_like(hole)
    elsewhere[20:60, 130:190] = True
    assert not fill_near_holes(depth, band=band, follow=elsewhere)[1].any()
    small = np.zeros_like(hole)
    small[150:180, 150:170] = True
    assert not fill_near_holes(depth, band=band, follow=small)[1].any()


def test_a_held_hole_is_not_lost_when_the_table_below_it_falls_away() -> None:
    # A wrist camera sees the table the object stood on across the image bottom, and
    # the fingers above it; the object reads no depth. From frame 30 the arm lifts and
    # the table falls away (0.4 m); from frame 50 the object is gone (its hole reads
    # what lies behind it).
    h, w = K.height, K.width
    rng = np.random.default_rng(3)
    grey = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 2.0)
    grey8 = cv2.normalize(grey, None, 20, 235, cv2.NORM_MINMAX).astype(np.uint8)
    colour = np.repeat(grey8[:, :, None], 3, axis=2)

    def run(params: ReferenceParams) -> list[SlipEvent]:
        detector = ReferenceSlipDetector(SlipParams(reference=params), intrinsics=K)
        out = []
        for i in range(60):
            depth = table_and_box(box_rows=slice(0, 0), height_m=0.3)
            depth[200:, :] = 0.2 if i < 30 else 0.4  # the table
            depth[80:190, 60:100] = 0.18  # the fingers, short of the image bottom
            depth[80:190, 220:260] = 0.18
            depth[110:200, 130:190] = 0.0 if i < 50 else 0.5
            frame = Frame(colour, depth, i / 30.0, i, gripper=GripperState(0.5, 0.5))
            out.append(detector.update(frame))
        return out

    events = run(ReferenceParams())
    assert sum(e.valid for e in events[:50]) > 40
    assert not any(e.slip for e in events[:50])
    assert events[50].reason == "object lost" and all(e.slip for e in events[51:])
    # Without following, the table's fall reads as the object lost.
    unfollowed = run(ReferenceParams(hole_follow=False))
    assert unfollowed[35].slip and unfollowed[35].reason == "object lost"
