"""Write a labelled dataset of synthetic head-camera grasps, for `gripsight evaluate --task grasp`.

    python examples/synthetic_head_dataset.py OUT_DIR [--sequences 12] [--frames 40] [--seed 1]

Each sequence is seen from a robot's head camera (the arm enters from the image bottom):
the gripper, open and resting on the table or hovering, closes on a box and lifts it;
some drop it again, some never grasp. A gripper-coloured box stands on the table as a
distractor, and depth has holes where a real sensor has none. Every frame is labelled
``held``; every sequence carries five calibration images of the gripper with masks.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from gripsight.sinks.sequence import SequenceWriter, write_calibration_images
from gripsight.synthetic.head import (
    HeadScene,
    SyntheticHeadSource,
    render_calibration_images,
)


def scenes(count: int, frames: int, seed: int) -> list[tuple[str, HeadScene]]:
    """``count`` varied scenes, named by what happens in them."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        kind = ("held", "dropped", "empty")[i % 3]
        grasp = int(rng.integers(frames // 5, frames // 2)) if kind != "empty" else None
        drop = int(rng.integers(grasp + 5, frames - 2)) if kind == "dropped" and grasp else None
        scene = HeadScene(
            frames=frames, seed=int(rng.integers(1 << 30)), grasp_frame=grasp,
            drop_frame=drop, rest_on_table=bool(rng.random() < 0.5),
            missing_as_zero=bool(rng.random() < 0.3),
            edge_holes=float(rng.uniform(0.0, 0.4)),
            depth_noise_m=float(rng.uniform(0.0005, 0.003)),
        )
        out.append((f"{kind}-{i:03d}", scene))
    return out


def write_dataset(out: Path, count: int, frames: int, seed: int) -> list[Path]:
    """Write the dataset; returns the sequence folders."""
    written = []
    for name, scene in scenes(count, frames, seed):
        source = SyntheticHeadSource(scene)
        info = source.info
        folder = out / name
        with SequenceWriter(folder, fps=info.fps, intrinsics=info.intrinsics,
                            camera=info.camera, label=info.label, object=info.object) as w:
            for frame in source:
                w.write(frame)
        write_calibration_images(folder, render_calibration_images(seed=scene.seed % 1000))
        written.append(folder)
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--sequences", type=int, default=12)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    for folder in write_dataset(args.out, args.sequences, args.frames, args.seed):
        print(folder)


if __name__ == "__main__":
    main()
