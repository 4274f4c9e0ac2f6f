"""Reading slip-sensor files: the geometry TOML, the readings CSV and a calibration run.

The formats are described in :mod:`gripsight.motion.sensors`; these readers turn them into
:class:`~gripsight.motion.sensors.SlipSensor` objects and arrays, with one-line errors
naming the file and line.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gripsight.config import read_toml
from gripsight.csvtable import cell_float, read_csv
from gripsight.errors import ConfigError, InputError
from gripsight.motion.sensors import CalibrationTrial, SlipSensor

__all__ = ["read_geometry", "read_readings", "read_calibration_run"]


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
