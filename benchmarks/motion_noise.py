"""Accuracy and speed of the S3 rigid-motion solvers against noise on the contact points.

For each noise level (isotropic Gaussian, standard deviation per axis) and point count
(3: a triangle like three fingertip contacts with sides of 3 to 7 cm; 10: points spread
uniformly over a 5 cm cube), random motions of up to 30 degrees about a random axis and up
to 20 mm along a random direction are applied and recovered by ``svd`` and ``horn``. The
points lie around the origin of their frame, so the translation error is not inflated by
a lever arm. Rotation error is the angle of ``R_est R_true^T``; translation error the
length of ``t_est - t_true``. Times are per call of ``estimate_rigid_motion`` (validation
included), the fastest of three passes over the same trials in this run.

    python benchmarks/motion_noise.py [--trials 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gripsight.motion.registration import estimate_rigid_motion

NOISE_MM = (0.0, 0.05, 0.1, 0.2, 0.5, 1.0)
POINTS = (3, 10)
MAX_ANGLE_DEG = 30.0
MAX_SHIFT_M = 0.020
TRIANGLE_SIDES_M = (0.03, 0.07)  # three fingertip contacts
CLOUD_SPREAD_M = 0.05
TIMING_REPEATS = 3  # the fastest of these passes over the trials is reported


def triangle(rng: np.random.Generator) -> NDArray[np.float64]:
    """Three points, every side between 3 and 7 cm, centred on the origin."""
    while True:
        points = rng.uniform(-0.04, 0.04, size=(3, 3))
        sides = np.linalg.norm(points - np.roll(points, 1, axis=0), axis=1)
        if np.all((sides >= TRIANGLE_SIDES_M[0]) & (sides <= TRIANGLE_SIDES_M[1])):
            centred: NDArray[np.float64] = points - points.mean(axis=0)
            return centred


def contact_points(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    if n == 3:
        return triangle(rng)
    return rng.uniform(-CLOUD_SPREAD_M / 2, CLOUD_SPREAD_M / 2, size=(n, 3))


def random_motion(rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = np.deg2rad(rng.uniform(0.0, MAX_ANGLE_DEG))
    direction = rng.normal(size=3)
    shift = direction / np.linalg.norm(direction) * rng.uniform(0.0, MAX_SHIFT_M)
    return Rotation.from_rotvec(angle * axis).as_matrix(), shift


def run(n: int, noise_mm: float, trials: int, seed: int) -> dict[str, tuple[float, ...]]:
    rng = np.random.default_rng([seed, n, int(round(noise_mm * 1000))])
    cases = []
    for _ in range(trials):
        rotation, shift = random_motion(rng)
        p = contact_points(rng, n)
        q = p @ rotation.T + shift + rng.normal(scale=noise_mm * 1e-3, size=p.shape)
        cases.append((p, q, rotation, shift))
    out: dict[str, tuple[float, ...]] = {}
    for method in ("svd", "horn"):
        rotation_deg = np.empty(trials)
        shift_mm = np.empty(trials)
        elapsed_us = np.inf
        for _ in range(TIMING_REPEATS):
            start = time.perf_counter()
            motions = [estimate_rigid_motion(p, q, method=method) for p, q, _, _ in cases]
            elapsed_us = min(elapsed_us, (time.perf_counter() - start) / trials * 1e6)
        for i, (motion, (_, _, rotation, shift)) in enumerate(zip(motions, cases, strict=True)):
            error = Rotation.from_matrix(motion.rotation @ rotation.T)
            rotation_deg[i] = np.rad2deg(error.magnitude())
            shift_mm[i] = np.linalg.norm(motion.translation_m - shift) * 1e3
        out[method] = (
            float(np.median(rotation_deg)),
            float(np.percentile(rotation_deg, 95)),
            float(np.median(shift_mm)),
            float(np.percentile(shift_mm, 95)),
            elapsed_us,
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(
        f"{args.trials} random motions (<= {MAX_ANGLE_DEG:g} deg, <= {MAX_SHIFT_M * 1e3:g} mm) "
        f"per row, seed {args.seed}\n"
    )
    print(
        "| points | noise mm | svd rot deg med | svd rot deg p95 | svd trans mm med "
        "| svd trans mm p95 | horn rot deg med | horn rot deg p95 | horn trans mm med "
        "| horn trans mm p95 | svd / horn us per solve |"
    )
    print("|---:" * 11 + "|")
    for n in POINTS:
        for noise_mm in NOISE_MM:
            result = run(n, noise_mm, args.trials, args.seed)
            cells = [f"{n}", f"{noise_mm:g}"]
            for method in ("svd", "horn"):
                cells += [f"{value:.3g}" for value in result[method][:4]]
            cells.append(f"{result['svd'][4]:.0f} / {result['horn'][4]:.0f}")
            print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
