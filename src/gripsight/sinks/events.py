"""Event sinks: JSON lines and CSV files, one record per frame."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import IO, Any, ClassVar, Protocol

from gripsight.errors import SourceError
from gripsight.sinks.base import Sink

__all__ = ["Record", "JsonLinesSink", "CsvSink", "open_for_writing"]


class Record(Protocol):
    """Anything with ``to_dict()`` and a ``FIELDS`` tuple, such as :class:`SlipEvent`."""

    FIELDS: ClassVar[tuple[str, ...]]

    def to_dict(self) -> dict[str, Any]: ...


def open_for_writing(path: str | Path) -> IO[str]:
    """Open a text file for writing, creating its folder; a clear error when impossible."""
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        return open(target, "w", encoding="utf-8", newline="")
    except OSError as err:
        raise SourceError(f"{target}: cannot write: {err.strerror}") from err


def _json_value(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class JsonLinesSink(Sink):
    """Writes one JSON object per line, flushed after every line (safe to ``tail -f``)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fh = open_for_writing(self.path)

    def write(self, record: Record) -> None:
        """Append ``record`` as one line."""
        data = {k: _json_value(v) for k, v in record.to_dict().items()}
        self._fh.write(json.dumps(data) + "\n")
        self._fh.flush()

    def close(self) -> None:
        """Close the file."""
        self._fh.close()



class CsvSink(Sink):
    """Writes records as CSV rows with a header of the record's ``FIELDS``.

    Empty cells stand for None; booleans are written as 0 and 1.
    """

    def __init__(self, path: str | Path, fields: tuple[str, ...]) -> None:
        self.path = Path(path)
        self._fh = open_for_writing(self.path)
        self._writer = csv.DictWriter(self._fh, fieldnames=list(fields))
        self._writer.writeheader()

    def write(self, record: Record) -> None:
        """Append ``record`` as one row."""
        row: dict[str, Any] = {}
        for key, value in record.to_dict().items():
            if value is None:
                row[key] = ""
            elif isinstance(value, bool):
                row[key] = int(value)
            elif isinstance(value, float):
                row[key] = f"{value:.6g}"
            else:
                row[key] = value
        self._writer.writerow(row)
        self._fh.flush()

    def close(self) -> None:
        """Close the file."""
        self._fh.close()

