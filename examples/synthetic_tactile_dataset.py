"""Write synthetic tactile sequences with robot ground truth, to try the tactile tracking on.

    python examples/synthetic_tactile_dataset.py OUT_DIR --sequences N --seed S
        [--frames 300] [--fps 10] [--marker dark|bright]

Each sequence is a camera's view of a marker array on a soft pillow while a robot moves a
head on it, as in S1 §2.2: a rotation about the pillow's y axis (the markers shift along
image x), a press into the pillow along z (the mean brightness follows it about 2 s
late), or both at once. Periods, amplitudes, the marker shift per degree, the brightness
response, its delay, the noise and the array layout vary from sequence to sequence.
Every sequence folder holds the frames in the gripsight sequence format, the robot's
end-effector trajectory in its own frame at 10 Hz (``trajectory.csv``, S1 §2.2.2) and
the parameters it was generated from (``scene.json``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from gripsight.evaluation.trajectory import Trajectory, write_trajectory
from gripsight.sinks.sequence import SequenceWriter
from gripsight.synthetic.tactile import (
    MarkerPolarity,
    SyntheticTactileSource,
    TactileScene,
    robot_trajectory,
)

#: S1 §2.2.2: the robot's pose was recorded at 10 Hz.
ROBOT_RATE_HZ = 10.0


def scenes(
    count: int, frames: int, fps: float, seed: int, marker: MarkerPolarity
) -> list[tuple[str, TactileScene]]:
    """``count`` varied scenes, named by the movement in them."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        kind = ("rotation", "press", "both")[i % 3]
        rotates, presses = kind != "press", kind != "rotation"
        scene = TactileScene(
            frames=frames,
            fps=fps,
            hexagonal=bool(rng.random() < 0.5),
            pitch_px=float(rng.uniform(20.0, 28.0)),
            radius_px=float(rng.uniform(3.0, 5.0)),
            marker=marker,
            rotation_amplitude_deg=float(rng.uniform(6.0, 14.0)) if rotates else 0.0,
            rotation_period_s=float(rng.uniform(6.0, 15.0)),
            press_amplitude_m=float(rng.uniform(0.0015, 0.004)) if presses else 0.0,
            press_period_s=float(rng.uniform(6.0, 15.0)),
            px_per_deg=float(rng.uniform(0.8, 2.5)),
            twist_per_deg=float(rng.uniform(-0.05, 0.05)),
            brightness_per_mm=float(rng.uniform(0.03, 0.08)),
            hysteresis_s=float(rng.uniform(1.5, 2.5)),
            noise_std=float(rng.uniform(0.5, 4.0)),
            seed=int(rng.integers(1 << 30)),
        )
        out.append((f"{kind}-{i:03d}", scene))
    return out


def write_dataset(
    out: Path, count: int, frames: int, fps: float, seed: int, marker: MarkerPolarity
) -> list[Path]:
    """Write the dataset; returns the sequence folders."""
    written = []
    for name, scene in scenes(count, frames, fps, seed, marker):
        source = SyntheticTactileSource(scene)
        info = source.info
        folder = out / name
        with SequenceWriter(folder, fps=info.fps, camera=info.camera, object=info.object) as w:
            for frame in source:
                w.write(frame)
        stamps_s, positions_m, quaternions_xyzw = robot_trajectory(scene, rate_hz=ROBOT_RATE_HZ)
        write_trajectory(
            folder / "trajectory.csv",
            Trajectory(
                stamps_s=stamps_s, positions_m=positions_m, quaternions_xyzw=quaternions_xyzw
            ),
        )
        document = dataclasses.asdict(scene)
        (folder / "scene.json").write_text(json.dumps(document, indent=2) + "\n")
        written.append(folder)
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--sequences", type=int, default=6)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--fps", type=float, default=10.0)
    parser.add_argument("--marker", choices=("dark", "bright"), default="bright")
    args = parser.parse_args()
    for folder in write_dataset(
        args.out, args.sequences, args.frames, args.fps, args.seed, args.marker
    ):
        print(folder)


if __name__ == "__main__":
    main()
