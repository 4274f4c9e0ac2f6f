"""Reading small CSV tables (labels, trajectories, sensor readings) with errors that name
the file, the line and the column."""

from __future__ import annotations

import csv
import math
import os
import stat
from pathlib import Path

from gripsight.errors import GripsightError, InputError

__all__ = [
    "Rows",
    "parse_csv",
    "read_csv",
    "cell_float",
    "check_row_length",
    "check_regular_file",
    "file_kind",
]

#: ``(line number, cells)`` of each non-blank row after the header; lines count from 1.
Rows = list[tuple[int, list[str]]]


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, in words ("a folder", "a FIFO (named pipe)")."""
    kinds = (
        (stat.S_ISREG, "a file"),
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
    )
    return next((name for test, name in kinds if test(mode)), "not a regular file")


def check_regular_file(
    path: str | os.PathLike[str], what: str, *, error: type[GripsightError] = InputError
) -> None:
    """``error`` unless ``path`` is a regular file (symbolic links followed).

    Checked before opening, so that a FIFO nobody writes to, a device or a folder is
    refused with one line instead of hanging the reader or failing deep inside it.
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except OSError as err:
        raise error(f"{path}: cannot read: {err.strerror or err}") from err
    if not stat.S_ISREG(mode):
        raise error(f"{path}: expected a {what}, got {file_kind(mode)}")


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
    check_regular_file(path, what, error=error)
    try:
        text = Path(path).read_bytes().decode("utf-8-sig")
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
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
