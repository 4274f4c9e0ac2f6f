"""gripsight: is the object in the gripper still held, is it slipping, how does it move.

The package tree is the pipeline: :mod:`gripsight.sources` give
:class:`~gripsight.frames.Frame` objects, detectors such as
:class:`gripsight.slip.SlipDetector` turn them into events
(:mod:`gripsight.events`), and :mod:`gripsight.sinks` write those out.

For a robot controller, :func:`watch` gives one :class:`~gripsight.events.WatchEvent`
per frame (holding, slipping, lost, empty or unknown)::

    for event in gripsight.watch("recording/"):
        if event.state in ("slipping", "lost"):
            stop_and_regrasp()
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

from gripsight.errors import ConfigError, GripsightError, InputError, SourceError

if TYPE_CHECKING:
    from gripsight.config import Config, load_config
    from gripsight.events import SlipEvent, WatchEvent
    from gripsight.frames import Frame, GripperState, Intrinsics
    from gripsight.runner import WatchSummary
    from gripsight.sources import Source, open_source

__version__ = "0.1.0"

__all__ = [
    "Config",
    "ConfigError",
    "Frame",
    "GripperState",
    "GripsightError",
    "InputError",
    "Intrinsics",
    "SlipEvent",
    "SourceError",
    "WatchEvent",
    "load_config",
    "open_source",
    "watch",
    "watch_all",
    "__version__",
]

PathLike = str | os.PathLike[str]

#: Names imported on first use, so that ``import gripsight`` (which every command runs
#: first) is quick and a Ctrl-C at start-up reaches the command line's handler.
_LAZY = {
    "Config": "gripsight.config",
    "load_config": "gripsight.config",
    "SlipEvent": "gripsight.events",
    "WatchEvent": "gripsight.events",
    "Frame": "gripsight.frames",
    "GripperState": "gripsight.frames",
    "Intrinsics": "gripsight.frames",
    "Source": "gripsight.sources",
    "open_source": "gripsight.sources",
}


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'gripsight' has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


def _prepare_watch(
    source: Source | PathLike, config: Config | None, calibration: PathLike | None
) -> tuple[Source, Config]:
    """The opened source and the configuration with the gripper colour resolved."""
    import dataclasses

    from gripsight.config import Config
    from gripsight.sources import Source, open_source
    from gripsight.sources.calibration import resolve_gripper_colour

    if not isinstance(source, Source):
        source = open_source(source)
    config = Config() if config is None else config
    lab, _ = resolve_gripper_colour(
        config.grasp,
        calibration=None if calibration is None else os.fspath(calibration),
        sequence=source.info.path,
    )
    grasp = dataclasses.replace(config.grasp, gripper_lab=lab)
    return source, dataclasses.replace(config, grasp=grasp)


def watch(
    source: Source | PathLike,
    config: Config | None = None,
    *,
    on_event: Callable[[WatchEvent], None] | None = None,
    calibration: PathLike | None = None,
) -> Iterator[WatchEvent]:
    """Watch a grasp: one :class:`~gripsight.events.WatchEvent` per frame of ``source``.

    The S2 grasp monitor says whether the object is held and, while it is, the S0 slip
    detector judges the object the monitor found between the fingers
    (:class:`gripsight.fusion.Watcher`). Frames are read, and events made, as the
    iterator is advanced, so a live source is watched as it goes.

    Parameters
    ----------
    source : Source or path
        A source, or a path that :func:`open_source` opens.
    config : Config or None
        ``grasp`` and ``slip`` parameters; the defaults when None.
    on_event : callable or None
        Also called with each event, before it is yielded.
    calibration : path or None
        The gripper's colour, a file written by ``gripsight grasp calibrate``.

    Returns
    -------
    iterator of WatchEvent
        One event per frame, in order.

    Raises
    ------
    SourceError
        ``source`` cannot be opened (raised by this call, not by the first ``next``).
    ConfigError
        No gripper colour: ``calibration``, then the sequence folder's ``calibration/``,
        then ``config.grasp.gripper_lab`` are tried, as ``gripsight watch`` does
        (see :func:`gripsight.sources.calibration.resolve_gripper_colour`).

    See Also
    --------
    watch_all : the same, run to the end with a callback.

    Examples
    --------
    >>> import gripsight
    >>> for event in gripsight.watch("recording/"):  # doctest: +SKIP
    ...     print(event.frame, event.state)
    0 empty
    ...
    12 holding
    """
    from gripsight.fusion import Watcher
    from gripsight.pipeline import stream

    opened, config = _prepare_watch(source, config, calibration)
    watcher = Watcher(config, camera=opened.info.camera, intrinsics=opened.info.intrinsics)
    steps = stream(opened, watcher, on_event=on_event)

    def events() -> Iterator[WatchEvent]:
        for step in steps:
            yield step.event

    return events()


def watch_all(
    source: Source | PathLike,
    on_event: Callable[[WatchEvent], None],
    config: Config | None = None,
    *,
    calibration: PathLike | None = None,
) -> WatchSummary:
    """Watch every frame of ``source``, calling ``on_event`` with each event.

    The callback form of :func:`watch` (same parameters), run to the end of the source.

    Returns
    -------
    WatchSummary
        Frames per state and the frames where the state changed.

    Examples
    --------
    >>> import gripsight
    >>> summary = gripsight.watch_all("recording/", print)  # doctest: +SKIP
    >>> summary.changes  # doctest: +SKIP
    ((0, 'empty'), (12, 'holding'), (40, 'lost'))
    """
    from gripsight.runner import run_watch

    opened, config = _prepare_watch(source, config, calibration)
    return run_watch(opened, config, on_event=on_event)
