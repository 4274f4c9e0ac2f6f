"""Tests of the synthetic tactile source: marker positions, motion, polarity, robot poses."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gripsight.errors import InputError
from gripsight.frames import Frame
from gripsight.sources.base import Source
from gripsight.synthetic.tactile import (
    PILLOW_FROM_ROBOT,
    MarkerPolarity,
    SyntheticTactileSource,
    TactileScene,
    head_rotation_deg,
    move_points,
    pin_centres,
    press_depth_m,
    render_pin_array,
    render_tactile_frame,
    rigid_affine,
    robot_pose,
    robot_trajectory,
    scene_affine,
    scene_brightness_gain,
    scene_marker_centres,
)

C = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
NO_POINTS = np.zeros((0, 2))


def _grey(image: NDArray[np.uint8]) -> NDArray[np.float64]:
    return np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), dtype=np.float64)


def _centroid(
    contrast: NDArray[np.float64], centre_xy: NDArray[np.float64], half: int = 10
) -> tuple[float, float]:
    """Intensity centroid (cv2.moments) of the marker contrast around a known centre."""
    x0, y0 = round(float(centre_xy[0])), round(float(centre_xy[1]))
    patch = contrast[y0 - half : y0 + half + 1, x0 - half : x0 + half + 1]
    moments = cv2.moments(patch.astype(np.float32))
    return x0 - half + moments["m10"] / moments["m00"], y0 - half + moments["m01"] / moments["m00"]


# --------------------------------------------------------------------------- geometry


def test_pin_centres_square_grid_is_regular_and_centred() -> None:
    centres = pin_centres(size_px=(240, 320), pitch_px=24.0, margin_px=12.0)
    assert centres.dtype == np.float64 and centres.shape == (13 * 9, 2)
    xs, ys = np.unique(centres[:, 0]), np.unique(centres[:, 1])
    np.testing.assert_allclose(np.diff(xs), 24.0)
    np.testing.assert_allclose(np.diff(ys), 24.0)
    assert xs.min() >= 12.0 and xs.max() <= 319 - 12.0
    assert ys.min() >= 12.0 and ys.max() <= 239 - 12.0
    assert xs.min() - 0.0 == pytest.approx(319.0 - xs.max())
    assert ys.min() - 0.0 == pytest.approx(239.0 - ys.max())


def test_pin_centres_hexagonal_rows_are_offset() -> None:
    centres = pin_centres(size_px=(240, 320), pitch_px=24.0, margin_px=12.0, hexagonal=True)
    ys = np.unique(centres[:, 1])
    np.testing.assert_allclose(np.diff(ys), 24.0 * math.sqrt(3.0) / 2.0)
    row0 = centres[centres[:, 1] == ys[0], 0]
    row1 = centres[centres[:, 1] == ys[1], 0]
    assert row1[0] - row0[0] == pytest.approx(12.0)
    assert centres[:, 0].min() >= 12.0 and centres[:, 0].max() <= 319 - 12.0
    # Every marker's nearest neighbour is one pitch away.
    d = np.linalg.norm(centres[:, None] - centres[None], axis=2)
    d[np.arange(len(d)), np.arange(len(d))] = np.inf
    np.testing.assert_allclose(d.min(axis=1), 24.0)


def test_pin_centres_negative_margin_extends_beyond_image() -> None:
    centres = pin_centres(size_px=(100, 100), pitch_px=20.0, margin_px=-20.0)
    assert centres.min() < 0 and centres.max() > 99


def test_pin_centres_rejects_bad_arguments() -> None:
    with pytest.raises(InputError, match="pitch_px"):
        pin_centres(pitch_px=0.0)
    with pytest.raises(InputError, match="margin_px"):
        pin_centres(size_px=(20, 20), margin_px=15.0)
    with pytest.raises(InputError, match="size_px"):
        pin_centres(size_px=(0, 20))


def test_rigid_affine_matches_explicit_rotation_and_cv2() -> None:
    rng = np.random.default_rng(3)
    points = rng.uniform(0, 300, size=(20, 2))
    centre = (160.0, 120.0)
    angle_deg, dx, dy = 7.5, 3.25, -1.5
    moved = move_points(
        points, rigid_affine(dx_px=dx, dy_px=dy, angle_deg=angle_deg, centre_xy=centre)
    )
    a = math.radians(angle_deg)
    rel = points - np.array(centre)
    expected = np.column_stack(
        [
            centre[0] + math.cos(a) * rel[:, 0] - math.sin(a) * rel[:, 1] + dx,
            centre[1] + math.sin(a) * rel[:, 0] + math.cos(a) * rel[:, 1] + dy,
        ]
    )
    np.testing.assert_allclose(moved, expected, atol=1e-12)
    # The same as OpenCV's matrix for the opposite angle, plus the translation.
    cv = np.asarray(cv2.getRotationMatrix2D(centre, -angle_deg, 1.0), dtype=np.float64)
    cv[:, 2] += np.array([dx, dy])
    np.testing.assert_allclose(
        rigid_affine(dx_px=dx, dy_px=dy, angle_deg=angle_deg, centre_xy=centre), cv, atol=1e-12
    )
    # Distances are kept; the centre stays fixed without a translation.
    np.testing.assert_allclose(
        np.linalg.norm(moved[1:] - moved[:-1], axis=1),
        np.linalg.norm(points[1:] - points[:-1], axis=1),
    )
    fixed = move_points([centre], rigid_affine(angle_deg=33.0, centre_xy=centre))
    np.testing.assert_allclose(fixed, [centre], atol=1e-12)


def test_positive_angle_turns_x_towards_y() -> None:
    # +x (right) goes to +y (down): clockwise on the displayed image.
    moved = move_points([[10.0, 0.0]], rigid_affine(angle_deg=90.0))
    np.testing.assert_allclose(moved, [[0.0, 10.0]], atol=1e-12)


def test_move_points_rejects_bad_shapes() -> None:
    with pytest.raises(InputError, match=r"points_xy: expected shape \(N, 2\)"):
        move_points(np.zeros((3, 3)), rigid_affine())
    with pytest.raises(InputError, match=r"affine_2x3: expected shape \(2, 3\)"):
        move_points(np.zeros((3, 2)), np.eye(3))


# --------------------------------------------------------------------------- rendering


@pytest.mark.parametrize("marker", ["dark", "bright"])
@pytest.mark.parametrize(
    "shift", [(0.0, 0.0), (0.25, 0.0), (0.5, 0.5), (0.13, 0.77), (-0.31, 0.42)]
)
def test_marker_centroids_are_the_true_centres(
    marker: MarkerPolarity, shift: tuple[float, float]
) -> None:
    centres = pin_centres(size_px=(240, 320), pitch_px=32.0, margin_px=20.0) + np.array(shift)
    image = render_pin_array(centres, marker=marker, background_gradient=0.0)
    skin = render_pin_array(NO_POINTS, marker=marker, background_gradient=0.0)
    contrast = np.abs(_grey(skin) - _grey(image))
    for centre in centres:
        cx, cy = _centroid(contrast, centre)
        assert abs(cx - centre[0]) < 0.05 and abs(cy - centre[1]) < 0.05


def test_marker_centroids_on_sloping_skin_and_with_gain() -> None:
    rng = np.random.default_rng(11)
    centres = pin_centres(pitch_px=32.0, margin_px=20.0) + rng.uniform(-0.5, 0.5, size=(1, 2))
    image = render_pin_array(centres, background_gradient=0.1, brightness_gain=1.2, radius_px=3.5)
    skin = render_pin_array(NO_POINTS, background_gradient=0.1, brightness_gain=1.2, radius_px=3.5)
    contrast = _grey(skin) - _grey(image)
    errors = np.array([np.subtract(_centroid(contrast, c), c) for c in centres])
    assert np.abs(errors).max() < 0.05


def test_marker_centroids_with_scipy_center_of_mass() -> None:
    from scipy import ndimage

    centre = np.array([40.3, 31.7])
    image = render_pin_array(centre[None], size_px=(64, 80), background_gradient=0.0)
    inverted = 255.0 - _grey(image)
    inverted -= np.median(inverted)
    cy, cx = ndimage.center_of_mass(np.clip(inverted, 0, None))
    assert abs(cx - centre[0]) < 0.05 and abs(cy - centre[1]) < 0.05


def test_polarity_bright_and_dark() -> None:
    centre = np.array([[50.0, 40.0]])
    polarities: tuple[tuple[MarkerPolarity, bool], ...] = (("bright", True), ("dark", False))
    for marker, brighter in polarities:
        grey = _grey(render_pin_array(centre, size_px=(80, 100), marker=marker))
        at_marker, on_skin = grey[40, 50], grey[10, 10]
        assert (at_marker > on_skin + 100) if brighter else (at_marker < on_skin - 100)


def test_polarity_must_match_the_colours() -> None:
    with pytest.raises(InputError, match="marker_rgb: expected brighter"):
        render_pin_array(
            NO_POINTS, marker="bright", marker_rgb=(20, 20, 20), background_rgb=(150, 150, 150)
        )
    with pytest.raises(InputError, match="marker: expected 'dark' or 'bright'"):
        render_pin_array(NO_POINTS, marker="grey")  # type: ignore[arg-type]


def test_markers_outside_the_image_are_clipped() -> None:
    size = (60, 80)
    skin = render_pin_array(NO_POINTS, size_px=size)
    far = np.array([[-500.0, 30.0], [1e6, -1e6], [40.0, 900.0]])
    np.testing.assert_array_equal(render_pin_array(far, size_px=size), skin)
    # Centred on the left border: only its right half is drawn, symmetric about row 30.
    half = render_pin_array(np.array([[0.0, 30.0]]), size_px=size, background_gradient=0.0)
    grey = _grey(half)
    assert grey[30, 0] < grey[30, 20] - 100
    flat = _grey(render_pin_array(NO_POINTS, size_px=size, background_gradient=0.0))
    contrast = flat - grey
    assert contrast[:, 8:].max() < 1.0  # nothing beyond the marker and its soft edge
    np.testing.assert_allclose(contrast[24:37, 1:6], contrast[36:23:-1, 1:6], atol=1.0)
    # Just outside the corner, only a sliver shows.
    corner = _grey(render_pin_array(np.array([[-3.0, -3.0]]), size_px=size))
    assert corner[0, 0] < _grey(skin)[0, 0] - 5
    assert corner[5, 5] == pytest.approx(_grey(skin)[5, 5], abs=1.0)


def test_brightness_gain_scales_the_image() -> None:
    centres = pin_centres(size_px=(60, 80), pitch_px=20.0, margin_px=10.0)
    plain = render_pin_array(centres, size_px=(60, 80)).astype(np.float64)
    bright = render_pin_array(centres, size_px=(60, 80), brightness_gain=1.2).astype(np.float64)
    np.testing.assert_allclose(bright, np.clip(plain * 1.2, 0, 255), atol=1.0)


def test_noise_is_deterministic_given_the_seed() -> None:
    centres = pin_centres()
    a = render_pin_array(centres, noise_std=3.0, seed=5)
    b = render_pin_array(centres, noise_std=3.0, seed=5)
    c = render_pin_array(centres, noise_std=3.0, seed=6)
    clean = render_pin_array(centres)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.std(a.astype(np.float64) - clean) == pytest.approx(3.0, rel=0.1)


def test_render_rejects_bad_arguments() -> None:
    with pytest.raises(InputError, match=r"centres_xy: expected shape \(N, 2\)"):
        render_pin_array(np.zeros(4))
    with pytest.raises(InputError, match="centres_xy: expected finite"):
        render_pin_array(np.array([[np.nan, 1.0]]))
    with pytest.raises(InputError, match="radius_px"):
        render_pin_array(NO_POINTS, radius_px=-1.0)
    with pytest.raises(InputError, match="noise_std"):
        render_pin_array(NO_POINTS, noise_std=-1.0)
    with pytest.raises(InputError, match="background_rgb"):
        render_pin_array(NO_POINTS, background_rgb=(300, 0, 0))


# --------------------------------------------------------------------------- scene


def test_scene_markers_shift_along_x_with_the_head_rotation() -> None:
    scene = TactileScene(
        frames=50, px_per_deg=2.0, rotation_amplitude_deg=10.0, rotation_period_s=4.0, noise_std=0.0
    )
    rest = scene_marker_centres(scene, 0)
    for index in (3, 10, 17, 30):
        angle = head_rotation_deg(scene, index / scene.fps)
        assert angle == pytest.approx(10.0 * math.sin(2 * math.pi * index / 10.0 / 4.0))
        moved = scene_marker_centres(scene, index)
        np.testing.assert_allclose(moved[:, 0] - rest[:, 0], 2.0 * angle, atol=1e-9)
        np.testing.assert_allclose(moved[:, 1], rest[:, 1], atol=1e-9)
        np.testing.assert_allclose(scene_affine(scene, index)[:, 2], [2.0 * angle, 0.0], atol=1e-9)


def test_scene_twist_rotates_about_the_image_centre() -> None:
    scene = TactileScene(frames=30, twist_per_deg=0.5, px_per_deg=0.0)
    angle = head_rotation_deg(scene, 12 / scene.fps)
    affine = scene_affine(scene, 12)
    np.testing.assert_allclose(
        affine, rigid_affine(angle_deg=0.5 * angle, centre_xy=(159.5, 119.5))
    )


def test_rendered_scene_markers_are_where_the_scene_says() -> None:
    scene = TactileScene(
        frames=40, marker="bright", pitch_px=32.0, margin_px=20.0, noise_std=0.0, px_per_deg=1.3
    )
    index = 7
    centres = scene_marker_centres(scene, index)
    image = render_tactile_frame(scene, index)
    skin = render_pin_array(
        NO_POINTS,
        marker="bright",
        background_gradient=0.1,
        brightness_gain=scene_brightness_gain(scene, index),
    )
    contrast = _grey(image) - _grey(skin)
    inside = (centres[:, 0] > 12) & (centres[:, 0] < 307)
    assert inside.sum() > 40
    for centre in centres[inside]:
        cx, cy = _centroid(contrast, centre)
        assert abs(cx - centre[0]) < 0.05 and abs(cy - centre[1]) < 0.05


def test_brightness_follows_the_press_after_the_hysteresis_delay() -> None:
    scene = TactileScene(
        frames=300,
        rotation_amplitude_deg=0.0,
        brightness_per_mm=0.05,
        hysteresis_s=2.0,
        noise_std=0.0,
    )
    for index in (0, 10, 19):  # before the delay has passed
        assert scene_brightness_gain(scene, index) == 1.0
    for index in (35, 100, 170):
        press_mm = press_depth_m(scene, index / 10.0 - 2.0) * 1e3
        assert scene_brightness_gain(scene, index) == pytest.approx(1.0 + 0.05 * press_mm)
    means = np.array([_grey(render_tactile_frame(scene, i)).mean() for i in range(0, 300, 5)])
    presses = np.array([press_depth_m(scene, i / 10.0 - 2.0) for i in range(0, 300, 5)])
    assert np.corrcoef(means, presses)[0, 1] > 0.999
    assert press_depth_m(scene, 7.5) == pytest.approx(0.003)  # deepest at half the period


def test_frames_are_deterministic_given_the_seed() -> None:
    scene = TactileScene(frames=5, seed=7)
    np.testing.assert_array_equal(render_tactile_frame(scene, 3), render_tactile_frame(scene, 3))
    other = TactileScene(frames=5, seed=8)
    assert not np.array_equal(render_tactile_frame(scene, 3), render_tactile_frame(other, 3))
    assert not np.array_equal(render_tactile_frame(scene, 0), render_tactile_frame(scene, 1))


def test_scene_rejects_bad_values() -> None:
    with pytest.raises(InputError, match="frames >= 1"):
        TactileScene(frames=0)
    with pytest.raises(InputError, match="fps"):
        TactileScene(fps=0.0)
    with pytest.raises(InputError, match="marker"):
        TactileScene(marker="grey")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="rotation_amplitude_deg"):
        TactileScene(rotation_amplitude_deg=95.0)
    with pytest.raises(InputError, match="brightness stays positive"):
        TactileScene(brightness_per_mm=-0.5, press_amplitude_m=0.003)
    with pytest.raises(InputError, match="index: expected 0 <= index < 5"):
        render_tactile_frame(TactileScene(frames=5), 5)


# --------------------------------------------------------------------------- robot


def test_robot_pose_in_the_pillow_frame_is_the_head_motion() -> None:
    scene = TactileScene(
        rotation_amplitude_deg=12.0,
        rotation_period_s=8.0,
        press_amplitude_m=0.003,
        press_period_s=6.0,
    )
    np.testing.assert_array_equal(PILLOW_FROM_ROBOT, C)
    for stamp_s in (0.0, 0.7, 1.9, 3.3, 5.0, 12.1, 29.9):
        position_r, quaternion_r = robot_pose(scene, stamp_s)
        assert position_r.shape == (3,) and quaternion_r.shape == (4,)
        assert np.linalg.norm(quaternion_r) == pytest.approx(1.0)
        rotation_p = C @ Rotation.from_quat(quaternion_r).as_matrix() @ C.T
        euler_deg = Rotation.from_matrix(rotation_p).as_euler("yxz", degrees=True)
        angle = head_rotation_deg(scene, stamp_s)
        assert euler_deg[0] == pytest.approx(angle, abs=1e-9)
        np.testing.assert_allclose(euler_deg[1:], 0.0, atol=1e-9)
        # S1 §2.2.2: zxy Euler angles of the robot orientation; robot x is pillow y.
        robot_euler = Rotation.from_quat(quaternion_r).as_euler("zxy", degrees=True)
        assert robot_euler[1] == pytest.approx(angle, abs=1e-9)
        position_p = C @ position_r
        np.testing.assert_allclose(
            position_p, [0.0, 0.0, press_depth_m(scene, stamp_s)], atol=1e-15
        )
        assert position_r[2] == pytest.approx(-press_depth_m(scene, stamp_s))  # robot z up


def test_robot_trajectory_samples_the_scene_at_10_hz() -> None:
    scene = TactileScene(frames=300, fps=10.0)
    stamps, positions, quaternions = robot_trajectory(scene)
    assert stamps.shape == (300,) and positions.shape == (300, 3)
    assert quaternions.shape == (300, 4)
    np.testing.assert_allclose(np.diff(stamps), 0.1)
    assert stamps[0] == 0.0 and stamps[-1] < scene.duration_s
    for k in (0, 17, 299):
        position, quaternion = robot_pose(scene, float(stamps[k]))
        np.testing.assert_allclose(positions[k], position)
        np.testing.assert_allclose(quaternions[k], quaternion)
    fast = robot_trajectory(TactileScene(frames=30, fps=30.0), rate_hz=25.0)[0]
    assert fast.shape == (25,)
    with pytest.raises(InputError, match="rate_hz"):
        robot_trajectory(scene, rate_hz=0.0)


# --------------------------------------------------------------------------- source


def test_source_yields_frames_with_increasing_stamps() -> None:
    scene = TactileScene(frames=12, fps=10.0, size_px=(120, 160))
    source = SyntheticTactileSource(scene)
    assert isinstance(source, Source)
    assert len(source) == 12
    info = source.info
    assert info.path is None and info.fps == 10.0 and info.frames == 12
    assert (info.width, info.height) == (160, 120) and not info.has_depth
    assert info.camera == "eye-in-hand"
    frames = list(source)
    assert len(frames) == 12
    assert all(isinstance(f, Frame) and f.depth is None for f in frames)
    assert [f.index for f in frames] == list(range(12))
    stamps = [f.stamp_s for f in frames]
    assert stamps == [i / 10.0 for i in range(12)]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert frames[0].colour.shape == (120, 160, 3) and frames[0].colour.dtype == np.uint8
    np.testing.assert_array_equal(frames[5].colour, render_tactile_frame(scene, 5))
    # A second pass gives the same frames.
    np.testing.assert_array_equal(next(iter(source)).colour, frames[0].colour)


def test_source_rejects_a_wrong_scene() -> None:
    with pytest.raises(InputError, match="scene: expected TactileScene"):
        SyntheticTactileSource("scene")  # type: ignore[arg-type]


# --------------------------------------------------------------------------- TacTip-like


def test_tactip_window_holds_the_pins_it_says() -> None:
    from gripsight.synthetic.tactile import TacTipScene, tactip_pin_centres

    scene = TacTipScene(pitch_px=10.0, pins=331, frames=2)
    centres = tactip_pin_centres(scene, 0)
    cx, cy = scene.centre_xy
    inside = np.hypot(centres[:, 0] - cx, centres[:, 1] - cy) <= scene.window_radius_px
    assert abs(int(inside.sum()) - 331) <= 20
    # hexagonal: six neighbours at one pitch
    from scipy.spatial import cKDTree

    d, _ = cKDTree(centres).query(centres[inside][:50], k=7)
    np.testing.assert_allclose(d[:, 1:], 10.0, atol=1e-9)


def test_tactip_presses_move_the_pins_by_the_known_shear() -> None:
    from gripsight.synthetic.tactile import (
        TacTipScene,
        tactip_motion,
        tactip_pin_centres,
    )

    scene = TacTipScene(pitch_px=12.0, frames=20, seed=5)
    motion = tactip_motion(scene)
    assert motion.shape == (20, 4)
    np.testing.assert_array_equal(motion[0], [0.0, 0.0, 0.0, 1.0])
    shear = np.hypot(motion[1:, 0], motion[1:, 1])
    assert shear.max() <= 0.45 * 12.0 + 1e-9 and shear.max() > 0.25 * 12.0
    assert np.all(np.abs(motion[:, 2]) <= 1.0) and np.all(motion[:, 3] >= 1.0)
    # the shear is the displacement at the window centre: the median over the window
    rest, moved = tactip_pin_centres(scene, 0), tactip_pin_centres(scene, 7)
    cx, cy = scene.centre_xy
    near = np.hypot(rest[:, 0] - cx, rest[:, 1] - cy) <= scene.window_radius_px
    np.testing.assert_allclose(
        np.median((moved - rest)[near], axis=0), motion[7, :2], atol=0.05 * 12.0
    )


def test_tactip_video_is_smooth_and_skips_frames() -> None:
    from gripsight.synthetic.tactile import TacTipScene, TacTipSource

    plain = TacTipSource(TacTipScene(mode="video", frames=30, seed=2))
    skipping = TacTipSource(TacTipScene(mode="video", frames=30, seed=2, skip_probability=0.6))
    assert np.all(np.diff(plain.steps) == 1)
    assert np.diff(skipping.steps).max() > 1
    gaps = np.diff([f.stamp_s for f in skipping])
    assert gaps.max() > gaps.min() > 0  # the gaps show in the stamps
    step = np.linalg.norm(np.diff(plain.motion[:, :2], axis=0), axis=1)
    assert step.max() < 0.1 * plain.scene.pitch_px


def test_tactip_frames_are_bright_pins_on_dark_in_a_black_window() -> None:
    from gripsight.synthetic.tactile import TacTipScene, render_tactip_frame

    scene = TacTipScene(pitch_px=12.0, frames=2, seed=1)
    image = render_tactip_frame(scene, 1)
    assert image.shape == (*scene.size_px, 3) and image.dtype == np.uint8
    assert np.array_equal(image, render_tactip_frame(scene, 1))  # seeded
    assert image[0, 0, 0] < 15  # outside the window
    cx, cy = scene.centre_xy
    centre = image[int(cy) - 20 : int(cy) + 20, int(cx) - 20 : int(cx) + 20, 0]
    assert np.percentile(centre, 95) > 150 and np.median(centre) < 110
    with pytest.raises(InputError, match="mode"):
        TacTipScene(mode="movie")  # type: ignore[arg-type]
