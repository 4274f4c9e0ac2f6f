"""Regenerate the figures of docs/slip.md, grasp.md, tactile.md, motion.md and simulate.md.

    python docs/figures/make_figures.py
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2

from gripsight.config import FingerParams, SlipParams
from gripsight.slip.detector import SlipDetector
from gripsight.slip.draw import draw_slip
from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene, finger_calibration

HERE = Path(__file__).resolve().parent
WANTED = {40: "demo_lift_no_slip.png", 100: "demo_slip.png"}


def grasp_figure() -> None:
    """A held frame of the synthetic head-camera scene, drawn as the grasp video draws it."""
    from gripsight.config import GraspParams
    from gripsight.grasp.draw import draw_grasp
    from gripsight.grasp.monitor import assess_grasp
    from gripsight.synthetic.head import HeadScene, render_head_view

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
    from gripsight.synthetic.tactile import SyntheticTactileSource, TactileScene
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


def simulate_figure() -> None:
    """One simulated trial of each kind: wrist and head frames, and the labels' motion."""
    import tempfile

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from gripsight.synthetic.physics.generate import (
        SimulationParams,
        _labels,
        _run_physics,
        simulate_trial,
    )
    from gripsight.synthetic.physics.scenario import TRIAL_KINDS, draw_trial

    params = SimulationParams(width=320, height=240, cameras=("wrist", "head"))
    kinds = list(TRIAL_KINDS)
    fig, axes = plt.subplots(3, len(kinds), figsize=(3.0 * len(kinds), 7.2),
                             gridspec_kw={"height_ratios": [1, 1, 1.1]})
    with tempfile.TemporaryDirectory() as tmp:
        for column, kind in enumerate(kinds):
            spec = draw_trial(0, column, kind=kind)
            result = simulate_trial(spec, tmp, params)
            labels = _labels(spec, _run_physics(spec), params.labels)
            shown = labels.onset_frame + 8 if labels.onset_frame is not None else 60
            shown = min(shown, spec.frames - 1)
            for row, folder in enumerate(result.sequences):
                image = cv2.imread(str(folder / "rgb" / f"{shown:06d}.png"))[:, :, ::-1]
                axes[row, column].imshow(image)
                axes[row, column].set_axis_off()
            axes[0, column].set_title(f"{kind}: frame {shown}", fontsize=10)
            t = np.arange(spec.frames) / spec.fps
            ax = axes[2, column]
            ax.plot(t, labels.displacement_m * 1000, label="moved in palm (mm)")
            ax.plot(t, labels.rotation_deg, label="turned in palm (deg)")
            ax.axhline(2.0, color="grey", lw=0.8, ls="--")
            ax.axvline(spec.lift_start_s, color="green", lw=0.8)
            if labels.onset_frame is not None:
                ax.axvline(labels.onset_frame / spec.fps, color="red", lw=0.8)
            top = max(labels.displacement_m.max() * 1000, labels.rotation_deg.max())
            if top > 30:
                ax.text(0.05, 0.92, f"up to {top:.0f}", transform=ax.transAxes, fontsize=8)
            ax.set_ylim(0, 30 if top > 30 else max(5.0, top * 1.2))
            ax.set_xlabel("s")
            ax.set_title(f"slip={int(labels.slip)} held at end={int(labels.held_at_end)}",
                         fontsize=9)
        axes[2, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle("gripsight simulate: wrist camera (top), head camera (middle); the object's "
                 "motion in the palm, 2 mm / 2 deg threshold, lift start (green), onset (red)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(HERE / "simulate_trials.png", dpi=80)
    plt.close(fig)


def reference_figure() -> None:
    """The default wrist-camera detector on the built-in sample: the object it found, and
    its displacement against the settled grasp, frame by frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from gripsight.slip.reference import ReferenceSlipDetector

    source = SyntheticGraspSource(demo_scene())
    detector = ReferenceSlipDetector(SlipParams(), intrinsics=source.info.intrinsics)
    shown = {40: "lift, held", 100: "slipping"}
    pictures: dict[int, np.ndarray] = {}
    scores: list[float] = []
    settled = None
    for frame in source:
        analysis = detector.analyse(frame)
        event = analysis.event
        if event.valid and settled is None:
            settled = frame.index
        scores.append(event.displacement_mm if event.valid else np.nan)
        mask = None if analysis.object is None else analysis.object.mask
        if frame.index in shown and mask is not None:
            image = frame.colour.copy()
            outline, _ = cv2.findContours(mask.astype(np.uint8),
                                          cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(image, outline, -1, (40, 220, 60), 3)
            pictures[frame.index] = image
    threshold = SlipParams().reference.threshold_mm
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 3.4),
                             gridspec_kw={"width_ratios": [1, 1, 1.6]})
    for ax, (index, title) in zip(axes[:2], shown.items(), strict=True):
        ax.imshow(pictures[index])
        ax.set_title(f"frame {index}: {title} (object outlined)", fontsize=9)
        ax.axis("off")
    ax = axes[2]
    ax.plot(scores, color="tab:blue", label="displacement_mm")
    ax.axhline(threshold, color="grey", ls="--", label=f"threshold_mm = {threshold:g}")
    if settled is not None:
        ax.axvline(settled, color="tab:green", ls=":", label=f"grasp settled ({settled})")
    ax.axvline(30, color="tab:orange", ls=":", label="lift starts (30)")
    ax.axvline(95, color="tab:red", ls=":", label="slip onset (95)")
    ax.set_xlabel("frame")
    ax.set_ylabel("mm since the settled grasp")
    ax.set_ylim(0, max(8.0, float(np.nanmax(scores)) * 1.05))
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(HERE / "reference_demo.png", dpi=80)
    plt.close(fig)


def main() -> None:
    reference_figure()
    simulate_figure()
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
