"""Writing slip-sensor files: a geometry TOML and readings CSV that
:mod:`gripsight.sources.sensors` reads back."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from numpy.typing import NDArray

from gripsight.errors import SourceError
from gripsight.motion.sensors import SlipSensor

__all__ = ["write_geometry", "write_readings"]


def write_geometry(path: str | Path, sensors: Sequence[SlipSensor], *, comment: str = "") -> None:
    """Write ``sensors`` as a geometry TOML file that
    :func:`gripsight.sources.sensors.read_geometry` reads back."""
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
