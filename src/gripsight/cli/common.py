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
from gripsight.errors import GripsightError, InputError, UsageError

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
        help="send the same to a new Rerun viewer window instead",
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
        return RerunSink(path, spawn=spawn)
    except RerunUnavailable as err:
        raise UsageError(f"{flag} needs the Rerun SDK: {_RERUN_HINT}") from err
    except InputError as err:
        raise UsageError(f"{flag}: {err}") from err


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


def run_handler(args: argparse.Namespace) -> int:
    """Run ``args.handler(args)``: one line per error, its exit status, ``--debug`` traces."""
    try:
        return int(args.handler(args))
    except GripsightError as err:
        if getattr(args, "debug", False):
            traceback.print_exc()
        print(f"gripsight: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("gripsight: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of our output went away (`gripsight ... | head`): not an error.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
