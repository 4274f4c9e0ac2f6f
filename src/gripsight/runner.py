"""Stream a source through a detector (slip, grasp) into sinks, and summarise the run."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from gripsight.config import Config, GraspParams, SlipParams, TactileParams
from gripsight.events import (
    TACTILE_METHODS,
    GraspEvent,
    SlipEvent,
    TactileEvent,
    TactileMethod,
    WatchEvent,
)
from gripsight.frames import Frame
from gripsight.fusion import Watcher
from gripsight.grasp.draw import draw_grasp
from gripsight.grasp.monitor import GraspMonitor
from gripsight.sinks.events import CsvSink, JsonLinesSink
from gripsight.sinks.video import VideoSink
from gripsight.slip.detector import SlipAnalysis, SlipDetector
from gripsight.sources.base import Source
from gripsight.tactile.draw import draw_tactile
from gripsight.tactile.tracker import TactileAnalysis, TactileTracker

if TYPE_CHECKING:
    from gripsight.sinks.rerun import RerunSink

__all__ = [
    "SlipSummary",
    "run_slip",
    "GraspSummary",
    "run_grasp",
    "WatchSummary",
    "run_watch",
    "TactileSummary",
    "run_tactile",
]

ProgressCallback = Callable[[int, int | None], None]


@dataclass
class _Stream:
    """One pass of a detector over a source: its events, written to the sinks as they come.

    Iterating yields ``(event, analysis)`` per frame after the event has gone to every
    sink, ``on_event`` and ``progress``; ``seconds`` is the time spent in ``analyse``.
    The sinks, ``rerun`` included, are closed when the iteration ends, however it ends;
    on an exception their files stay as ``OUT.partial`` and the exception gets a note
    per file saying how far it got (see :mod:`gripsight.sinks.base`).

    ``rerun`` gets each frame, then ``rerun_parts(analysis)`` (what the detector saw, and
    the event to plot; by default ``analysis`` and ``analysis.event``) under ``kind``.
    """

    source: Source
    analyse: Callable[[Frame], Any]
    fields: tuple[str, ...]
    events_path: str | Path | None = None
    csv_path: str | Path | None = None
    video_path: str | Path | None = None
    draw: Callable[[Frame, Any], NDArray[np.uint8]] | None = None
    progress: ProgressCallback | None = None
    on_event: Callable[[Any], None] | None = None
    rerun: RerunSink | None = None
    kind: str = "events"
    rerun_parts: Callable[[Any], tuple[Any, Any]] | None = None
    seconds: float = 0.0

    def __iter__(self) -> Iterator[tuple[Any, Any]]:
        with ExitStack() as outputs:
            # A sink left on an exception keeps its file as OUT.partial and adds a note.
            if self.rerun is not None:
                outputs.enter_context(self.rerun)
                if self.source.info.intrinsics is not None:
                    self.rerun.log_camera(self.source.info.intrinsics)
            jsonl = table = video = None
            if self.events_path is not None:
                jsonl = outputs.enter_context(JsonLinesSink(self.events_path))
            if self.csv_path is not None:
                table = outputs.enter_context(CsvSink(self.csv_path, self.fields))
            if self.video_path is not None and self.draw is not None:
                video = outputs.enter_context(VideoSink(self.video_path, self.source.info.fps))
            yield from self._run(jsonl, table, video)

    def _run(
        self, jsonl: JsonLinesSink | None, table: CsvSink | None, video: VideoSink | None
    ) -> Iterator[tuple[Any, Any]]:
        done = 0
        for frame in self.source:
            t0 = time.perf_counter()
            analysis = self.analyse(frame)
            self.seconds += time.perf_counter() - t0
            event = analysis.event
            for sink in (jsonl, table):
                if sink is not None:
                    sink.write(event)
            if video is not None and self.draw is not None:
                video.write(self.draw(frame, analysis))
            if self.rerun is not None:
                seen, record = (
                    (analysis, event) if self.rerun_parts is None else self.rerun_parts(analysis)
                )
                self.rerun.log_frame(frame)
                self.rerun.log_analysis(self.kind, seen)
                self.rerun.log_event(record, kind=self.kind)
            if self.on_event is not None:
                self.on_event(event)
            done += 1
            if self.progress is not None:
                self.progress(done, self.source.info.frames)
            yield event, analysis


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
    rerun: RerunSink | None = None,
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
    rerun : RerunSink or None
        Gets every frame, the object mask, ellipse and flow, and the event fields as
        time series under ``slip/``; closed when the run ends.

    Returns
    -------
    SlipSummary
    """
    detector = SlipDetector(params, camera=source.info.camera)

    def draw(frame: Frame, analysis: SlipAnalysis) -> NDArray[np.uint8]:
        from gripsight.slip.draw import draw_slip

        return draw_slip(frame, analysis, threshold_px=params.threshold_px)

    stream = _Stream(
        source,
        detector.analyse,
        SlipEvent.FIELDS,
        events_path,
        csv_path,
        video_path,
        draw,
        progress,
        on_event,
        rerun,
        "slip",
    )
    frames = valid = slips = 0
    reasons: Counter[str] = Counter()
    first: SlipEvent | None = None
    start = time.perf_counter()
    for event, _ in stream:
        frames += 1
        valid += event.valid
        if not event.valid:
            reasons[event.reason or "unknown"] += 1
        slips += event.slip
        if event.slip and first is None:
            first = event
    return SlipSummary(
        frames=frames,
        valid_frames=valid,
        slip_frames=slips,
        first_slip_frame=None if first is None else first.frame,
        first_slip_stamp_s=None if first is None else first.stamp_s,
        detector_seconds=stream.seconds,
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
    rerun: RerunSink | None = None,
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
    rerun : RerunSink or None
        Gets every frame, the gripper, arm and object masks and the contact points, and
        the event fields as time series under ``grasp/``; closed when the run ends.

    Returns
    -------
    GraspSummary
    """
    monitor = GraspMonitor(params)
    stream = _Stream(
        source,
        monitor.analyse,
        GraspEvent.FIELDS,
        events_path,
        csv_path,
        video_path,
        lambda frame, a: draw_grasp(frame.colour, a.status),
        progress,
        on_event,
        rerun,
        "grasp",
    )
    frames = valid = held = 0
    reasons: Counter[str] = Counter()
    changes: list[tuple[int, bool]] = []
    last: bool | None = None
    start = time.perf_counter()
    for event, _ in stream:
        frames += 1
        valid += event.valid
        held += event.held
        if not event.valid:
            reasons[event.reason or "unknown"] += 1
        elif last is not None and event.held != last:
            changes.append((event.frame, event.held))
        if event.valid:
            last = event.held
    return GraspSummary(
        frames=frames,
        valid_frames=valid,
        held_frames=held,
        changes=tuple(changes),
        monitor_seconds=stream.seconds,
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
    rerun: RerunSink | None = None,
) -> WatchSummary:
    """Watch ``source`` with the grasp monitor and the slip detector joined per frame.

    Parameters
    ----------
    source : Source
    config : Config
        ``grasp`` and ``slip`` parameters.
    events_path, csv_path : path or None
        JSON-lines and CSV records (:class:`~gripsight.events.WatchEvent`).
    progress : callable or None
        ``progress(frames_done, frames_total_or_None)`` after every frame.
    on_event : callable or None
        Called with every record, in order.
    rerun : RerunSink or None
        Gets every frame, what the grasp monitor and the slip detector saw, the state
        and the record's fields as time series under ``watch/``; closed when the run
        ends.

    Returns
    -------
    WatchSummary
    """
    watcher = Watcher(config, camera=source.info.camera)
    stream = _Stream(
        source,
        watcher.analyse,
        WatchEvent.FIELDS,
        events_path,
        csv_path,
        progress=progress,
        on_event=on_event,
        rerun=rerun,
        kind="watch",
    )
    states: Counter[str] = Counter()
    changes: list[tuple[int, str]] = []
    start = time.perf_counter()
    for event, _ in stream:
        states[event.state] += 1
        if not changes or changes[-1][1] != event.state:
            changes.append((event.frame, event.state))
    return WatchSummary(
        sum(states.values()),
        dict(states.most_common()),
        tuple(changes),
        stream.seconds,
        time.perf_counter() - start,
    )


@dataclass(frozen=True)
class TactileSummary:
    """What a run of the tactile trackers over one source measured.

    ``lk_points_initial`` are the corners found on the reference frame and
    ``lk_points_final`` those still tracked on the last frame; ``lk_points_lost`` and
    ``lk_points_added`` count drops and re-detections over the run.
    """

    frames: int
    valid_frames: int
    reference_frame: int | None
    lk_points_initial: int | None
    lk_points_final: int | None
    lk_points_lost: int
    lk_points_added: int
    blob_markers: int | None
    blob_markers_final: int | None
    tracker_seconds: float
    seconds: float
    invalid_reasons: dict[str, int] = field(default_factory=dict)

    @property
    def fps(self) -> float:
        """Frames per second through the trackers."""
        return self.frames / self.tracker_seconds if self.tracker_seconds > 0 else 0.0


@dataclass(frozen=True)
class _TactileRow:
    """A tactile event as the table row of the methods run."""

    event: TactileEvent
    methods: tuple[TactileMethod, ...]

    def to_dict(self) -> dict[str, Any]:
        return self.event.row(self.methods)


@dataclass(frozen=True)
class _TactileStep:
    event: _TactileRow
    analysis: TactileAnalysis


def run_tactile(
    source: Source,
    params: TactileParams = TactileParams(),
    *,
    methods: tuple[TactileMethod, ...] = TACTILE_METHODS,
    csv_path: str | Path | None = None,
    events_path: str | Path | None = None,
    points_path: str | Path | None = None,
    video_path: str | Path | None = None,
    video_gain: float = 1.0,
    progress: ProgressCallback | None = None,
    on_event: Callable[[TactileEvent], None] | None = None,
    rerun: RerunSink | None = None,
) -> TactileSummary:
    """Run the S1 tactile trackers over ``source``, writing tables and a video.

    Parameters
    ----------
    source : Source
        Frames of a camera watching a marker array.
    params : TactileParams
    methods : tuple of {"lk", "blob", "brightness"}
    csv_path : path or None
        One row per frame: ``frame,stamp_s`` and the columns of the methods run
        (:meth:`TactileEvent.columns`).
    events_path : path or None
        The same rows as JSON lines.
    points_path : path or None
        The Lucas-Kanade tracks, one row per point and frame:
        ``frame,stamp_s,id,ref_x_px,ref_y_px,x_px,y_px``.
    video_path : path or None
        MP4 with the tracks drawn (S1 Fig. 8); lines ``video_gain`` times their length.
    progress, on_event : callable or None
        As for :func:`run_slip`.
    rerun : RerunSink or None
        Gets every frame, the image the trackers saw, the tracked points with their
        displacement arrows, and the event fields as time series under ``tactile/``;
        closed when the run ends.
    """
    tracker = TactileTracker(params, methods=methods)
    methods = tracker.methods

    def analyse(frame: Frame) -> _TactileStep:
        analysis = tracker.analyse(frame)
        return _TactileStep(_TactileRow(analysis.event, methods), analysis)

    stream = _Stream(
        source,
        analyse,
        TactileEvent.columns(methods),
        events_path,
        csv_path,
        video_path,
        lambda frame, step: draw_tactile(frame.colour, step.analysis, gain=video_gain),
        progress,
        None if on_event is None else (lambda row: on_event(row.event)),
        rerun,
        "tactile",
        lambda step: (step.analysis, step.analysis.event),
    )
    points = None
    if points_path is not None:
        from gripsight.sinks.events import open_for_writing

        points = open_for_writing(points_path)
        points.write("frame,stamp_s,id,ref_x_px,ref_y_px,x_px,y_px\n")
    frames = valid = lost = added = 0
    initial = final = markers = markers_final = None
    reasons: Counter[str] = Counter()
    start = time.perf_counter()
    try:
        for row, step in stream:
            event, analysis = row.event, step.analysis
            frames += 1
            valid += event.valid
            if not event.valid:
                reasons[event.reason or "unknown"] += 1
            if analysis.lk is not None:
                lost += analysis.lk.lost
                added += analysis.lk.added
                final = len(analysis.lk)
                if event.frame == tracker.reference_index:
                    initial = final
                if points is not None:
                    lk = analysis.lk
                    for i, r, c in zip(lk.ids, lk.reference_xy, lk.current_xy, strict=True):
                        points.write(
                            f"{event.frame},{event.stamp_s:.6g},{i},"
                            f"{r[0]:.3f},{r[1]:.3f},{c[0]:.3f},{c[1]:.3f}\n"
                        )
            if analysis.blob is not None:
                markers = analysis.blob.markers
                markers_final = len(analysis.blob)
    finally:
        if points is not None:
            points.close()
    return TactileSummary(
        frames=frames,
        valid_frames=valid,
        reference_frame=tracker.reference_index,
        lk_points_initial=initial,
        lk_points_final=final,
        lk_points_lost=lost,
        lk_points_added=added,
        blob_markers=markers,
        blob_markers_final=markers_final,
        tracker_seconds=stream.seconds,
        seconds=time.perf_counter() - start,
        invalid_reasons=dict(reasons.most_common()),
    )
