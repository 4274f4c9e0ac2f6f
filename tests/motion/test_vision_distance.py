"""The RGB-D motion path with the default settings from 0.3 m to 2.5 m, and on the demo.

Distance scenes: the exact plate renderer, the plate and its texture scaled with the
distance (it fills the same part of the image), a textured background twice as far, and
Gaussian depth noise growing with z² (``0.5 mm + 0.0015 z²``, not the model the defaults
assume), stored in 1 mm units as a recording would be.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gripsight.config import VisionMotionParams
from gripsight.frames import Frame
from gripsight.motion.vision import VisionMotionTracker, depth_edges, depth_noise_std_m
from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene, object_offset_px
from gripsight.synthetic.rigid import (
    RigidScene,
    SyntheticRigidSource,
    object2camera_from,
    rigid_motion_poses,
)

STEPS = 10
ROTATION_DEG = 3.0
TRANSLATION_M = 0.10
NOISE_FLOOR_M = 0.0005
NOISE_PER_M = 0.0015


def _true_noise_m(z_m: float) -> float:
    return NOISE_FLOOR_M + NOISE_PER_M * z_m * z_m


def _quantised(depth: NDArray[np.floating]) -> NDArray[np.float32]:
    return (np.rint(np.asarray(depth, dtype=np.float64) / 0.001) * 0.001).astype(np.float32)


def _angle_deg(rotation: NDArray[np.float64]) -> float:
    return float(np.degrees(Rotation.from_matrix(rotation).magnitude()))


def test_noise_model_grows_with_the_square_of_the_depth() -> None:
    params = VisionMotionParams()
    sigma = depth_noise_std_m([0.0, 1.0, 2.0], params=params)
    assert sigma[0] == pytest.approx(params.depth_noise_floor_m)
    assert sigma[2] - sigma[0] == pytest.approx(4 * (sigma[1] - sigma[0]))


def test_the_same_depth_step_is_an_edge_near_and_noise_far() -> None:
    # A 3 cm step: an object border at 0.3 m, within the depth noise at 2.5 m.
    for z_m, is_edge in ((0.3, True), (2.5, False)):
        depth = np.full((24, 24), z_m, dtype=np.float32)
        depth[:, 12:] += 0.03
        assert bool(depth_edges(depth).any()) is is_edge


@pytest.mark.parametrize("z_m", [0.3, 1.0, 2.5])
def test_a_known_motion_is_recovered_at_every_distance(z_m: float) -> None:
    scale = z_m / 0.3
    scene = RigidScene(
        object_size_m=(0.08 * scale, 0.06 * scale),
        texel_m=0.00025 * scale,
        background_depth_m=2.0 * z_m,
        seed=3,
    )
    poses = rigid_motion_poses(
        object2camera_from((0.0, 0.0, z_m), (12.0, -10.0, 5.0)),
        frames=STEPS + 1,
        rotation_deg_per_frame=np.array([0.6, 0.8, 0.0]) * ROTATION_DEG / STEPS,
        translation_m_per_frame=np.array([0.6, 0.48, 0.64]) * TRANSLATION_M / STEPS,
    )
    rng = np.random.default_rng(11)
    tracker = VisionMotionTracker(scene.intrinsics)
    steps = []
    for frame in SyntheticRigidSource(scene, poses):
        assert frame.depth is not None
        depth = frame.depth + rng.standard_normal(frame.depth.shape) * _true_noise_m(z_m)
        noisy = Frame(colour=frame.colour, depth=_quantised(depth), stamp_s=frame.stamp_s,
                      index=frame.index)
        steps.append(tracker.update(noisy))
    assert all(step.valid for step in steps[1:]), [step.reason for step in steps[1:]]
    truth = poses[-1] @ np.linalg.inv(poses[0])
    pose = tracker.object_pose.as_matrix()
    rotation_error = _angle_deg(pose[:3, :3] @ truth[:3, :3].T)
    translation_error = float(np.linalg.norm(pose[:3, 3] - truth[:3, 3]))
    # Tolerances grow with the distance (achieved with 20 steps: 0.17, 0.30, 0.45 deg and
    # 0.7, 3.4, 15.6 mm at 0.3, 1, 2.5 m).
    assert rotation_error < 0.4 + 0.2 * z_m
    assert translation_error < 3.0 * _true_noise_m(z_m) + 0.001


def test_demo_box_held_then_sliding_reads_as_translation() -> None:
    """The demo box, held still while the table moves behind it, then sliding down."""
    scene = demo_scene()
    source = SyntheticGraspSource(scene)
    onset = scene.slip_onset_frame
    assert onset is not None
    tracker = VisionMotionTracker(source.info.intrinsics)
    held_deg = []
    first = onset - 40  # the lift is on: the table slides down behind the box
    for index in range(first, scene.frames):
        frame = source.render(index)
        assert frame.depth is not None
        tracker.update(Frame(colour=frame.colour, depth=_quantised(frame.depth),
                             stamp_s=frame.stamp_s, index=index))
        if index < onset:
            held_deg.append(_angle_deg(tracker.object_pose.rotation))
            assert np.linalg.norm(tracker.object_pose.translation_m) < 0.002
    assert max(held_deg) < 1.0
    assert _angle_deg(tracker.object_pose.rotation) < 2.0
    # The box slid 50 px down the image at about 0.175 m: some 14.6 mm along +y.
    slide_px = object_offset_px(scene, scene.frames - 1)[1]
    expected_m = slide_px * 0.175 / source.info.intrinsics.fy
    tx, ty, tz = tracker.object_pose.translation_m
    assert ty == pytest.approx(expected_m, abs=0.003)
    assert abs(tx) < 0.003 and abs(tz) < 0.003
