"""Stream a source through a detector (slip, grasp) into sinks, and summarise the run."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from gripsight.config import Config, GraspParams, SlipParams
from gripsight.events import SlipEvent
from gripsight.grasp.draw import draw_grasp
from gripsight.grasp.events import GraspEvent
from gripsight.grasp.monitor import GraspMonitor
from gripsight.sinks.events import CsvSink, JsonLinesSink
from gripsight.sinks.video import VideoSink
from gripsight.slip.detector import SlipDetector
from gripsight.sources.base import Source
from gripsight.watch import Watcher, WatchEvent

__all__ = [
    "SlipSummary",
    "run_slip",
    "GraspSummary",
    "run_grasp",
    "WatchSummary",
    "run_watch",
]

ProgressCallback = Callable[[int, int | None], None]


@dataclass(frozen=True)
class SlipSummary:
    """What a run of the slip detector over one source found.

    ``fps`` is the detector's processing rate (frames per second of wall time spent in
    the detector, reading and writing excluded); ``seconds`` the whole run.
    """

    frames: int
    valid_frames: int
    slip_frames: int
    first_slip_frame: int | None
    first_slip_stamp_s: float | None
    detector_seconds: float
    seconds: float
    #: How many frames could not be judged, by reason ("no depth", "first frame", ...).
    invalid_reasons: dict[str, int] = field(default_factory=dict)

    @property
    def fps(self) -> float:
        """Frames per second through the detector."""
        return self.frames / self.detector_seconds if self.detector_seconds > 0 else 0.0


def run_slip(
    source: Source,
    params: SlipParams = SlipParams(),
    *,
    events_path: str | Path | None = None,
    csv_path: str | Path | None = None,
    video_path: str | Path | None = None,
    progress: ProgressCallback | None = None,
    on_event: Callable[[SlipEvent], None] | None = None,
) -> SlipSummary:
    """Run the S0 slip detector over ``source``, writing events and an annotated video.

    Parameters
    ----------
    source : Source
        Frames in order; ``source.info.camera`` chooses stabilisation.
    params : SlipParams
    events_path, csv_path, video_path : path or None
        JSON-lines events, CSV events, annotated MP4 (frame with ellipse and arrow beside
        the HSV flow panel).
    progress : callable or None
        Called as ``progress(frames_done, frames_total_or_None)`` after every frame.
    on_event : callable or None
        Called with every event, in order.

    Returns
    -------
    SlipSummary
    """
    detector = SlipDetector(params, camera=source.info.camera)
    jsonl = JsonLinesSink(events_path) if events_path is not None else None
    table = CsvSink(csv_path, SlipEvent.FIELDS) if csv_path is not None else None
    video = VideoSink(video_path, source.info.fps) if video_path is not None else None
    draw = None
    if video is not None:
        from gripsight.slip.draw import draw_slip

        draw = draw_slip
    frames = valid = slips = 0
    reasons: Counter[str] = Counter()
    first: SlipEvent | None = None
    spent = 0.0
    start = time.perf_counter()
    try:
        for frame in source:
            t0 = time.perf_counter()
            analysis = detector.analyse(frame)
            spent += time.perf_counter() - t0
            event = analysis.event
            frames += 1
            valid += event.valid
            if not event.valid:
                reasons[event.reason or "unknown"] += 1
            slips += event.slip
            if event.slip and first is None:
                first = event
            if jsonl is not None:
                jsonl.write(event)
            if table is not None:
                table.write(event)
            if video is not None and draw is not None:
                video.write(draw(frame, analysis, threshold_px=params.threshold_px))
            if on_event is not None:
                on_event(event)
            if progress is not None:
                progress(frames, source.info.frames)
    finally:
        for sink in (jsonl, table, video):
            if sink is not None:
                sink.close()
    return SlipSummary(
        frames=frames,
        valid_frames=valid,
        slip_frames=slips,
        first_slip_frame=None if first is None else first.frame,
        first_slip_stamp_s=None if first is None else first.stamp_s,
        detector_seconds=spent,
        seconds=time.perf_counter() - start,
        invalid_reasons=dict(reasons.most_common()),
    )


@dataclass(frozen=True)
class GraspSummary:
    """What a run of the grasp monitor over one source found.

    ``ms_per_frame`` is the monitor's own time per frame (reading and writing excluded).
    """

    frames: int
    valid_frames: int
    held_frames: int
    #: Frames where ``held`` changed, as ``(frame, held)`` after the first valid frame.
    changes: tuple[tuple[int, bool], ...]
    monitor_seconds: float
    seconds: float
    invalid_reasons: dict[str, int] = field(default_factory=dict)

    @property
    def ms_per_frame(self) -> float:
        """Milliseconds per frame in the monitor."""
        return 1000.0 * self.monitor_seconds / self.frames if self.frames else 0.0


def run_grasp(
    source: Source,
    params: GraspParams = GraspParams(),
    *,
    events_path: str | Path | None = None,
    csv_path: str | Path | None = None,
    video_path: str | Path | None = None,
    progress: ProgressCallback | None = None,
    on_event: Callable[[GraspEvent], None] | None = None,
) -> GraspSummary:
    """Run the S2 grasp monitor over ``source``, writing events and an annotated video.

    Parameters
    ----------
    source : Source
        Frames in order (with depth; a frame without depth is reported "no depth").
    params : GraspParams
    events_path, csv_path, video_path : path or None
        JSON-lines events, CSV events, MP4 with the Lab mask, the arm contour and the
        contact points drawn (S2 Fig. 10).
    progress : callable or None
        Called as ``progress(frames_done, frames_total_or_None)`` after every frame.
    on_event : callable or None
        Called with every event, in order.

    Returns
    -------
    GraspSummary
    """
    monitor = GraspMonitor(params)
    jsonl = JsonLinesSink(events_path) if events_path is not None else None
    table = CsvSink(csv_path, GraspEvent.FIELDS) if csv_path is not None else None
    video = VideoSink(video_path, source.info.fps) if video_path is not None else None
    frames = valid = held = 0
    reasons: Counter[str] = Counter()
    changes: list[tuple[int, bool]] = []
    last: bool | None = None
    spent = 0.0
    start = time.perf_counter()
    try:
        for frame in source:
            t0 = time.perf_counter()
            analysis = monitor.analyse(frame)
            spent += time.perf_counter() - t0
            event = analysis.event
            frames += 1
            valid += event.valid
            held += event.held
            if not event.valid:
                reasons[event.reason or "unknown"] += 1
            elif last is not None and event.held != last:
                changes.append((event.frame, event.held))
            if event.valid:
                last = event.held
            if jsonl is not None:
                jsonl.write(event)
            if table is not None:
                table.write(event)
            if video is not None:
                video.write(draw_grasp(frame.colour, analysis.status))
            if on_event is not None:
                on_event(event)
            if progress is not None:
                progress(frames, source.info.frames)
    finally:
        for sink in (jsonl, table, video):
            if sink is not None:
                sink.close()
    return GraspSummary(
        frames=frames,
        valid_frames=valid,
        held_frames=held,
        changes=tuple(changes),
        monitor_seconds=spent,
        seconds=time.perf_counter() - start,
        invalid_reasons=dict(reasons.most_common()),
    )


@dataclass(frozen=True)
class WatchSummary:
    """What watching one source found: frames per state and the frames it changed at."""

    frames: int
    #: Frames per state, most frequent first.
    states: dict[str, int]
    #: ``(frame, state)`` wherever the state changed (the first frame included).
    changes: tuple[tuple[int, str], ...]
    watch_seconds: float
    seconds: float

    @property
    def ms_per_frame(self) -> float:
        """Milliseconds per frame in the grasp monitor and slip detector together."""
        return 1000.0 * self.watch_seconds / self.frames if self.frames else 0.0


def run_watch(
    source: Source,
    config: Config = Config(),
    *,
    events_path: str | Path | None = None,
    csv_path: str | Path | None = None,
    progress: ProgressCallback | None = None,
    on_event: Callable[[WatchEvent], None] | None = None,
) -> WatchSummary:
    """Watch ``source`` with the grasp monitor and the slip detector joined per frame.

    Parameters
    ----------
    source : Source
    config : Config
        ``grasp`` and ``slip`` parameters.
    events_path, csv_path : path or None
        JSON-lines and CSV records (:class:`~gripsight.watch.WatchEvent`).
    progress : callable or None
        ``progress(frames_done, frames_total_or_None)`` after every frame.
    on_event : callable or None
        Called with every record, in order.

    Returns
    -------
    WatchSummary
    """
    watcher = Watcher(config, camera=source.info.camera)
    jsonl = JsonLinesSink(events_path) if events_path is not None else None
    table = CsvSink(csv_path, WatchEvent.FIELDS) if csv_path is not None else None
    states: Counter[str] = Counter()
    changes: list[tuple[int, str]] = []
    frames = 0
    spent = 0.0
    start = time.perf_counter()
    try:
        for frame in source:
            t0 = time.perf_counter()
            event = watcher.update(frame)
            spent += time.perf_counter() - t0
            frames += 1
            states[event.state] += 1
            if not changes or changes[-1][1] != event.state:
                changes.append((event.frame, event.state))
            for sink in (jsonl, table):
                if sink is not None:
                    sink.write(event)
            if on_event is not None:
                on_event(event)
            if progress is not None:
                progress(frames, source.info.frames)
    finally:
        for sink in (jsonl, table):
            if sink is not None:
                sink.close()
    return WatchSummary(frames, dict(states.most_common()), tuple(changes), spent,
                        time.perf_counter() - start)
