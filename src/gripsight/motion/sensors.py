"""Slip sensors at known contact points: their geometry, their readings, and the points
the registration is solved on.

S3 puts three omnidirectional slip sensors at the object-finger contacts. Between two
states each reports how far and which way the object's surface slid over it (S3: the slip
displacement L_i and direction θ_i). A sensor measures in its own plane only: the
object's material point at the contact moves with the object, and the part of that motion
along the finger's normal is not seen.

Geometry (TOML, gripper frame, one table per sensor)::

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

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from numpy.typing import NDArray

from gripsight.config import read_toml
from gripsight.csvtable import cell_float, read_csv
from gripsight.errors import ConfigError, InputError, SourceError

__all__ = [
    "SlipSensor",
    "read_geometry",
    "check_sensor_layout",
    "write_geometry",
    "read_readings",
    "write_readings",
    "contact_points",
    "simulate_readings",
    "CalibrationTrial",
    "read_calibration_run",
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


def read_geometry(path: str | Path) -> tuple[SlipSensor, ...]:
    """The sensors of a geometry TOML file (see the module docstring).

    Raises
    ------
    ConfigError
        The file cannot be read, has no ``[[sensor]]`` tables, a key is missing or
        unknown, names repeat, or an axis is not unit length or not perpendicular.
    """
    data = read_toml(path, "sensor geometry file")
    tables = data.get("sensor")
    unknown = sorted(set(data) - {"sensor"})
    if unknown:
        raise ConfigError(f"{path}: unknown key {unknown[0]} (expected [[sensor]] tables)")
    if not isinstance(tables, list) or not tables:
        raise ConfigError(f"{path}: expected [[sensor]] tables, found none")
    sensors: list[SlipSensor] = []
    for i, table in enumerate(tables):
        where = f"{path}: sensor {i + 1}"
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: expected a table")
        missing = [k for k in ("name", "position_m", "x_axis", "y_axis") if k not in table]
        if missing:
            raise ConfigError(f"{where}: missing {', '.join(missing)}")
        extra = sorted(set(table) - {"name", "position_m", "x_axis", "y_axis", "scale"})
        if extra:
            raise ConfigError(
                f"{where}: unknown key {extra[0]} (known: name, position_m, x_axis, y_axis, scale)"
            )
        name = table["name"]
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{where}: name: expected a non-empty string, got {name!r}")
        try:
            sensors.append(
                SlipSensor.make(
                    name,
                    table["position_m"],
                    table["x_axis"],
                    table["y_axis"],
                    table.get("scale", (1.0, 1.0)),
                )
            )
        except ConfigError as err:
            raise ConfigError(f"{path}: {err}") from None
    names = [s.name for s in sensors]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ConfigError(f"{path}: sensor name {repeated[0]!r} appears more than once")
    return tuple(sensors)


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


def write_geometry(path: str | Path, sensors: Sequence[SlipSensor], *, comment: str = "") -> None:
    """Write ``sensors`` as a geometry TOML file that :func:`read_geometry` reads back."""
    tables: list[dict[str, Any]] = [
        {
            "name": s.name,
            "position_m": [float(v) for v in s.position_m],
            "x_axis": [float(v) for v in s.x_axis],
            "y_axis": [float(v) for v in s.y_axis],
            "scale": [float(v) for v in s.scale],
        }
        for s in sensors
    ]
    header = "".join(f"# {line}\n" for line in comment.splitlines())
    try:
        Path(path).write_text(header + tomli_w.dumps({"sensor": tables}), encoding="utf-8")
    except OSError as err:
        raise SourceError(f"{path}: cannot write: {err.strerror}") from err


_FORMS = (("dx_m", "dy_m"), ("displacement_m", "direction_deg"))


def read_readings(path: str | Path, sensors: Sequence[SlipSensor]) -> NDArray[np.float64]:
    """Slip readings per state and sensor, along the sensors' axes, calibrated.

    Parameters
    ----------
    path : path
        CSV ``state,sensor,dx_m,dy_m`` or ``state,sensor,displacement_m,direction_deg``.
    sensors : sequence of SlipSensor
        The geometry; readings are returned in this order and multiplied by each
        sensor's ``scale``.

    Returns
    -------
    ndarray, shape (K, S, 2), float64
        Row ``k - 1`` is the slip between states k-1 and k, metres along x and y of each
        sensor.

    Raises
    ------
    InputError
        Missing columns, a sensor not in the geometry (the known ones are listed), a
        state below 1 or not a whole number, a state and sensor given twice, a state
        without a reading from every sensor, states with gaps, or a value that is not a
        finite number. Each names the file and line.
    """
    header, rows = read_csv(path, "readings file")
    form = next((f for f in _FORMS if {"state", "sensor", *f} <= set(header)), None)
    if form is None:
        raise InputError(
            f"{path}: expected columns state,sensor,dx_m,dy_m or "
            f"state,sensor,displacement_m,direction_deg, got {','.join(header)}"
        )
    col = {name: header.index(name) for name in ("state", "sensor", *form)}
    index = {s.name: i for i, s in enumerate(sensors)}
    values: dict[tuple[int, int], tuple[float, float]] = {}
    for line, row in rows:
        if len(row) < len(header):
            raise InputError(f"{path}: line {line}: expected {len(header)} values, got {len(row)}")
        name = row[col["sensor"]].strip()
        if name not in index:
            raise InputError(
                f"{path}: line {line}: sensor {name!r} is not in the geometry "
                f"(known: {', '.join(index)})"
            )
        state_value = cell_float(path, line, "state", row[col["state"]])
        if state_value != int(state_value) or state_value < 1:
            raise InputError(
                f"{path}: line {line}: state: expected a whole number >= 1 (the slip between "
                f"state k-1 and state k), got {row[col['state']]!r}"
            )
        state = int(state_value)
        a = cell_float(path, line, form[0], row[col[form[0]]])
        b = cell_float(path, line, form[1], row[col[form[1]]])
        if form[0] == "displacement_m":
            if a < 0:
                raise InputError(f"{path}: line {line}: displacement_m: expected >= 0, got {a}")
            a, b = a * math.cos(math.radians(b)), a * math.sin(math.radians(b))
        key = (state, index[name])
        if key in values:
            raise InputError(f"{path}: line {line}: state {state}, sensor {name!r} given twice")
        values[key] = (a, b)
    if not values:
        raise InputError(f"{path}: no readings")
    last = max(k[0] for k in values)
    out = np.full((last, len(sensors), 2), np.nan)
    for (state, i), v in values.items():
        out[state - 1, i] = v
    for state in range(1, last + 1):
        missing = [sensors[i].name for i in range(len(sensors)) if np.isnan(out[state - 1, i, 0])]
        if missing:
            raise InputError(
                f"{path}: state {state}: expected a reading from every sensor, missing "
                f"{', '.join(missing)}"
            )
    scales = np.stack([s.scale for s in sensors])
    return np.asarray(out * scales[None, :, :], dtype=np.float64)


def write_readings(
    path: str | Path, sensors: Sequence[SlipSensor], readings: NDArray[np.float64]
) -> None:
    """Write readings ``(K, S, 2)`` as ``state,sensor,dx_m,dy_m`` CSV (exact floats)."""
    try:
        with open(path, "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(["state", "sensor", "dx_m", "dy_m"])
            for k, states in enumerate(readings, start=1):
                for sensor, (dx, dy) in zip(sensors, states, strict=True):
                    writer.writerow([k, sensor.name, repr(float(dx)), repr(float(dy))])
    except OSError as err:
        raise SourceError(f"{path}: cannot write: {err.strerror}") from err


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


def read_calibration_run(path: str | Path, sensors: Sequence[SlipSensor]) -> list[CalibrationTrial]:
    """A calibration run: CSV ``sensor,known_dx_m,known_dy_m,dx_m,dy_m``, a row per trial.

    ``known_*`` is the displacement applied (S3 moved the object along X and Y by known
    amounts), expressed along the sensor's axes; ``dx_m, dy_m`` what the sensor read.
    """
    header, rows = read_csv(path, "calibration run")
    needed = ("sensor", "known_dx_m", "known_dy_m", "dx_m", "dy_m")
    missing = [c for c in needed if c not in header]
    if missing:
        raise InputError(
            f"{path}: expected columns {','.join(needed)}, missing {', '.join(missing)}"
        )
    names = {s.name for s in sensors}
    trials = []
    for line, row in rows:
        if len(row) < len(header):
            raise InputError(f"{path}: line {line}: expected {len(header)} values, got {len(row)}")
        cell = {c: row[header.index(c)].strip() for c in needed}
        if cell["sensor"] not in names:
            raise InputError(
                f"{path}: line {line}: sensor {cell['sensor']!r} is not in the geometry "
                f"(known: {', '.join(sorted(names))})"
            )
        num = {c: cell_float(path, line, c, cell[c]) for c in needed[1:]}
        trials.append(
            CalibrationTrial(
                cell["sensor"], (num["known_dx_m"], num["known_dy_m"]), (num["dx_m"], num["dy_m"])
            )
        )
    if not trials:
        raise InputError(f"{path}: no calibration trials")
    return trials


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
