"""Event sinks: JSON lines and CSV files, one record per frame.

Each file is written as ``OUT.partial`` and moved to ``OUT`` on
:meth:`~gripsight.sinks.base.FileSink.close`; see :mod:`gripsight.sinks.base` for what a
run that stops early leaves.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any, ClassVar, Protocol

from gripsight.errors import SourceError
from gripsight.sinks.base import FileSink, PartialFile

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


class _TextSink(FileSink):
    """A text file written under ``OUT.partial``, flushed per record, moved on close."""

    def __init__(self, path: str | Path) -> None:
        self._file = PartialFile(path)
        self.path = self._file.target
        #: Records written so far.
        self.records = 0
        self._closed = False
        try:
            self._fh: IO[str] = open(self._file.writing, "w", encoding="utf-8", newline="")
        except OSError as err:
            raise self._error(err) from err

    def _error(self, err: OSError) -> SourceError:
        return SourceError(f"{self.path}: cannot write: {err.strerror or err}")

    def _put(self, write: Callable[[], object]) -> None:
        """Call ``write`` (which writes to the file) and flush, wrapping I/O errors."""
        try:
            write()
            self._fh.flush()
        except OSError as err:
            raise self._error(err) from err

    def _finish(self) -> bool:
        """Close the file; False if it was closed already."""
        if self._closed:
            return False
        self._closed = True
        try:
            self._fh.close()
        except OSError as err:
            raise self._error(err) from err
        return True

    def _written(self) -> int:
        return self.records


class JsonLinesSink(_TextSink):
    """Writes one JSON object per line, flushed after every line.

    While the run goes on the lines are in ``OUT.partial`` (``tail -f`` that file);
    ``OUT`` appears when the sink is closed.
    """

    def write(self, record: Record) -> None:
        """Append ``record`` as one line."""
        data = {k: _json_value(v) for k, v in record.to_dict().items()}
        line = json.dumps(data) + "\n"
        self._put(lambda: self._fh.write(line))
        self.records += 1


class CsvSink(_TextSink):
    """Writes records as CSV rows with a header of the record's ``FIELDS``.

    Empty cells stand for None; booleans are written as 0 and 1.
    """

    def __init__(self, path: str | Path, fields: tuple[str, ...]) -> None:
        super().__init__(path)
        self._writer = csv.DictWriter(self._fh, fieldnames=list(fields))
        try:
            self._put(self._writer.writeheader)
        except SourceError:
            self.abort()
            raise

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
        self._put(lambda: self._writer.writerow(row))
        self.records += 1
