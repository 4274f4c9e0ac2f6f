"""Reading small CSV tables (labels, trajectories, sensor readings) with errors that name
the file, the line and the column."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from gripsight.errors import GripsightError, InputError

__all__ = ["Rows", "parse_csv", "read_csv", "cell_float", "check_row_length"]

#: ``(line number, cells)`` of each non-blank row after the header; lines count from 1.
Rows = list[tuple[int, list[str]]]


def parse_csv(
    path: str | Path, text: str, *, error: type[GripsightError] = InputError
) -> tuple[list[str], Rows]:
    """Header cells and the non-blank rows of CSV ``text`` read from ``path``.

    Cells are stripped; an empty table raises ``error`` ("got an empty file").
    """
    try:
        rows = [
            (line, [cell.strip() for cell in cells])
            for line, cells in enumerate(csv.reader(text.splitlines()), start=1)
            if any(cell.strip() for cell in cells)
        ]
    except csv.Error as err:
        raise error(f"{path}: unreadable CSV: {err}") from err
    if not rows:
        raise error(f"{path}: expected a header row, got an empty file")
    return rows[0][1], rows[1:]


def read_csv(
    path: str | Path, what: str, *, error: type[GripsightError] = InputError
) -> tuple[list[str], Rows]:
    """:func:`parse_csv` of the file at ``path`` (UTF-8, a BOM allowed); ``what`` names
    the kind of file in the errors ("no such trajectory file")."""
    try:
        text = Path(path).read_bytes().decode("utf-8-sig")
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise error(f"{path}: expected a {what}, got a folder") from None
    except OSError as err:
        raise error(f"{path}: cannot read: {err.strerror or err}") from err
    except UnicodeDecodeError:
        raise error(f"{path}: expected UTF-8 text, got undecodable bytes") from None
    return parse_csv(path, text, error=error)


def cell_float(
    path: str | Path,
    line: int,
    column: str,
    text: str,
    *,
    error: type[GripsightError] = InputError,
) -> float:
    """The finite number in a cell, or ``error`` naming the file, line and column."""
    try:
        value = float(text)
    except ValueError:
        raise error(f"{path}: line {line}: {column}: expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise error(f"{path}: line {line}: {column}: expected a finite number, got {text!r}")
    return value


def check_row_length(
    path: str | Path,
    line: int,
    cells: list[str],
    header: list[str],
    *,
    error: type[GripsightError] = InputError,
) -> None:
    """``error`` unless the row has as many cells as the header."""
    if len(cells) != len(header):
        raise error(
            f"{path}: line {line}: expected {len(header)} values like the header, "
            f"got {len(cells)}"
        )
