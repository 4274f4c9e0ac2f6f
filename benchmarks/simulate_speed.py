"""Seconds per simulated trial of ``gripsight simulate``, by image size and camera.

Each setting simulates the same trials (seed 0, trials 0 .. N-1, 3 s at 30 fps) in this
process and writes them to a temporary folder. The baseline is the physics alone (one
run of the trial without cameras, as the labelling pass does); the ratio says how many
times longer the whole trial takes: physics twice, rendering, the depth model and the
PNG files. The last rows run the same trials with one and with two worker processes.

    python benchmarks/simulate_speed.py [--trials 4]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

from gripsight.synthetic.physics.generate import SimulationParams, simulate_dataset, simulate_trial
from gripsight.synthetic.physics.scenario import draw_trial
from gripsight.synthetic.physics.world import GraspWorld


def physics_seconds(trials: int, params: SimulationParams) -> float:
    total = 0.0
    for index in range(trials):
        spec = draw_trial(0, index, duration_s=params.duration_s, fps=params.fps)
        started = time.perf_counter()
        with GraspWorld(spec) as world:
            for frame in range(spec.frames):
                world.step_to(frame / spec.fps)
                world.state()
        total += time.perf_counter() - started
    return total / trials


def trial_seconds(trials: int, params: SimulationParams, out: Path) -> float:
    total = 0.0
    for index in range(trials):
        spec = draw_trial(0, index, duration_s=params.duration_s, fps=params.fps)
        started = time.perf_counter()
        simulate_trial(spec, out, params, overwrite=True)
        total += time.perf_counter() - started
    return total / trials


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=4)
    args = parser.parse_args()
    base = SimulationParams()
    physics = physics_seconds(args.trials, base)
    print(f"{args.trials} trials of {base.duration_s:g} s at {base.fps:g} fps, one process")
    print(f"{'setting':<34}{'s/trial':>9}{'ms/frame':>10}{'x physics':>11}")
    frames = round(base.duration_s * base.fps)
    print(f"{'physics only (baseline)':<34}{physics:>9.2f}{physics / frames * 1000:>10.1f}"
          f"{1.0:>11.2f}")
    settings = [
        ("320x240, wrist", dataclasses.replace(base, width=320, height=240)),
        ("640x480, wrist (default)", base),
        ("320x240, wrist + head", dataclasses.replace(base, width=320, height=240,
                                                     cameras=("wrist", "head"))),
        ("640x480, wrist + head", dataclasses.replace(base, cameras=("wrist", "head"))),
    ]
    with tempfile.TemporaryDirectory(prefix="gripsight-bench-") as tmp:
        for label, params in settings:
            seconds = trial_seconds(args.trials, params, Path(tmp) / label.split(",")[0])
            print(f"{label:<34}{seconds:>9.2f}{seconds / frames * 1000:>10.1f}"
                  f"{seconds / physics:>11.1f}")
        print(f"\n{args.trials} trials at 640x480, wrist: wall time of the whole dataset")
        print(f"{'workers':<34}{'s/trial':>9}{'x 1 worker':>11}")
        one = None
        for workers in (1, 2):
            started = time.perf_counter()
            simulate_dataset(Path(tmp) / f"w{workers}", args.trials, params=base,
                             workers=workers)
            seconds = (time.perf_counter() - started) / args.trials
            one = one or seconds
            print(f"{workers:<34}{seconds:>9.2f}{seconds / one:>11.2f}")


if __name__ == "__main__":
    main()
