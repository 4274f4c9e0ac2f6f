"""Regenerate the figures of docs/slip.md, grasp.md, tactile.md and motion.md from built-in scenes.

    python docs/figures/make_figures.py
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2

from gripsight.config import FingerParams, SlipParams
from gripsight.slip.detector import SlipDetector
from gripsight.slip.draw import draw_slip
from gripsight.sources.synthetic import SyntheticGraspSource, demo_scene, finger_calibration

HERE = Path(__file__).resolve().parent
WANTED = {40: "demo_lift_no_slip.png", 100: "demo_slip.png"}


def grasp_figure() -> None:
    """A held frame of the synthetic head-camera scene, drawn as the grasp video draws it."""
    from gripsight.config import GraspParams
    from gripsight.grasp.draw import draw_grasp
    from gripsight.grasp.monitor import assess_grasp
    from gripsight.sources.synthetic_head import HeadScene, render_head_view

    frame = render_head_view(HeadScene(seed=1, grasp_frame=0), 6).frame
    params = dataclasses.replace(GraspParams(), full_frame_masks=True)
    status = assess_grasp(frame.colour, frame.depth, params=params)
    image = draw_grasp(frame.colour, status, panels=True)
    small = cv2.resize(image, (image.shape[1] // 2, image.shape[0] // 2),
                       interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(HERE / "grasp_frame.png"), cv2.cvtColor(small, cv2.COLOR_RGB2BGR))


def tactile_figure() -> None:
    """A synthetic pin array at the peak of its rotation, tracked as `gripsight tactile --video`."""
    from gripsight.config import TactileParams
    from gripsight.sources.synthetic_tactile import SyntheticTactileSource, TactileScene
    from gripsight.tactile.draw import draw_tactile
    from gripsight.tactile.tracker import TactileTracker

    scene = TactileScene(frames=26, rotation_period_s=10.0, twist_per_deg=0.3, seed=1)
    tracker = TactileTracker(TactileParams())
    for frame in SyntheticTactileSource(scene):
        analysis = tracker.analyse(frame)
    image = draw_tactile(frame.colour, analysis, gain=1.0)
    cv2.imwrite(str(HERE / "tactile_tracks.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))


def motion_figure() -> None:
    """S3's continuous-track scenario from simulated slip-sensor readings."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from gripsight.motion.plot import plot_track
    from gripsight.motion.sensors import SlipSensor, simulate_readings
    from gripsight.motion.track import sensor_track, track_rows

    x, z = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    sensors = (
        SlipSensor.make("left_top", (0.0, 0.034, 0.012), x, z),
        SlipSensor.make("left_bottom", (0.0, 0.034, -0.012), x, z),
        SlipSensor.make("right", (0.0, -0.034, 0.0), x, z),
    )
    step = Rotation.from_euler("x", 2.0, degrees=True).as_matrix()
    readings = simulate_readings(sensors, [step] * 30, [np.array([0.002, 0.0, 0.0])] * 30)
    steps, poses = sensor_track(sensors, readings)
    plot_track(
        HERE / "motion_track.png",
        track_rows(poses, steps),
        points_m=np.stack([s.position_m for s in sensors]),
        poses=[p.as_matrix() for p in poses],
        title="60 mm along X with 60 deg about X, 30 states (S3's continuous track)",
    )


def main() -> None:
    motion_figure()
    tactile_figure()
    grasp_figure()
    scene = demo_scene()
    left, right = finger_calibration(scene)
    params = dataclasses.replace(
        SlipParams(), fingers=FingerParams(left_closure_to_x_px=left, right_closure_to_x_px=right)
    )
    detector = SlipDetector(params)
    for frame in SyntheticGraspSource(scene):
        analysis = detector.analyse(frame)
        if frame.index in WANTED:
            image = draw_slip(frame, analysis, threshold_px=params.threshold_px)
            small = cv2.resize(image, (image.shape[1] // 2, image.shape[0] // 2),
                               interpolation=cv2.INTER_AREA)
            cv2.imwrite(str(HERE / WANTED[frame.index]), cv2.cvtColor(small, cv2.COLOR_RGB2BGR))
        if frame.index >= max(WANTED):
            break


if __name__ == "__main__":
    main()
