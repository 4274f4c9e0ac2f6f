"""One error hierarchy for gripsight.

Every error gripsight raises on purpose derives from :class:`GripsightError`, so a caller
can catch them all at once; the command line prints one line per error and exits with
:attr:`GripsightError.exit_code`.

- :class:`InputError` (also a :class:`ValueError`): a caller passed an argument that cannot
  be used (wrong shape, dtype, range).
- :class:`SourceError`: data on disk or from a device cannot be read (missing or corrupt
  file, inconsistent sequence).
- :class:`ConfigError`: a configuration file or override is wrong (unknown key, wrong type).
"""

from __future__ import annotations

__all__ = ["GripsightError", "InputError", "SourceError", "ConfigError", "UsageError"]


class GripsightError(Exception):
    """Base class of every error gripsight raises on purpose."""

    #: Exit status of the command line for this kind of error.
    exit_code: int = 1


class InputError(GripsightError, ValueError):
    """An argument cannot be used: say what, what was expected and what was given."""

    exit_code = 1


class SourceError(GripsightError):
    """Recorded data cannot be read; the message starts with the file or folder."""

    exit_code = 1


class ConfigError(GripsightError):
    """A configuration file or ``--set`` override is wrong."""

    exit_code = 2


class UsageError(GripsightError):
    """The command line was used wrongly (a missing option, contradictory flags)."""

    exit_code = 2
