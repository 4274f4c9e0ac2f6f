"""From slip readings to the object's motion per state and its continuous track (S3).

For each state change, S3 takes the contact points before and after the slip (the
sensor positions and those moved by the readings, :func:`~gripsight.motion.sensors.
contact_points`) and registers them (SVD or Horn's unit quaternion,
:mod:`~gripsight.motion.registration`). The continuous track composes the state-to-state
motions: the pose at state k relative to state 0 is ``step_k @ pose_{k-1}``.

The registration treats the motion along each finger's normal, which no sensor sees, as
0. ``refine`` (*gripsight*, on by default; off in the ``paper`` preset) then solves the
sensors' own model exactly: it finds the rigid motion whose contact-point motions,
projected onto each sensor's plane, best match the readings (``scipy.optimize.
least_squares`` from the registration's answer, with a small pull towards no motion for
the directions no sensor sees, such as a parallel gripper's squeeze axis).

References
----------
S3, "Analysis model of motion changes", "Detection of object's continuous track",
"Calculating of R and T".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from gripsight.config import MotionParams
from gripsight.errors import InputError
from gripsight.motion.registration import RigidMotion, estimate_rigid_motion
from gripsight.motion.sensors import SlipSensor, contact_points

__all__ = [
    "TrackRow",
    "TRACK_COLUMNS",
    "state_motion",
    "sensor_track",
    "compose_track",
    "track_rows",
]

#: The columns of a track table.
TRACK_COLUMNS = ("state", "rx_deg", "ry_deg", "rz_deg", "tx_m", "ty_m", "tz_m", "residual_m")
#: Weight of the pull towards no motion in ``refine``, relative to one metre of reading
#: (*gripsight*): small enough not to bias what the sensors see.
_DAMPING = 1e-6


def _refine(
    sensors: Sequence[SlipSensor], readings: NDArray[np.float64], start: RigidMotion
) -> RigidMotion:
    p = np.stack([s.position_m for s in sensors])
    axes = np.stack([s.axes for s in sensors])  # (S, 2, 3)
    scale_m = max(float(np.ptp(p, axis=0).max()), 1e-3)

    def residuals(x: NDArray[np.float64]) -> NDArray[np.float64]:
        rotation = Rotation.from_rotvec(x[:3]).as_matrix()
        moved = p @ rotation.T + x[3:] - p
        projected = np.einsum("sij,sj->si", axes, moved) - readings
        damping = _DAMPING * np.concatenate([x[:3] * scale_m, x[3:]])
        return np.concatenate([projected.ravel(), damping])

    x0 = np.concatenate([Rotation.from_matrix(start.rotation).as_rotvec(), start.translation_m])
    result = least_squares(residuals, x0, method="lm")
    rotation = Rotation.from_rotvec(result.x[:3]).as_matrix()
    projected = result.fun[: 2 * len(sensors)].reshape(len(sensors), 2)
    residual = float(np.sqrt(np.mean(np.sum(projected**2, axis=1))))
    return RigidMotion(
        rotation=rotation,
        translation_m=np.asarray(result.x[3:], dtype=np.float64),
        residual_rms_m=residual,
        points=len(sensors),
    )


def state_motion(
    sensors: Sequence[SlipSensor],
    readings: NDArray[np.float64],
    *,
    params: MotionParams = MotionParams(),
) -> RigidMotion:
    """The object's rigid motion between two states from one set of readings.

    Parameters
    ----------
    sensors : sequence of SlipSensor
        At least three, with non-collinear contact points.
    readings : ndarray, shape (S, 2)
        Calibrated readings along each sensor's axes, metres.
    params : MotionParams
        ``method`` (``svd`` or ``horn``) and ``refine``.

    Returns
    -------
    RigidMotion
        Maps the object's points at the earlier state onto the later, gripper frame.
        ``residual_rms_m`` is the registration's residual, or with ``refine`` the RMS
        mismatch between the readings and the motion's projected contact motions.
    """
    points_from, points_to = contact_points(sensors, readings)
    motion = estimate_rigid_motion(points_from, points_to, method=params.method)
    if params.refine:
        motion = _refine(sensors, readings, motion)
    return motion


def compose_track(steps: Sequence[RigidMotion]) -> list[RigidMotion]:
    """Poses relative to state 0: the identity, then ``step_k @ pose_{k-1}``."""
    poses = [RigidMotion.identity()]
    for step in steps:
        poses.append(step @ poses[-1])
    return poses


def sensor_track(
    sensors: Sequence[SlipSensor],
    readings: NDArray[np.float64],
    *,
    params: MotionParams = MotionParams(),
) -> tuple[list[RigidMotion], list[RigidMotion]]:
    """State-to-state motions and the continuous track from readings ``(K, S, 2)``.

    Returns
    -------
    steps : list of RigidMotion
        ``K`` motions, state k-1 to state k.
    poses : list of RigidMotion
        ``K + 1`` poses relative to state 0 (the identity first).
    """
    steps = [state_motion(sensors, r, params=params) for r in readings]
    return steps, compose_track(steps)


@dataclass(frozen=True, kw_only=True)
class TrackRow:
    """One row of a track table: the pose at ``state`` relative to state 0."""

    state: int
    rx_deg: float
    ry_deg: float
    rz_deg: float
    tx_m: float
    ty_m: float
    tz_m: float
    residual_m: float

    def to_dict(self) -> dict[str, float | int]:
        """The row under :data:`TRACK_COLUMNS` names."""
        return {name: getattr(self, name) for name in TRACK_COLUMNS}


def track_rows(
    poses: Sequence[RigidMotion], steps: Sequence[RigidMotion], *, euler_sequence: str = "xyz"
) -> list[TrackRow]:
    """Track table rows: angles in ``euler_sequence`` (scipy's convention, degrees) and
    translation of each pose; ``residual_m`` of the step into that state (0 at state 0).

    ``rx_deg``, ``ry_deg``, ``rz_deg`` are the angles about x, y and z of that
    decomposition, whatever the order of the sequence (``"zyx"`` gives the angle about z
    first; it is still written as ``rz_deg``). The sequence needs three different axes.
    """
    letters = euler_sequence.lower()
    if len(letters) != 3 or set(letters) != {"x", "y", "z"}:
        raise InputError(
            f"euler sequence: expected three different axes such as xyz or ZXY, got "
            f"{euler_sequence!r}"
        )
    order = [letters.index(axis) for axis in "xyz"]
    rows = []
    for k, pose in enumerate(poses):
        angles = pose.euler_deg(euler_sequence)[order]
        t = pose.translation_m
        residual = 0.0 if k == 0 else float(steps[k - 1].residual_rms_m)
        rx, ry, rz = (float(v) for v in angles)
        tx, ty, tz = (float(v) for v in t)
        rows.append(
            TrackRow(
                state=k,
                rx_deg=rx,
                ry_deg=ry,
                rz_deg=rz,
                tx_m=tx,
                ty_m=ty,
                tz_m=tz,
                residual_m=residual,
            )
        )
    return rows
