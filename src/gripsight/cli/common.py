"""Options and helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from gripsight.config import Config, load_config
from gripsight.errors import GripsightError, InputError, SourceError, UsageError
from gripsight.sinks.rerun import DEFAULT_JPEG_QUALITY

if TYPE_CHECKING:
    from gripsight.sinks.rerun import RerunSink

__all__ = [
    "add_config_options",
    "add_scaleout_options",
    "add_rerun_options",
    "rerun_sink_from_args",
    "load_args_config",
    "progress_bar",
    "debug_parent",
    "run_handler",
    "check_output_options",
    "OUTPUT_FILE_OPTIONS",
]

_CONFIG_HELP = "TOML configuration file; see `gripsight config show` for every key and its default"
_RERUN_HINT = "pip install 'gripsight[rerun]'"
_SET_HELP = (
    "override one configuration value, e.g. --set slip.threshold_px=1.5 "
    "(repeatable; the value is read as TOML)"
)


def debug_parent() -> argparse.ArgumentParser:
    """A parent parser giving a sub-command ``--debug`` (also accepted before it)."""
    common = argparse.ArgumentParser(add_help=False)
    # SUPPRESS keeps a --debug given before the command from being reset.
    common.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,
        help="show the full traceback when something fails",
    )
    return common


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """``--config FILE``, ``--paper`` and repeatable ``--set KEY=VALUE``."""
    parser.add_argument("--config", metavar="FILE", type=Path, help=_CONFIG_HELP)
    parser.add_argument(
        "--paper",
        action="store_const",
        const="paper",
        default="gripsight",
        dest="preset",
        help="start from the published pipeline as written (S0: Farneback on the full "
        "frame, every layer), with gripsight's additions off; --config and --set apply "
        "on top",
    )
    parser.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        dest="overrides",
        help=_SET_HELP,
    )


def add_scaleout_options(parser: argparse.ArgumentParser) -> None:
    """``--workers N`` (local processes) and ``--dask ADDR`` (a running Dask scheduler)."""
    parser.add_argument(
        "--workers",
        metavar="N",
        type=int,
        help="local processes (default: the number of cores; 1 = this process)",
    )
    parser.add_argument(
        "--dask",
        metavar="tcp://HOST:PORT",
        dest="dask_address",
        help="run the sequences on a running Dask scheduler instead of local processes "
        "(pip install 'gripsight[dask]'; its workers need gripsight and the dataset path)",
    )


def add_rerun_options(parser: argparse.ArgumentParser) -> None:
    """``--rerun OUT.rrd`` and ``--rerun-spawn``: log the run to Rerun (see
    :func:`rerun_sink_from_args`)."""
    parser.add_argument(
        "--rerun",
        metavar="OUT.rrd",
        type=Path,
        help="write a Rerun recording: every frame (colour, depth), what the detector saw "
        "(masks, flow, points) and every event field as a time series, on the timelines "
        f"frame and time ({_RERUN_HINT})",
    )
    parser.add_argument(
        "--rerun-spawn",
        action="store_true",
        help="send the same to a new Rerun viewer window instead (needs a display)",
    )
    parser.add_argument(
        "--rerun-jpeg-quality",
        metavar="N",
        type=int,
        default=DEFAULT_JPEG_QUALITY,
        help=f"JPEG quality 1-100 of the colour frames in the recording "
        f"(default {DEFAULT_JPEG_QUALITY})",
    )
    parser.add_argument(
        "--rerun-lossless",
        action="store_true",
        help="record raw RGB colour and float32 depth in metres instead of JPEG colour "
        "and 16-bit millimetre depth (files about 10 times larger)",
    )


def rerun_sink_from_args(args: argparse.Namespace) -> RerunSink | None:
    """The Rerun sink that ``--rerun`` / ``--rerun-spawn`` ask for, or None.

    The streaming runners close it when the run ends.

    Raises
    ------
    UsageError
        Both options given, a ``--rerun`` path that is not ``.rrd``, or the Rerun SDK is
        not installed.
    SourceError
        The file cannot be written or the viewer cannot be started.
    """
    path: Path | None = getattr(args, "rerun", None)
    spawn = bool(getattr(args, "rerun_spawn", False))
    if path is not None and spawn:
        raise UsageError("--rerun and --rerun-spawn: give one of them, not both")
    if path is None and not spawn:
        return None
    flag = "--rerun-spawn" if spawn else "--rerun"
    from gripsight.sinks.rerun import RerunSink, RerunUnavailable

    try:
        return RerunSink(
            path,
            spawn=spawn,
            jpeg_quality=getattr(args, "rerun_jpeg_quality", DEFAULT_JPEG_QUALITY),
            lossless=bool(getattr(args, "rerun_lossless", False)),
        )
    except RerunUnavailable as err:
        raise UsageError(f"{flag} needs the Rerun SDK: {_RERUN_HINT}") from err
    except InputError as err:
        raise UsageError(f"{flag}: {err}") from err
    except SourceError as err:
        if not spawn:
            raise
        hint = "write a recording instead: --rerun OUT.rrd"
        raise SourceError(f"--rerun-spawn: {err}; {hint}") from err


def load_args_config(args: argparse.Namespace) -> Config:
    """The configuration that ``--paper``, ``--config`` and ``--set`` give."""
    return load_config(args.config, args.overrides, preset=args.preset)


@contextmanager
def progress_bar(
    total: int | None, unit: str, *, enabled: bool = True
) -> Iterator[Callable[[int, int | None], None]]:
    """A progress bar on stderr (only on a terminal); yields ``update(done, total)``."""
    if not enabled or not sys.stderr.isatty():
        yield lambda done, total: None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, unit=unit, file=sys.stderr, leave=False, dynamic_ncols=True)

    def update(done: int, _total: int | None) -> None:
        bar.update(done - bar.n)

    try:
        yield update
    finally:
        bar.close()


#: Options that name one output file, in any sub-command that has them.
OUTPUT_FILE_OPTIONS = ("events", "csv", "video", "rerun", "points")


def check_output_options(args: argparse.Namespace) -> None:
    """Check every output file option in ``args`` before any work starts.

    Raises
    ------
    UsageError
        An output path is a folder, or its folder does not exist.
    """
    from gripsight.sinks.base import check_output_path

    for name in OUTPUT_FILE_OPTIONS:
        path = getattr(args, name, None)
        if isinstance(path, Path):
            try:
                check_output_path(path)
            except UsageError as err:
                raise UsageError(f"--{name} {err}") from err


def _print_error(message: str, err: BaseException) -> None:
    """``message`` on stderr, then the notes the outputs added (where they were left)."""
    print(message, file=sys.stderr)
    for note in getattr(err, "__notes__", ()):
        print(f"gripsight: note: {note}", file=sys.stderr)


def run_handler(args: argparse.Namespace) -> int:
    """Run ``args.handler(args)``: one line per error, its exit status, ``--debug`` traces.

    Output file options are checked first (:func:`check_output_options`). An output left
    incomplete by the error adds a ``gripsight: note:`` line naming its ``.partial`` file.
    """
    try:
        check_output_options(args)
        return int(args.handler(args))
    except GripsightError as err:
        if getattr(args, "debug", False):
            traceback.print_exc()
        _print_error(f"gripsight: error: {err}", err)
        return err.exit_code
    except KeyboardInterrupt as err:
        _print_error("gripsight: interrupted", err)
        return 130
    except BrokenPipeError:
        # The reader of our output went away (`gripsight ... | head`): not an error.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
