"""What every sink shares: it is closed once, and works as a context manager.

Output files are written under a temporary name beside the target, ``OUT.partial``, and
moved to ``OUT`` only when the sink is closed after a complete run. A run that stops
early (an error, Ctrl-C) keeps what was written as ``OUT.partial``, never under the final
name; :meth:`Sink.abort` says how far it got. Targets that are not regular files
(``/dev/stdout``, a named pipe) are written directly.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import TracebackType
from typing import Self

from gripsight.errors import SourceError, UsageError

__all__ = ["Sink", "FileSink", "PartialFile", "check_output_path", "PARTIAL_SUFFIX"]

#: Added to an output's name while it is being written, and kept on a run that stopped.
PARTIAL_SUFFIX = ".partial"


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """``path`` as a :class:`Path` if a file can be written there.

    Raises
    ------
    UsageError
        ``path`` is a folder, or its folder does not exist.

    Examples
    --------
    >>> check_output_path("/")
    Traceback (most recent call last):
    ...
    gripsight.errors.UsageError: /: is a folder, expected a file name
    """
    target = Path(path)
    if target.is_dir():
        raise UsageError(f"{target}: is a folder, expected a file name")
    parent = target.parent
    if not parent.is_dir():
        what = "is not a folder" if parent.exists() else "does not exist"
        raise UsageError(f"{target}: cannot write there: folder {parent} {what}")
    return target


class PartialFile:
    """Where one output file is written until it is complete.

    ``writing`` is ``target`` with :data:`PARTIAL_SUFFIX` added for a regular (or new)
    file, and ``target`` itself for anything else (a device such as ``/dev/null``, a
    named pipe). :meth:`commit` moves ``writing`` to ``target``.

    Parameters
    ----------
    target : path
        The output's final name; checked with :func:`check_output_path`.
    """

    def __init__(self, target: str | os.PathLike[str]) -> None:
        self.target = check_output_path(target)
        special = self.target.exists() and not self.target.is_file()
        self.writing = (
            self.target if special else self.target.with_name(self.target.name + PARTIAL_SUFFIX)
        )

    @property
    def direct(self) -> bool:
        """True when the target is written directly (not a regular file)."""
        return self.writing == self.target

    def commit(self) -> None:
        """Move the complete file to its final name.

        Raises
        ------
        SourceError
            The file cannot be moved.
        """
        if self.direct:
            return
        try:
            os.replace(self.writing, self.target)
        except OSError as err:
            raise SourceError(f"{self.target}: cannot write: {err.strerror or err}") from err

    def note(self, records: int, unit: str) -> str | None:
        """What :meth:`Sink.abort` reports: where the incomplete file is, how far it got."""
        if self.direct or not self.writing.exists():
            return None
        return (
            f"{self.writing}: incomplete, {records} {unit} written before the run stopped "
            f"({self.target} not written)"
        )


class Sink:
    """Base of the sinks: ``with Sink(...) as s:`` closes ``s`` on the way out.

    Leaving the ``with`` block on an exception calls :meth:`abort` instead of
    :meth:`close`, and adds its note to the exception (``err.__notes__``).
    """

    def close(self) -> None:
        """Finish writing; subclasses flush, close and move their files into place."""

    def abort(self) -> str | None:
        """Stop writing without completing the output.

        What was written is kept under a ``.partial`` name. Returns a one-line note
        saying where and how far it got, or None when nothing was kept aside. The base
        class just closes.
        """
        self.close()
        return None

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is None:
            self.close()
            return
        note = self.abort()
        if note is not None:
            exc.add_note(note)


class FileSink(Sink):
    """A sink that writes one file through a :class:`PartialFile`.

    Subclasses set ``_file`` and write :meth:`_finish` (flush and close the file; True the
    first time) and :meth:`_written` (how many frames went in); closing and aborting are
    the same for every such sink.
    """

    _file: PartialFile

    def _finish(self) -> bool:
        """Flush and close the file; False if it was closed already."""
        raise NotImplementedError

    def _written(self) -> int:
        """Frames written so far."""
        raise NotImplementedError

    def close(self) -> None:
        """Finish the file and move it to its final name."""
        if self._finish():
            self._file.commit()

    def abort(self) -> str | None:
        """Finish what was written as ``OUT.partial``; a note of how many frames."""
        try:
            self._finish()
        except Exception:  # the error that stopped the run is the one to report
            pass
        return self._file.note(self._written(), "frames")
