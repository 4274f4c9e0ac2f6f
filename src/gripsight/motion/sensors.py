"""Slip sensors at known contact points: their geometry, their readings, and the points
the registration is solved on.

S3 puts three omnidirectional slip sensors at the object-finger contacts. Between two
states each reports how far and which way the object's surface slid over it (S3: the slip
displacement L_i and direction θ_i). A sensor measures in its own plane only: the
object's material point at the contact moves with the object, and the part of that motion
along the finger's normal is not seen.

The geometry file and the readings are read by :mod:`gripsight.sources.sensors` and
written by :mod:`gripsight.sinks.sensors`. Geometry (TOML, gripper frame, one table per
sensor)::

    [[sensor]]
    name = "left_top"
    position_m = [0.0, 0.034, 0.012]   # contact point
    x_axis = [1.0, 0.0, 0.0]           # the sensor's two in-plane measuring axes
    y_axis = [0.0, 0.0, 1.0]
    scale = [1.0, 1.0]                 # optional, from `gripsight motion calibrate`

Readings (CSV with a header): ``state,sensor,dx_m,dy_m`` (along the sensor's axes) or
``state,sensor,displacement_m,direction_deg`` (θ from the x axis towards the y axis). Row
``state = k`` is the slip between state k-1 and state k (k >= 1).

References
----------
S3, "Motion detection scheme" (three monitoring points, sensors 0-2 report L_i, θ_i) and
"Calibration of slip sensor".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gripsight.errors import ConfigError, InputError

__all__ = [
    "SlipSensor",
    "check_sensor_layout",
    "contact_points",
    "simulate_readings",
    "CalibrationTrial",
    "calibrate_scales",
]

Vector = NDArray[np.float64]
#: Measuring axes must be unit length and perpendicular to within this (*gripsight*).
_AXIS_TOLERANCE = 1e-3
#: Contact points spread less than this are one point, metres; a second singular value of
#: the centred points below this fraction of the first is a line (*gripsight*, as the
#: registration's rank test).
_LAYOUT_ATOL_M = 1e-9
_LAYOUT_RTOL = 1e-6


def _vector(value: object, key: str, length: int = 3) -> Vector:
    try:
        out = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}: expected {length} numbers, got {value!r}") from None
    if out.shape != (length,) or not np.all(np.isfinite(out)):
        raise ConfigError(f"{key}: expected {length} finite numbers, got {value!r}")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class SlipSensor:
    """One slip sensor at a contact point, in the gripper frame.

    Parameters
    ----------
    name : str
    position_m : ndarray, shape (3,)
        The contact point, metres.
    x_axis, y_axis : ndarray, shape (3,)
        The sensor's in-plane measuring axes: unit length, perpendicular.
    scale : ndarray, shape (2,)
        Readings along x and y are multiplied by these (S3's calibration); 1 and 1 for a
        sensor that reads true.
    """

    name: str
    position_m: Vector
    x_axis: Vector
    y_axis: Vector
    scale: Vector

    def __post_init__(self) -> None:
        where = f"sensor {self.name!r}"
        for key in ("x_axis", "y_axis"):
            axis = getattr(self, key)
            if abs(float(np.linalg.norm(axis)) - 1.0) > _AXIS_TOLERANCE:
                raise ConfigError(
                    f"{where}: {key}: expected a unit vector, got length "
                    f"{float(np.linalg.norm(axis)):.4g}"
                )
        dot = float(self.x_axis @ self.y_axis)
        if abs(dot) > _AXIS_TOLERANCE:
            raise ConfigError(
                f"{where}: expected x_axis perpendicular to y_axis, got a dot product of {dot:.4g}"
            )
        if np.any(self.scale <= 0):
            raise ConfigError(f"{where}: scale: expected two numbers > 0, got {list(self.scale)}")

    @classmethod
    def make(
        cls,
        name: str,
        position_m: Sequence[float],
        x_axis: Sequence[float],
        y_axis: Sequence[float],
        scale: Sequence[float] = (1.0, 1.0),
    ) -> SlipSensor:
        """A sensor from plain sequences (validated)."""
        where = f"sensor {name!r}"
        return cls(
            name,
            _vector(position_m, f"{where}: position_m"),
            _vector(x_axis, f"{where}: x_axis"),
            _vector(y_axis, f"{where}: y_axis"),
            _vector(scale, f"{where}: scale", 2),
        )

    @property
    def normal(self) -> Vector:
        """``x_axis × y_axis``: the direction the sensor does not measure."""
        return np.asarray(np.cross(self.x_axis, self.y_axis), dtype=np.float64)

    @property
    def axes(self) -> NDArray[np.float64]:
        """``[x_axis; y_axis]``, shape (2, 3): gripper-frame vectors to sensor readings."""
        return np.stack([self.x_axis, self.y_axis])


def check_sensor_layout(sensors: Sequence[SlipSensor], *, source: str | Path) -> None:
    """Refuse contact points the registration cannot solve on: fewer than three, or all
    on one line or at one point (the rotation about their line is then undetermined).

    Parameters
    ----------
    sensors : sequence of SlipSensor
    source : str or path
        Where they came from, for the message (the geometry file).

    Raises
    ------
    ConfigError
        Naming ``source`` and what is wrong.

    References
    ----------
    S3, "Calculating of R and T": three monitoring points, not on one line.
    """
    if len(sensors) < 3:
        raise ConfigError(
            f"{source}: expected at least 3 sensors for the registration, got {len(sensors)}"
        )
    points = np.stack([s.position_m for s in sensors])
    centred = points - points.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    spread = float(singular[0])
    if spread <= _LAYOUT_ATOL_M:
        raise ConfigError(
            f"{source}: the sensors' position_m are all the same point; expected at least 3 "
            "contact points not on one line"
        )
    if float(singular[1]) <= _LAYOUT_RTOL * spread:
        raise ConfigError(
            f"{source}: the sensors' position_m lie on one line; expected at least 3 contact "
            "points not on one line (the rotation about that line is undetermined)"
        )


def contact_points(
    sensors: Sequence[SlipSensor], readings: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """S3's point sets for one state change: the contacts and where they slid to.

    Parameters
    ----------
    sensors : sequence of SlipSensor
    readings : ndarray, shape (S, 2)
        One state change's calibrated readings.

    Returns
    -------
    points_from, points_to : ndarray, shape (S, 3)
        ``p_i`` (the contact points) and ``p_i + dx_i x_axis_i + dy_i y_axis_i``. The
        motion along each finger's normal is not measured and counts as 0.
    """
    p = np.stack([s.position_m for s in sensors])
    moved = np.stack([r @ s.axes for s, r in zip(sensors, readings, strict=True)])
    return p, p + moved


def simulate_readings(
    sensors: Sequence[SlipSensor],
    rotations: Sequence[NDArray[np.float64]],
    translations_m: Sequence[NDArray[np.float64]],
) -> NDArray[np.float64]:
    """What ideal sensors read for given state-to-state motions.

    The material point at each contact moves from ``p`` to ``R p + t``; the sensor
    reports that motion along its two axes and misses the part along its normal.
    Readings are divided by each sensor's ``scale``, as the raw sensor would report.

    Returns
    -------
    ndarray, shape (K, S, 2)
    """
    p = np.stack([s.position_m for s in sensors])
    axes = np.stack([s.axes for s in sensors])  # (S, 2, 3)
    scales = np.stack([s.scale for s in sensors])
    out = []
    for rotation, translation in zip(rotations, translations_m, strict=True):
        moved = p @ np.asarray(rotation).T + np.asarray(translation) - p  # (S, 3)
        out.append(np.einsum("sij,sj->si", axes, moved) / scales)
    return np.asarray(out, dtype=np.float64).reshape(len(out), len(sensors), 2)


@dataclass(frozen=True)
class CalibrationTrial:
    """One sensor's reading in a calibration run against the known displacement."""

    sensor: str
    known_m: tuple[float, float]
    measured_m: tuple[float, float]


def calibrate_scales(
    sensors: Sequence[SlipSensor], trials: Sequence[CalibrationTrial]
) -> tuple[tuple[SlipSensor, ...], dict[str, dict[str, Any]]]:
    """Per-sensor, per-axis scale factors from a calibration run (S3).

    For each sensor and axis the scale is the least-squares factor through the origin
    that maps the readings onto the known displacements, ``Σ known·read / Σ read²``
    (S3 repeats each calibration move five times and averages). An axis without a
    trial that moved along it keeps its scale.

    Returns
    -------
    sensors : tuple of SlipSensor
        With ``scale`` set to the fitted factors. The run's readings are raw, so the
        factors replace any scale the geometry had.
    report : dict
        Per sensor: ``trials``, ``scale`` and the RMS error before and after, metres.
    """
    out = []
    report: dict[str, dict[str, Any]] = {}
    for sensor in sensors:
        mine = [t for t in trials if t.sensor == sensor.name]
        known = np.array([t.known_m for t in mine], dtype=np.float64).reshape(-1, 2)
        read = np.array([t.measured_m for t in mine], dtype=np.float64).reshape(-1, 2)
        scale = np.ones(2)
        for axis in range(2):
            denominator = float(read[:, axis] @ read[:, axis])
            if denominator > 0 and np.any(known[:, axis] != 0):
                scale[axis] = float(known[:, axis] @ read[:, axis]) / denominator
        if np.any(scale <= 0):
            raise InputError(
                f"sensor {sensor.name!r}: calibration gives a scale of {scale.tolist()}: the "
                "readings point against the known displacements (check the sensor's axes)"
            )
        before = float(np.sqrt(np.mean((read - known) ** 2))) if len(mine) else None
        after = float(np.sqrt(np.mean((read * scale - known) ** 2))) if len(mine) else None
        report[sensor.name] = {
            "trials": len(mine),
            "scale": scale.tolist(),
            "rms_error_before_m": before,
            "rms_error_after_m": after,
        }
        out.append(replace(sensor, scale=np.asarray(scale, dtype=np.float64)))
    return tuple(out), report
