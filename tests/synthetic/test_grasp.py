"""Tests of the synthetic grasp source: determinism, labels, geometry and motion."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from gripsight.errors import InputError
from gripsight.frames import Frame
from gripsight.sources.base import Source
from gripsight.synthetic.grasp import (
    GraspScene,
    Squeeze,
    SyntheticGraspSource,
    closure_at,
    demo_scene,
    finger_calibration,
    object_offset_px,
)

# Object interior at 640 x 480 (the box spans columns 210-430 and rows 220-480).
PATCH_ROWS = slice(250, 410)
PATCH_COLS = slice(240, 400)


def _grey(frame: Frame) -> NDArray[np.float32]:
    grey = cv2.cvtColor(frame.colour, cv2.COLOR_RGB2GRAY)
    return np.asarray(grey, dtype=np.float32)


def _shift(a: Frame, b: Frame, rows: slice, cols: slice) -> tuple[float, float]:
    """Shift (dx, dy) of the content of ``b`` relative to ``a`` within a patch.

    Phase correlation gives the shift to about a quarter pixel (its peak centroid is
    biased near half-pixel shifts); ECC with a translation model, started there and
    restricted to the patch, refines it to a few hundredths of a pixel.
    """
    ga, gb = _grey(a), _grey(b)
    pa = ga[rows, cols].astype(np.float64)
    pb = gb[rows, cols].astype(np.float64)
    window = cv2.createHanningWindow((pa.shape[1], pa.shape[0]), cv2.CV_64F)
    (dx, dy), _ = cv2.phaseCorrelate(pa, pb, window)
    assert abs(dx) < 40 and abs(dy) < 40
    warp = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]], dtype=np.float32)
    mask = np.zeros(ga.shape, dtype=np.uint8)
    mask[rows, cols] = 1
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-5)
    _, warp = cv2.findTransformECC(ga, gb, warp, cv2.MOTION_TRANSLATION, criteria, mask, 5)
    return float(warp[0, 2]), float(warp[1, 2])


def test_is_a_source_with_info() -> None:
    source = SyntheticGraspSource(GraspScene(width=320, height=240, frames=5))
    assert isinstance(source, Source)
    info = source.info
    assert (info.width, info.height, info.frames, info.fps) == (320, 240, 5, 30.0)
    assert info.has_depth
    assert info.camera == "eye-in-hand"
    assert info.intrinsics is not None
    assert info.intrinsics.fx == pytest.approx(300.0)
    assert info.intrinsics.fy == pytest.approx(300.0)
    assert info.object.textured is True
    assert len(source) == 5


def test_two_iterations_give_identical_frames() -> None:
    scene = GraspScene(
        frames=12, slip_onset_frame=4, slip_frames=5, background_motion=(1.3, 0.7),
        lift_start_frame=2, occluder=0.2,
    )
    source = SyntheticGraspSource(scene)
    first = list(source)
    second = list(source)
    again = list(SyntheticGraspSource(scene))
    assert len(first) == len(second) == 12
    for a, b, c in zip(first, second, again, strict=True):
        assert a.index == b.index
        np.testing.assert_array_equal(a.colour, b.colour)
        np.testing.assert_array_equal(a.depth, b.depth)  # NaN at the same places
        np.testing.assert_array_equal(a.colour, c.colour)
        assert a.labels == b.labels
        assert a.gripper == b.gripper


def test_seed_changes_the_frames() -> None:
    a = SyntheticGraspSource(GraspScene(frames=1, seed=1)).render(0)
    b = SyntheticGraspSource(GraspScene(frames=1, seed=2)).render(0)
    assert np.mean(np.abs(a.colour.astype(int) - b.colour.astype(int))) > 5


def test_shapes_dtypes_and_depth_ranges() -> None:
    scene = GraspScene(frames=3, lift_start_frame=None, grasp_close_frame=0)
    frame = SyntheticGraspSource(scene).render(2)
    assert frame.colour.shape == (480, 640, 3)
    assert frame.colour.dtype == np.uint8
    assert frame.depth is not None
    depth = frame.depth
    assert depth.shape == (480, 640)
    assert depth.dtype == np.float32
    assert frame.stamp_s == pytest.approx(2 / 30.0)
    assert np.isnan(depth).any()  # holes at the box's edges
    box = depth[PATCH_ROWS, PATCH_COLS]
    assert np.nanmin(box) > 0.14 and np.nanmax(box) < 0.21
    finger = depth[470:, 150:200]  # bottom of the left finger
    assert np.nanmin(finger) > 0.08 and np.nanmax(finger) < 0.15
    clutter = depth[:100]
    assert np.nanmin(clutter) > 0.75 and np.nanmax(clutter) < 1.55


def test_small_images_scale_the_layout() -> None:
    frame = SyntheticGraspSource(GraspScene(width=320, height=240, frames=1)).render(0)
    assert frame.colour.shape == (240, 320, 3)
    assert frame.depth is not None and frame.depth.shape == (240, 320)


def test_labels_follow_the_configuration() -> None:
    scene = GraspScene(frames=40, slip_onset_frame=20, slip_frames=10, width=160, height=120)
    source = SyntheticGraspSource(scene)
    frames = list(source)
    slipping = [f.index for f in frames if f.labels["slipping"] == 1]
    assert slipping == list(range(20, 30))
    assert all(f.labels["held"] == 1 for f in frames)
    label = source.info.label
    assert label.slip is True
    assert label.onset_frame == 20
    assert label.held_at_end is True

    still = SyntheticGraspSource(GraspScene(frames=10, width=160, height=120))
    assert all(f.labels["slipping"] == 0 for f in still)
    assert still.info.label.slip is False
    assert still.info.label.onset_frame is None


def test_gripper_closure_rises_then_stays() -> None:
    scene = GraspScene(frames=20, grasp_close_frame=8, width=160, height=120)
    closures = [f.gripper.left_closure for f in SyntheticGraspSource(scene) if f.gripper]
    assert len(closures) == 20
    assert closures[0] == pytest.approx(0.2)
    assert all(b > a for a, b in zip(closures[:8], closures[1:9], strict=True))
    assert len(set(closures[8:])) == 1
    assert 0.5 < closures[-1] < 1.0


@pytest.mark.parametrize(("speed", "direction_deg"), [(2.3, 90.0), (1.7, 30.0), (0.6, 180.0)])
def test_object_moves_by_the_configured_amount(speed: float, direction_deg: float) -> None:
    scene = GraspScene(
        frames=30, slip_onset_frame=10, slip_speed_px_per_frame=speed,
        slip_direction_deg=direction_deg, slip_frames=8, noise_std=0.0,
        lift_start_frame=None,
    )
    source = SyntheticGraspSource(scene)
    before, during, after = source.render(9), source.render(14), source.render(25)
    angle = math.radians(direction_deg)
    expected = (5 * speed * math.cos(angle), 5 * speed * math.sin(angle))
    assert object_offset_px(scene, 14) == pytest.approx(expected)
    dx, dy = _shift(before, during, PATCH_ROWS, PATCH_COLS)
    assert dx == pytest.approx(expected[0], abs=0.2)
    assert dy == pytest.approx(expected[1], abs=0.2)
    # After the slip ends the box is 8 steps away and stays there.
    dx, dy = _shift(before, after, PATCH_ROWS, PATCH_COLS)
    assert dx == pytest.approx(8 * speed * math.cos(angle), abs=0.2)
    assert dy == pytest.approx(8 * speed * math.sin(angle), abs=0.2)
    assert _shift(after, source.render(29), PATCH_ROWS, PATCH_COLS) == pytest.approx(
        (0.0, 0.0), abs=0.05
    )


def test_object_does_not_move_without_slip() -> None:
    scene = GraspScene(frames=60, noise_std=2.0, lift_start_frame=5)
    source = SyntheticGraspSource(scene)
    dx, dy = _shift(source.render(12), source.render(59), PATCH_ROWS, PATCH_COLS)
    assert abs(dx) < 0.05 and abs(dy) < 0.05


def test_squeeze_stretches_the_texture_horizontally() -> None:
    scene = GraspScene(
        frames=30, squeeze=Squeeze(start_frame=10, frames=10, stretch=1.06), noise_std=0.0,
        lift_start_frame=None,
    )
    source = SyntheticGraspSource(scene)
    a, b = source.render(10), source.render(20)
    rows = slice(280, 400)
    left = _shift(a, b, rows, slice(226, 306))  # patch centre 266, 54 px left of 320
    right = _shift(a, b, rows, slice(334, 414))  # patch centre 374, 54 px right of 320
    assert left[0] == pytest.approx(-54 * 0.06, abs=0.5)
    assert right[0] == pytest.approx(54 * 0.06, abs=0.5)
    assert abs(left[1]) < 0.2 and abs(right[1]) < 0.2
    assert all(f.labels["slipping"] == 0 for f in source)
    assert source.info.object.compliant is True


def test_occluder_covers_the_configured_fraction() -> None:
    scene = GraspScene(frames=1, occluder=0.4, depth_noise_m=0.0, grasp_close_frame=0)
    depth = SyntheticGraspSource(scene).render(0).depth
    assert depth is not None
    box = depth[220:, 210:430]
    covered = np.isclose(box, 0.125, atol=1e-4).mean()
    assert covered == pytest.approx(0.4, abs=0.02)
    plain = SyntheticGraspSource(GraspScene(frames=1, depth_noise_m=0.0)).render(0).depth
    assert plain is not None
    assert not np.isclose(plain[220:, 210:430], 0.125, atol=1e-4).any()


def test_untextured_object_is_nearly_flat() -> None:
    plain = GraspScene(frames=1, object_textured=False, noise_std=0.0)
    textured = GraspScene(frames=1, object_textured=True, noise_std=0.0)
    flat = _grey(SyntheticGraspSource(plain).render(0))[PATCH_ROWS, PATCH_COLS]
    busy = _grey(SyntheticGraspSource(textured).render(0))[PATCH_ROWS, PATCH_COLS]
    assert flat.std() < 2.0
    assert busy.std() > 15.0
    assert SyntheticGraspSource(plain).info.object.textured is False


def test_table_recedes_past_030_m_after_the_lift_starts() -> None:
    scene = demo_scene()
    source = SyntheticGraspSource(scene)
    lift = scene.lift_start_frame
    assert lift is not None

    def near_table_pixels(index: int) -> int:
        depth = source.render(index).depth
        assert depth is not None
        region = depth[400:, :40]  # bottom left, outside the fingers: table only
        return int(np.count_nonzero(region < 0.30))

    assert near_table_pixels(0) > 0.9 * 80 * 40
    assert near_table_pixels(lift) > 0.9 * 80 * 40
    gone = next(i for i in range(lift, scene.frames) if near_table_pixels(i) == 0)
    assert lift + 5 < gone < lift + 40


def test_table_is_a_minority_of_the_near_region_between_the_fingers() -> None:
    scene = demo_scene()
    source = SyntheticGraspSource(scene)
    left, right = finger_calibration(scene)
    spline_left = CubicSpline(*zip(*left, strict=True))
    spline_right = CubicSpline(*zip(*right, strict=True))
    for index in (scene.grasp_close_frame, scene.grasp_close_frame + 20):
        frame = source.render(index)
        assert frame.depth is not None and frame.gripper is not None
        x0 = int(round(float(spline_left(frame.gripper.left_closure))))
        x1 = int(round(float(spline_right(frame.gripper.right_closure))))
        between = frame.depth[:, x0:x1]
        near = between < 0.30
        table = near & (between > 0.21)  # the box is at most 0.19 m, the table 0.22 m on
        assert near.sum() > 50_000
        assert 0 < table.sum() < 0.25 * near.sum()


def test_finger_calibration_matches_the_drawn_fingers() -> None:
    scene = GraspScene(frames=12, grasp_close_frame=10, noise_std=0.0, depth_noise_m=0.0)
    left, right = finger_calibration(scene)
    assert len(left) >= 4 and len(right) >= 4
    assert all(b[1] > a[1] for a, b in zip(left, left[1:], strict=False))
    assert all(b[1] < a[1] for a, b in zip(right, right[1:], strict=False))
    spline_left = CubicSpline(*zip(*left, strict=True))
    spline_right = CubicSpline(*zip(*right, strict=True))
    source = SyntheticGraspSource(scene)
    for index in (0, 3, 6, 10):
        frame = source.render(index)
        assert frame.depth is not None and frame.gripper is not None
        assert frame.gripper.left_closure == pytest.approx(closure_at(scene, index))
        for row in (320, 400, 470):
            finger = np.flatnonzero(frame.depth[row] < 0.145)
            left_cols = finger[finger < 320]
            right_cols = finger[finger >= 320]
            assert left_cols.size > 10 and right_cols.size > 10
            assert np.all(frame.colour[row, left_cols] == frame.colour[row, left_cols[0]])
            left_edge = left_cols.max() + 1  # first column right of the left finger
            right_edge = right_cols.min()
            assert abs(left_edge - float(spline_left(frame.gripper.left_closure))) <= 2
            assert abs(right_edge - float(spline_right(frame.gripper.right_closure))) <= 2


def test_closed_fingers_touch_the_box() -> None:
    scene = GraspScene(frames=1, grasp_close_frame=0, noise_std=0.0, depth_noise_m=0.0,
                       depth_holes=0.0)
    depth = SyntheticGraspSource(scene).render(0).depth
    assert depth is not None
    row = depth[400]
    box = np.flatnonzero((row > 0.15) & (row < 0.2))
    finger = np.flatnonzero(row < 0.145)
    assert box.min() == finger[finger < 320].max() + 1
    assert box.max() + 1 == finger[finger >= 320].min()


def test_demo_scene_slips_part_way_and_is_held() -> None:
    scene = demo_scene()
    assert (scene.width, scene.height, scene.fps) == (640, 480, 30.0)
    assert scene.object_textured and scene.table
    assert scene.slip_onset_frame is not None
    assert 60 < scene.slip_onset_frame < scene.frames - scene.slip_frames
    assert 1.5 <= scene.slip_speed_px_per_frame <= 3.0
    assert scene.background_motion != (0.0, 0.0)
    assert SyntheticGraspSource(scene).info.label.held_at_end is True


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"slip_onset_frame": 200}, "slip_onset_frame"),
        ({"frames": 0}, "frames"),
        ({"occluder": 0.95}, "occluder"),
        ({"noise_std": -1.0}, "noise_std"),
        ({"squeeze": Squeeze(start_frame=3, frames=0)}, "squeeze"),
    ],
)
def test_bad_scenes_are_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InputError, match=match):
        GraspScene(**kwargs)  # type: ignore[arg-type]


def test_render_refuses_out_of_range_index() -> None:
    with pytest.raises(InputError, match="index"):
        SyntheticGraspSource(GraspScene(frames=2, width=160, height=120)).render(2)
