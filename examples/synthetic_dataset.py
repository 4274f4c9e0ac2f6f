"""Write a labelled dataset of varied synthetic grasps, to try `gripsight evaluate` on.

    python examples/synthetic_dataset.py OUT_DIR [--sequences 24] [--size 320x240] [--seed 1]

Half the grasps slip (0.3 to 3 px a frame, mostly downwards), half are held; half the
objects are textured; some are squeezed sideways, partly occluded, or seen against
moving clutter. Every sequence is written in the gripsight sequence format, and the
gripper's finger calibration (the same for every sequence) to OUT_DIR/gripper.toml.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
import tomli_w

from gripsight.config import Config, FingerParams, SlipParams, config_to_dict
from gripsight.sinks.sequence import SequenceWriter
from gripsight.synthetic.grasp import (
    GraspScene,
    Squeeze,
    SyntheticGraspSource,
    finger_calibration,
)


def scenes(count: int, width: int, height: int, seed: int) -> list[tuple[str, GraspScene]]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        slips = i % 2 == 0
        textured = (i // 2) % 2 == 0
        frames = 90
        onset = int(rng.integers(45, 70)) if slips else None
        scene = GraspScene(
            width=width, height=height, fps=30.0, frames=frames, seed=int(rng.integers(1 << 30)),
            object_textured=textured,
            lift_start_frame=int(rng.integers(20, 35)),
            lift_speed_px_per_frame=float(rng.uniform(0.5, 2.5)) * width / 640,
            slip_onset_frame=onset,
            slip_speed_px_per_frame=float(rng.choice([0.3, 0.8, 1.5, 3.0])) * width / 640,
            slip_direction_deg=float(rng.uniform(60, 120)),
            slip_frames=int(rng.integers(10, 20)),
            squeeze=Squeeze(start_frame=40, frames=10, stretch=1.06) if rng.random() < 0.2
            else None,
            occluder=float(rng.choice([0.0, 0.0, 0.3])),
            background_motion=(float(rng.uniform(-2, 2)), float(rng.uniform(-1, 1))),
        )
        kind = "slip" if slips else "held"
        out.append((f"{'textured' if textured else 'plain'}/{kind}-{i:03d}", scene))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--sequences", type=int, default=24)
    parser.add_argument("--size", default="320x240", help="WIDTHxHEIGHT")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.lower().split("x"))
    for name, scene in scenes(args.sequences, width, height, args.seed):
        source = SyntheticGraspSource(scene)
        info = source.info
        with SequenceWriter(args.out / name, fps=info.fps, intrinsics=info.intrinsics,
                            camera=info.camera, label=info.label, object=info.object) as writer:
            for frame in source:
                writer.write(frame)
        print(f"{name}: slip={info.label.slip} onset={info.label.onset_frame}")
    # The gripper is the same in every sequence: one finger calibration for the dataset.
    left, right = finger_calibration(GraspScene(width=width, height=height))
    fingers = FingerParams(left_closure_to_x_px=left, right_closure_to_x_px=right)
    config = Config(slip=dataclasses.replace(SlipParams(), fingers=fingers))
    calibration = config_to_dict(config)["slip"]["fingers"]
    text = tomli_w.dumps({"slip": {"fingers": calibration}})
    (args.out / "gripper.toml").write_text(text, encoding="utf-8")
    print(f"finger calibration: {args.out / 'gripper.toml'} "
          f"(gripsight evaluate {args.out} --config {args.out / 'gripper.toml'})")


if __name__ == "__main__":
    main()
