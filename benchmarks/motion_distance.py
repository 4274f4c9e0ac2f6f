"""The RGB-D motion path at 0.3 m, 1 m and 2.5 m with depth noise growing with z², and on
the built-in demo sample.

Distance scenes: the exact plate renderer of ``gripsight.synthetic.rigid``, the
plate (8 x 6 cm at 0.3 m) and its texture scaled with the distance so that it fills the
same part of the image, a textured background twice as far, 640 x 480. Over 20 steps the
plate turns 3° about (0.6, 0.8, 0) through its centre and moves 10 cm along
(0.6, 0.48, 0.64) (sideways and away). Gaussian depth noise of standard deviation
``0.5 mm + 0.0015 z²`` (z in metres: 0.15 % at 1 m, a RealSense D4xx-like growth; not the
model the defaults assume) is drawn per pixel and frame from a literal seed, and the depth
is stored in 1 mm units as a recording would. Errors are those of the final pose
against the truth, ``poses[-1] @ inv(poses[0])``; "judged" is the fraction of the 20
steps the tracker could measure.

Demo: ``SyntheticGraspSource(demo_scene())`` with 1 mm depth units (as ``gripsight demo
--save`` writes it): the largest rotation of the pose while the box is held still (frames
before the slip at frame 95), the rotation and translation at the end (the box has slid
about 50 px, some 14 mm, down the image and stopped).

Only public APIs present in earlier versions are used, so the same script measures the
code before a change (``PYTHONPATH`` pointing at that tree).

    python benchmarks/motion_distance.py [--skip-demo]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gripsight.frames import Frame
from gripsight.motion.vision import VisionMotionTracker
from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene
from gripsight.synthetic.rigid import (
    RigidScene,
    SyntheticRigidSource,
    object2camera_from,
    rigid_motion_poses,
)

DISTANCES_M = (0.3, 1.0, 2.5)
STEPS = 20
ROTATION_DEG = 3.0
ROTATION_AXIS = np.array([0.6, 0.8, 0.0])
TRANSLATION_M = 0.10
TRANSLATION_AXIS = np.array([0.6, 0.48, 0.64])
NOISE_FLOOR_M = 0.0005
NOISE_PER_M = 0.0015
DEPTH_UNIT_M = 0.001
REFERENCE_DEPTH_M = 0.3  # the plate's size and texture are those of RigidScene() here


def distance_scene(depth_m: float) -> tuple[RigidScene, NDArray[np.float64]]:
    """The scaled plate at ``depth_m`` and its poses."""
    scale = depth_m / REFERENCE_DEPTH_M
    scene = RigidScene(
        object_size_m=(0.08 * scale, 0.06 * scale),
        texel_m=0.00025 * scale,
        background_depth_m=2.0 * depth_m,
        seed=3,
    )
    start = object2camera_from((0.0, 0.0, depth_m), (12.0, -10.0, 5.0))
    poses = rigid_motion_poses(
        start,
        frames=STEPS + 1,
        rotation_deg_per_frame=ROTATION_AXIS * ROTATION_DEG / STEPS,
        translation_m_per_frame=TRANSLATION_AXIS * TRANSLATION_M / STEPS,
        pivot="object",
    )
    return scene, poses


def noisy(frame: Frame, rng: np.random.Generator) -> Frame:
    """Depth noise growing with z², then 1 mm depth units."""
    assert frame.depth is not None
    depth = frame.depth.astype(np.float64)
    sigma = NOISE_FLOOR_M + NOISE_PER_M * depth * depth
    depth = depth + rng.standard_normal(depth.shape) * sigma
    depth = (np.rint(depth / DEPTH_UNIT_M) * DEPTH_UNIT_M).astype(np.float32)
    return Frame(colour=frame.colour, depth=depth, stamp_s=frame.stamp_s, index=frame.index)


def pose_errors(pose: NDArray[np.float64], truth: NDArray[np.float64]) -> tuple[float, float]:
    """Rotation error in degrees, translation error in metres."""
    delta = Rotation.from_matrix(pose[:3, :3] @ truth[:3, :3].T)
    return float(np.degrees(delta.magnitude())), float(np.linalg.norm(pose[:3, 3] - truth[:3, 3]))


def run_distance(depth_m: float) -> tuple[float, float, float, float]:
    scene, poses = distance_scene(depth_m)
    source = SyntheticRigidSource(scene, poses)
    tracker = VisionMotionTracker(scene.intrinsics)
    rng = np.random.default_rng(11)
    judged = 0
    start = time.perf_counter()
    for k, frame in enumerate(source):
        step = tracker.update(noisy(frame, rng))
        judged += k > 0 and step.valid
    seconds = (time.perf_counter() - start) / len(poses)
    rotation, translation = pose_errors(
        tracker.object_pose.as_matrix(), poses[-1] @ np.linalg.inv(poses[0])
    )
    return rotation, translation, judged / STEPS, seconds


def run_demo() -> tuple[float, float, NDArray[np.float64], int]:
    scene = demo_scene()
    source = SyntheticGraspSource(scene)
    tracker = VisionMotionTracker(source.info.intrinsics)
    onset = scene.slip_onset_frame or scene.frames
    held_max = 0.0
    invalid = 0
    for k, frame in enumerate(source):
        assert frame.depth is not None
        depth = (np.rint(frame.depth / DEPTH_UNIT_M) * DEPTH_UNIT_M).astype(np.float32)
        step = tracker.update(
            Frame(
                colour=frame.colour,
                depth=depth,
                stamp_s=frame.stamp_s,
                index=frame.index,
                gripper=frame.gripper,
            )
        )
        invalid += k > 0 and not step.valid
        angle = float(np.degrees(Rotation.from_matrix(tracker.object_pose.rotation).magnitude()))
        if k < onset:
            held_max = max(held_max, angle)
    end = float(np.degrees(Rotation.from_matrix(tracker.object_pose.rotation).magnitude()))
    return held_max, end, tracker.object_pose.translation_m.copy(), invalid


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-demo", action="store_true")
    args = parser.parse_args()
    print(f"{STEPS} steps, {ROTATION_DEG:g} deg and {100 * TRANSLATION_M:g} cm in all")
    print("| distance m | rotation error deg | translation error mm | judged | s/frame |")
    print("|---:|---:|---:|---:|---:|")
    for depth_m in DISTANCES_M:
        rotation, translation, judged, seconds = run_distance(depth_m)
        print(
            f"| {depth_m:g} | {rotation:.3f} | {1000 * translation:.2f} | "
            f"{100 * judged:.0f} % | {seconds:.3f} |"
        )
    if not args.skip_demo:
        held, end, t, invalid = run_demo()
        print(
            f"demo: largest rotation while held {held:.2f} deg; at the end {end:.2f} deg, "
            f"translation ({1000 * t[0]:.1f}, {1000 * t[1]:.1f}, {1000 * t[2]:.1f}) mm; "
            f"{invalid} frames not judged"
        )


if __name__ == "__main__":
    main()
