"""The object's motion from RGB-D frames: back-projection, per-step and composed motion.

Ground truth comes from the exact plate renderer of ``gripsight.synthetic.rigid``:
the motion between frames ``k-1`` and ``k`` relative to the camera is
``poses[k] @ inv(poses[k-1])``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gripsight.errors import ConfigError, InputError
from gripsight.frames import Frame, Intrinsics
from gripsight.motion.registration import RigidMotion
from gripsight.motion.vision import (
    VisionMotionParams,
    VisionMotionTracker,
    back_project,
    estimate_frame_motion,
    object_mask_from_depth,
)
from gripsight.sources.base import Source
from gripsight.synthetic.rigid import (
    RigidScene,
    SyntheticRigidSource,
    object2camera_from,
    render_rigid_view,
    rigid_motion_poses,
)

SCENE = RigidScene()
K = SCENE.intrinsics
# 0.30 m in front of the camera, a little off-centre, tilted about all three axes.
START = object2camera_from((0.005, -0.003, 0.30), (12.0, -10.0, 5.0))
# 1 deg per frame about the axis (0.6, 0.8, 0) through the object's centre, and 2 mm per
# frame along (0.8, 0, 0.6) (sideways and away from the camera).
ROTATION_DEG_PER_FRAME = (0.6, 0.8, 0.0)
TRANSLATION_M_PER_FRAME = (0.0016, 0.0, 0.0012)


def _moving_poses(frames: int = 15) -> NDArray[np.float64]:
    return rigid_motion_poses(
        START,
        frames=frames,
        rotation_deg_per_frame=ROTATION_DEG_PER_FRAME,
        translation_m_per_frame=TRANSLATION_M_PER_FRAME,
    )


def _errors(motion: RigidMotion, truth: NDArray[np.float64]) -> tuple[float, float]:
    """Rotation error in degrees and translation error in metres."""
    delta = Rotation.from_matrix(motion.rotation @ truth[:3, :3].T)
    return float(np.degrees(delta.magnitude())), float(
        np.linalg.norm(motion.translation_m - truth[:3, 3])
    )


def _with_depth(frame: Frame, depth: NDArray[np.float32] | None) -> Frame:
    return Frame(colour=frame.colour, depth=depth, stamp_s=frame.stamp_s, index=frame.index)


# --------------------------------------------------------------------------------------
# back_project


def test_back_project_matches_the_pinhole_maths() -> None:
    k = Intrinsics(width=8, height=6, fx=5.0, fy=4.0, cx=3.5, cy=2.5)
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.2, 0.6, size=(6, 8)).astype(np.float32)
    xy = np.column_stack([rng.uniform(0, 7, 50), rng.uniform(0, 5, 50)])
    points = back_project(xy, depth, k)
    for (u, v), point in zip(xy, points, strict=True):
        x0, y0 = int(np.floor(u)), int(np.floor(v))
        a, b = u - x0, v - y0
        z = (
            depth[y0, x0] * (1 - a) * (1 - b)
            + depth[y0, x0 + 1] * a * (1 - b)
            + depth[y0 + 1, x0] * (1 - a) * b
            + depth[y0 + 1, x0 + 1] * a * b
        )
        expected = [(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z]
        np.testing.assert_allclose(point, expected, rtol=1e-12)
    nearest = back_project(xy, depth, k, interpolation="nearest")
    z = depth[np.rint(xy[:, 1]).astype(int), np.rint(xy[:, 0]).astype(int)]
    np.testing.assert_allclose(nearest[:, 2], z)
    np.testing.assert_allclose(nearest[:, 0], (xy[:, 0] - k.cx) * z / k.fx)
    # Exactly on the last row and column (weights 0 beyond): the pixel's own depth.
    corner = back_project(np.array([[7.0, 5.0]]), depth, k)
    np.testing.assert_allclose(corner[0, 2], depth[5, 7])


def test_back_project_gives_nan_without_depth_or_off_the_image() -> None:
    k = Intrinsics(width=4, height=3, fx=2.0, fy=2.0, cx=1.5, cy=1.0)
    depth = np.full((3, 4), 0.5, dtype=np.float32)
    depth[0, 0] = np.nan
    depth[2, 3] = 0.0  # raw "no reading"
    points = back_project(np.array([[0.5, 0.5], [3.0, 2.0], [-0.5, 1.0], [1.0, 1.0]]), depth, k)
    assert np.isnan(points[:3]).all()
    np.testing.assert_allclose(points[3], [-0.125, 0.0, 0.5])  # weight 0 on the hole
    assert back_project(np.zeros((0, 2)), depth, k).shape == (0, 3)


def test_back_project_rejects_bad_inputs() -> None:
    depth = np.ones((3, 4), dtype=np.float32)
    k = Intrinsics(width=4, height=3, fx=2.0, fy=2.0, cx=1.5, cy=1.0)
    with pytest.raises(InputError, match=r"points_xy: expected shape \(N, 2\)"):
        back_project(np.zeros((2, 3)), depth, k)
    with pytest.raises(InputError, match="intrinsics: expected size 5x3"):
        back_project(np.zeros((1, 2)), np.ones((3, 5), dtype=np.float32), k)
    with pytest.raises(InputError, match="interpolation"):
        back_project(np.zeros((1, 2)), depth, k, interpolation="cubic")  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------
# The renderer


def test_renderer_gives_exact_plane_depth() -> None:
    facing = render_rigid_view(SCENE, object2camera_from((0.0, 0.0, 0.3)))
    # 8 x 6 cm at 0.3 m with f = 600 px: 160 x 120 pixels, all at 0.3 m.
    assert int(facing.object_mask.sum()) == 160 * 120
    np.testing.assert_allclose(facing.depth[facing.object_mask], 0.3, rtol=1e-6)
    assert np.all(facing.depth[~facing.object_mask] == np.float32(0.8))

    view = render_rigid_view(SCENE, START)
    rows, cols = np.nonzero(view.object_mask)
    rays = np.column_stack([(cols - K.cx) / K.fx, (rows - K.cy) / K.fy, np.ones(len(cols))])
    points = rays * view.depth[rows, cols, None].astype(np.float64)
    normal, origin = START[:3, 2], START[:3, 3]
    np.testing.assert_allclose((points - origin) @ normal, 0.0, atol=1e-7)  # on the plane
    again = render_rigid_view(SCENE, START)
    assert np.array_equal(view.colour, again.colour)
    other = render_rigid_view(RigidScene(seed=1), START)
    assert not np.array_equal(view.colour, other.colour)
    bare = render_rigid_view(RigidScene(background_depth_m=None), START)
    assert np.isnan(bare.depth[~bare.object_mask]).all()


def test_source_yields_frames_with_info() -> None:
    poses = _moving_poses(3)
    source = SyntheticRigidSource(RigidScene(fps=10.0), poses)
    assert isinstance(source, Source) and len(source) == 3
    frames = list(source)
    assert [f.index for f in frames] == [0, 1, 2]
    assert [f.stamp_s for f in frames] == [0.0, 0.1, 0.2]
    assert frames[0].depth is not None and frames[0].depth.dtype == np.float32
    info = source.info
    assert info.has_depth and info.camera == "eye-in-hand" and info.intrinsics == K
    assert (info.width, info.height, info.frames) == (640, 480, 3)
    np.testing.assert_array_equal(source.render(2).object2camera, poses[2])


def test_rigid_motion_poses_pivots() -> None:
    about_camera = rigid_motion_poses(
        START,
        frames=4,
        rotation_deg_per_frame=(0.0, 0.0, 2.0),
        translation_m_per_frame=(0.001, 0.0, 0.0),
        pivot="camera",
    )
    steps = [about_camera[k] @ np.linalg.inv(about_camera[k - 1]) for k in range(1, 4)]
    np.testing.assert_allclose(steps[0], steps[2], atol=1e-12)  # the same every frame
    np.testing.assert_allclose(steps[0][:3, 3], [0.001, 0.0, 0.0], atol=1e-12)
    about_object = _moving_poses(4)
    np.testing.assert_allclose(
        about_object[3, :3, 3] - START[:3, 3], np.multiply(3, TRANSLATION_M_PER_FRAME)
    )
    spin = Rotation.from_matrix(about_object[3, :3, :3] @ START[:3, :3].T).as_rotvec(degrees=True)
    np.testing.assert_allclose(spin, np.multiply(3, ROTATION_DEG_PER_FRAME), atol=1e-9)
    with pytest.raises(InputError, match=r"start_object2camera: expected a \(4, 4\)"):
        rigid_motion_poses(
            np.eye(3), frames=2, rotation_deg_per_frame=(0, 0, 0), translation_m_per_frame=(0, 0, 0)
        )
    with pytest.raises(InputError, match="frames: expected >= 1"):
        rigid_motion_poses(
            START, frames=0, rotation_deg_per_frame=(0, 0, 0), translation_m_per_frame=(0, 0, 0)
        )
    with pytest.raises(InputError, match="poses: expected shape"):
        SyntheticRigidSource(SCENE, np.zeros((0, 4, 4)))


# --------------------------------------------------------------------------------------
# Motion from frames


def test_recovers_each_step_and_the_composed_pose() -> None:
    poses = _moving_poses(15)
    tracker = VisionMotionTracker(K, VisionMotionParams(reference="previous"))
    rotation_errors, translation_errors = [], []
    for k, frame in enumerate(SyntheticRigidSource(SCENE, poses)):
        step = tracker.update(frame)
        if k == 0:
            assert not step.valid and step.reason == "first frame"
            continue
        assert step.valid, step.reason
        assert step.inliers >= 80 and step.inliers <= step.tracked <= step.corners
        rotation_error, translation_error = _errors(
            step.motion, poses[k] @ np.linalg.inv(poses[k - 1])
        )
        rotation_errors.append(rotation_error)
        translation_errors.append(translation_error)
    # Steps of 1 deg and 2 mm, frame to frame.
    assert max(rotation_errors) < 0.03
    assert max(translation_errors) < 0.05e-3
    # After 14 steps the small per-step errors add up.
    end_rotation, end_translation = _errors(
        tracker.object_pose, poses[-1] @ np.linalg.inv(poses[0])
    )
    assert end_rotation < 0.3
    assert end_translation < 0.3e-3
    assert tracker.steps == 14


def test_keyframe_tracking_recovers_the_composed_pose() -> None:
    poses = _moving_poses(15)
    tracker = VisionMotionTracker(K)
    steps = [tracker.update(frame) for frame in SyntheticRigidSource(SCENE, poses)]
    assert all(step.valid for step in steps[1:])
    # Measured against a few keyframes, not against every previous frame.
    assert 1 < tracker.keyframes < 14
    end_rotation, end_translation = _errors(
        tracker.object_pose, poses[-1] @ np.linalg.inv(poses[0])
    )
    assert end_rotation < 0.3
    assert end_translation < 0.3e-3
    # The steps are the changes of the pose: composed, they give it.
    composed = RigidMotion.identity()
    for step in steps[1:]:
        composed = step.motion @ composed
    np.testing.assert_allclose(composed.as_matrix(), tracker.object_pose.as_matrix(), atol=1e-9)


def test_static_frames_give_the_identity() -> None:
    frame = render_rigid_view(SCENE, START).to_frame(0, 0.0)
    step = estimate_frame_motion(frame, frame, intrinsics=K)
    assert step.valid and step.inliers == step.tracked > 100
    np.testing.assert_allclose(step.motion.rotation, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(step.motion.translation_m, 0.0, atol=1e-9)
    tracker = VisionMotionTracker(K)
    for _ in range(4):
        tracker.update(frame)
    np.testing.assert_allclose(tracker.object_pose.as_matrix(), np.eye(4), atol=1e-9)


def test_frames_without_depth_are_invalid_and_skipped() -> None:
    poses = _moving_poses(4)
    frames = list(SyntheticRigidSource(SCENE, poses))
    colour_only = _with_depth(frames[1], None)
    step = estimate_frame_motion(frames[0], colour_only, intrinsics=K)
    assert not step.valid and step.reason == "no depth"
    assert step.motion.points == 0 and np.array_equal(step.motion.rotation, np.eye(3))
    no_readings = _with_depth(frames[1], np.full((480, 640), np.nan, dtype=np.float32))
    assert estimate_frame_motion(no_readings, frames[1], intrinsics=K).reason == "no depth"

    # The tracker measures the frame after a depth-less one against the last with depth.
    tracker = VisionMotionTracker(K)
    tracker.update(frames[0])
    tracker.update(frames[1])
    assert tracker.update(colour_only).reason == "no depth"
    step = tracker.update(frames[3])
    assert step.valid
    rotation_error, translation_error = _errors(step.motion, poses[3] @ np.linalg.inv(poses[1]))
    assert rotation_error < 0.03 and translation_error < 0.05e-3
    tracker.reset()
    assert tracker.update(frames[3]).reason == "first frame"
    assert tracker.steps == 0


def test_missing_depth_on_part_of_the_object() -> None:
    poses = _moving_poses(3)
    views = [render_rigid_view(SCENE, pose) for pose in poses]
    frames = []
    for k, view in enumerate(views):
        depth = view.depth.copy()
        depth[:, :300] = np.nan  # about a third of the plate, on the left
        depth[250:262, :] = np.nan  # and a band across it
        frames.append(_with_depth(view.to_frame(k, k / 30.0), depth))
    full = estimate_frame_motion(views[1].to_frame(1, 0.0), views[2].to_frame(2, 0.0), intrinsics=K)
    step = estimate_frame_motion(frames[1], frames[2], intrinsics=K)
    assert step.valid and 20 <= step.tracked < full.tracked
    # Every point used keeps its distance from the holes.
    assert np.all(step.previous_xy[:, 0] > 300 + 9)
    rotation_error, translation_error = _errors(step.motion, poses[2] @ np.linalg.inv(poses[1]))
    assert rotation_error < 0.05 and translation_error < 0.05e-3


def test_masks_select_the_object() -> None:
    poses = _moving_poses(2)
    views = [render_rigid_view(SCENE, pose) for pose in poses]
    a, b = (view.to_frame(k, 0.0) for k, view in enumerate(views))
    truth = poses[1] @ np.linalg.inv(poses[0])
    near = object_mask_from_depth(views[0].depth, params=VisionMotionParams(mask="depth"))
    assert np.array_equal(near, views[0].object_mask)  # the background is at 0.8 m
    # The nearest surface piece is the plate less its depth edges.
    nearest = object_mask_from_depth(views[0].depth)
    assert not (nearest & ~views[0].object_mask).any()
    assert nearest.sum() > 0.8 * views[0].object_mask.sum()
    every = VisionMotionParams(mask="none")
    assert object_mask_from_depth(views[0].depth, params=every).all()
    # An object mask from another stage replaces the depth mask.
    given = estimate_frame_motion(
        a, b, intrinsics=K, params=every, object_mask=views[0].object_mask
    )
    assert given.valid
    assert _errors(given.motion, truth)[0] < 0.03
    # Without a background, "none" finds the object by its depth readings alone.
    bare = RigidScene(background_depth_m=None)
    a2, b2 = (render_rigid_view(bare, pose).to_frame(k, 0.0) for k, pose in enumerate(poses))
    step = estimate_frame_motion(a2, b2, intrinsics=K, params=every)
    assert step.valid
    rotation_error, translation_error = _errors(step.motion, truth)
    assert rotation_error < 0.03 and translation_error < 0.05e-3


def test_failures_are_values() -> None:
    far = render_rigid_view(SCENE, object2camera_from((0.0, 0.0, 0.7))).to_frame(0, 0.0)
    below = VisionMotionParams(mask="depth")
    assert estimate_frame_motion(far, far, intrinsics=K, params=below).reason == "no object pixels"
    flat = Frame(
        colour=np.full((480, 640, 3), 128, dtype=np.uint8),
        depth=np.full((480, 640), 0.3, dtype=np.float32),
        stamp_s=0.0,
        index=0,
    )
    step = estimate_frame_motion(flat, flat, intrinsics=K)
    assert not step.valid and step.reason == "too few corners" and step.corners == 0
    # The plate moved out of view: nothing tracks with depth on the object.
    frame = render_rigid_view(SCENE, START).to_frame(0, 0.0)
    gone = render_rigid_view(SCENE, object2camera_from((0.5, 0.0, 0.3))).to_frame(1, 0.0)
    step = estimate_frame_motion(frame, gone, intrinsics=K)
    assert not step.valid and step.reason in ("too few points", "too few inliers")


def test_rejects_bad_arguments() -> None:
    frame = render_rigid_view(SCENE, START).to_frame(0, 0.0)
    small = Intrinsics(width=320, height=240, fx=300.0, fy=300.0, cx=159.5, cy=119.5)
    with pytest.raises(InputError, match="intrinsics: expected size 640x480"):
        estimate_frame_motion(frame, frame, intrinsics=small)
    with pytest.raises(InputError, match=r"object_mask: expected a bool array of shape"):
        estimate_frame_motion(frame, frame, intrinsics=K, object_mask=np.ones((4, 4), bool))
    with pytest.raises(ConfigError, match="motion.vision.min_inliers: expected >= 3"):
        VisionMotionParams(min_inliers=2)
    with pytest.raises(ConfigError, match="motion.vision.mask"):
        dataclasses.replace(VisionMotionParams(), mask="ellipse")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="intrinsics: expected Intrinsics"):
        VisionMotionTracker(None)
