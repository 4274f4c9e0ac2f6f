"""S3's continuous-track scenario from simulated slip-sensor readings, against noise.

S3 ("Continuous track detection"): the object is moved 60 mm along X while turned 60
degrees about X. Three sensors sit on a parallel gripper's fingers (two on the left at
z = +-12 mm, one on the right, the fingers 68 mm apart, measuring along x and z); the
motion is cut into ``--states`` equal steps, the ideal readings are computed (the contact
points' motion projected onto each sensor's plane) and Gaussian noise is added to every
reading. The table gives the error of the last pose, median and 95th percentile over
``--trials`` noise draws, for S3's registration alone (``--paper``) and gripsight's
default (registration then the in-plane refinement), and the time per state.

    python benchmarks/motion_s3.py [--states 30] [--trials 100] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial.transform import Rotation

from gripsight.config import MotionParams
from gripsight.motion.sensors import SlipSensor, simulate_readings
from gripsight.motion.track import sensor_track, track_rows

NOISE_MM = (0.0, 0.005, 0.01, 0.02, 0.05, 0.1)


def sensors() -> tuple[SlipSensor, ...]:
    x, z = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    return (
        SlipSensor.make("left_top", (0.0, 0.034, 0.012), x, z),
        SlipSensor.make("left_bottom", (0.0, 0.034, -0.012), x, z),
        SlipSensor.make("right", (0.0, -0.034, 0.0), x, z),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=30)
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    geometry = sensors()
    rotation = Rotation.from_euler("x", 60.0 / args.states, degrees=True).as_matrix()
    shift = np.array([0.060 / args.states, 0.0, 0.0])
    clean = simulate_readings(geometry, [rotation] * args.states, [shift] * args.states)
    print(
        f"60 mm along X with 60 deg about X in {args.states} states; {args.trials} noise "
        f"draws per row, seed {args.seed}\n"
    )
    print(
        "| noise per reading mm | solver | rx error deg med / p95 | rx error % med "
        "| tx error mm med / p95 | other axes deg p95 | ms per state |"
    )
    print("|---:|---|---|---:|---|---:|---:|")
    for noise_mm in NOISE_MM:
        for label, params in (
            ("S3 (--paper)", MotionParams(refine=False)),
            ("default", MotionParams()),
        ):
            rx, tx, other = [], [], []
            spent = 0.0
            for _ in range(args.trials if noise_mm > 0 else 1):
                readings = clean + rng.normal(scale=noise_mm / 1000.0, size=clean.shape)
                t0 = time.perf_counter()
                steps, poses = sensor_track(geometry, readings, params=params)
                spent += time.perf_counter() - t0
                last = track_rows(poses, steps)[-1]
                rx.append(abs(last.rx_deg - 60.0))
                tx.append(abs(last.tx_m - 0.060) * 1000.0)
                other.append(max(abs(last.ry_deg), abs(last.rz_deg)))
            runs = args.trials if noise_mm > 0 else 1
            print(
                f"| {noise_mm:g} | {label} | {np.median(rx):.3g} / {np.percentile(rx, 95):.3g} "
                f"| {100 * np.median(rx) / 60:.2f} | {np.median(tx):.3g} / "
                f"{np.percentile(tx, 95):.3g} | {np.percentile(other, 95):.3g} "
                f"| {1000 * spent / (runs * args.states):.2f} |"
            )


if __name__ == "__main__":
    main()
