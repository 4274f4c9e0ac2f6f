"""Stream a source through a detector (slip, grasp) into sinks, and summarise the run."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Generic, TypeVar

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
from gripsight.frames import Frame, Intrinsics
from gripsight.fusion import WatchAnalysis, Watcher
from gripsight.grasp.draw import draw_grasp
from gripsight.grasp.monitor import GraspAnalysis, GraspMonitor
from gripsight.pipeline import (
    Analysis,
    Detector,
    EventSink,
    FrameSink,
    ProgressCallback,
    Step,
    StreamSummary,
    finish_sinks,
    run,
)
from gripsight.sinks.events import CsvSink, JsonLinesSink
from gripsight.sinks.video import VideoSink
from gripsight.slip.detector import SlipAnalysis
from gripsight.sources.base import Source
from gripsight.tactile.draw import draw_tactile
from gripsight.tactile.tracker import TactileAnalysis, TactileTracker

if TYPE_CHECKING:
    from gripsight.sinks.rerun import RerunSink

__all__ = [
    "ProgressCallback",
    "SlipSummary",
    "run_slip",
    "GraspSummary",
    "run_grasp",
    "WatchSummary",
    "run_watch",
    "TactileSummary",
    "run_tactile",
]

Image = NDArray[np.uint8]
A = TypeVar("A", bound=Analysis[Any])


def _run(
    source: Source,
    detector: Detector[A, Any],
    *,
    event_sinks: Callable[[], list[EventSink[Any]]],
    frame_sinks: Callable[[], list[FrameSink[A]]],
    progress: ProgressCallback | None,
    on_event: Callable[[Any], None] | None,
    on_step: Callable[[Step[A, Any]], None],
) -> StreamSummary:
    """:func:`gripsight.pipeline.run` with sinks opened here: when one cannot be opened,
    those already open are closed before the error goes on."""
    events = event_sinks()
    try:
        frames = frame_sinks()
    except BaseException as err:
        finish_sinks(events, err)
        raise
    return run(
        source,
        detector,
        event_sinks=events,
        frame_sinks=frames,
        total=source.info.frames,
        progress=progress,
        on_event=on_event,
        on_step=on_step,
    )


# -------------------------------------------------------------------------------------
# Sinks of frames with their analysis, and the sinks a run asks for


class _VideoFrames(Generic[A]):
    """Frames drawn with their analysis into an annotated video."""

    def __init__(self, path: str | Path, fps: float, draw: Callable[[Frame, A], Image]) -> None:
        self._video = VideoSink(path, fps)
        self._draw = draw

    def write_frame(self, frame: Frame, analysis: A) -> None:
        self._video.write(self._draw(frame, analysis))

    def close(self) -> None:
        self._video.close()

    def abort(self) -> str | None:
        return self._video.abort()


class _RerunFrames(Generic[A]):
    """Frames, what the detector saw and the event's fields, to a Rerun recording."""

    def __init__(
        self,
        rerun: RerunSink,
        kind: str,
        parts: Callable[[A], tuple[object, Any]] | None = None,
        *,
        intrinsics: Intrinsics | None = None,
    ) -> None:
        self._rerun = rerun
        self._kind = kind
        self._parts = parts
        self._intrinsics = intrinsics
        self._camera_logged = False

    def write_frame(self, frame: Frame, analysis: A) -> None:
        if not self._camera_logged and self._intrinsics is not None:
            self._rerun.log_camera(self._intrinsics)
        self._camera_logged = True
        seen, record = (analysis, analysis.event) if self._parts is None else self._parts(analysis)
        self._rerun.log_frame(frame)
        self._rerun.log_analysis(self._kind, seen)
        self._rerun.log_event(record, kind=self._kind)

    def close(self) -> None:
        self._rerun.close()

    def abort(self) -> str | None:
        return self._rerun.abort()


def _event_sinks(
    events_path: str | Path | None, csv_path: str | Path | None, fields: tuple[str, ...]
) -> list[EventSink[Any]]:
    sinks: list[EventSink[Any]] = []
    if events_path is not None:
        sinks.append(JsonLinesSink(events_path))
    if csv_path is not None:
        try:
            sinks.append(CsvSink(csv_path, fields))
        except BaseException as err:
            finish_sinks(sinks, err)
            raise
    return sinks


def _frame_sinks(
    source: Source,
    *,
    video_path: str | Path | None,
    draw: Callable[[Frame, A], Image] | None,
    rerun: RerunSink | None,
    kind: str,
    parts: Callable[[A], tuple[object, Any]] | None = None,
) -> list[FrameSink[A]]:
    sinks: list[FrameSink[A]] = []
    if video_path is not None and draw is not None:
        sinks.append(_VideoFrames(video_path, source.info.fps, draw))
    if rerun is not None:
        sinks.append(_RerunFrames(rerun, kind, parts, intrinsics=source.info.intrinsics))
    return sinks


@dataclass(frozen=True, kw_only=True)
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
    from gripsight.slip.reference import slip_detector_for

    info = source.info
    detector = slip_detector_for(
        params, camera=info.camera, intrinsics=info.intrinsics, has_depth=info.has_depth
    )

    def draw(frame: Frame, analysis: SlipAnalysis) -> NDArray[np.uint8]:
        from gripsight.slip.draw import draw_slip

        return draw_slip(frame, analysis, threshold_px=params.threshold_px)

    slips: list[SlipEvent] = []

    def tally(step: Step[SlipAnalysis, SlipEvent]) -> None:
        if step.event.slip:
            slips.append(step.event)

    summary = _run(
        source,
        detector,
        event_sinks=lambda: _event_sinks(events_path, csv_path, SlipEvent.FIELDS),
        frame_sinks=lambda: _frame_sinks(
            source, video_path=video_path, draw=draw, rerun=rerun, kind="slip"
        ),
        progress=progress,
        on_event=on_event,
        on_step=tally,
    )
    first = slips[0] if slips else None
    return SlipSummary(
        frames=summary.frames,
        valid_frames=summary.valid_frames,
        slip_frames=len(slips),
        first_slip_frame=None if first is None else first.frame,
        first_slip_stamp_s=None if first is None else first.stamp_s,
        detector_seconds=summary.detector_seconds,
        seconds=summary.seconds,
        invalid_reasons=summary.invalid_reasons,
    )


@dataclass(frozen=True, kw_only=True)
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
    #: Frames whose verdict the gripper's finger readings decided
    #: (``grasp.closure.mode = "decide"``), and of those, the frames where the camera's
    #: own verdict agreed with theirs.
    readings_frames: int = 0
    camera_agreed_frames: int = 0
    #: Frames where the camera's own verdict was held on missing depth between the
    #: fingers (``GraspStatus.holes``: a transparent object, or one the depth camera
    #: reads nothing on).
    hole_frames: int = 0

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
    monitor = GraspMonitor(params, intrinsics=source.info.intrinsics)
    held = readings = agreed = holes = 0
    changes: list[tuple[int, bool]] = []
    last: bool | None = None
    deciding = params.closure.mode == "decide"

    def tally(step: Step[GraspAnalysis, GraspEvent]) -> None:
        nonlocal held, last, readings, agreed, holes
        event = step.event
        held += event.held
        status = step.analysis.status
        holes += status.holes is not None
        if deciding and status.closure_held is not None:
            readings += 1
            agreed += status.vision_held == status.closure_held
        if event.valid:
            if last is not None and event.held != last:
                changes.append((event.frame, event.held))
            last = event.held

    summary = _run(
        source,
        monitor,
        event_sinks=lambda: _event_sinks(events_path, csv_path, GraspEvent.FIELDS),
        frame_sinks=lambda: _frame_sinks(
            source,
            video_path=video_path,
            draw=lambda frame, a: draw_grasp(frame.colour, a.status),
            rerun=rerun,
            kind="grasp",
        ),
        progress=progress,
        on_event=on_event,
        on_step=tally,
    )
    return GraspSummary(
        frames=summary.frames,
        valid_frames=summary.valid_frames,
        held_frames=held,
        changes=tuple(changes),
        monitor_seconds=summary.detector_seconds,
        seconds=summary.seconds,
        invalid_reasons=summary.invalid_reasons,
        readings_frames=readings,
        camera_agreed_frames=agreed,
        hole_frames=holes,
    )


@dataclass(frozen=True, kw_only=True)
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
    watcher = Watcher(config, camera=source.info.camera, intrinsics=source.info.intrinsics)
    states: Counter[str] = Counter()
    changes: list[tuple[int, str]] = []

    def tally(step: Step[WatchAnalysis, WatchEvent]) -> None:
        state = step.event.state
        states[state] += 1
        if not changes or changes[-1][1] != state:
            changes.append((step.event.frame, state))

    summary = _run(
        source,
        watcher,
        event_sinks=lambda: _event_sinks(events_path, csv_path, WatchEvent.FIELDS),
        frame_sinks=lambda: _frame_sinks(
            source, video_path=None, draw=None, rerun=rerun, kind="watch"
        ),
        progress=progress,
        on_event=on_event,
        on_step=tally,
    )
    return WatchSummary(
        frames=summary.frames,
        states=dict(states.most_common()),
        changes=tuple(changes),
        watch_seconds=summary.detector_seconds,
        seconds=summary.seconds,
    )


@dataclass(frozen=True, kw_only=True)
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
class _Row:
    """A tactile event as the table row of the methods run (its columns)."""

    FIELDS: ClassVar[tuple[str, ...]] = ()

    data: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return self.data


class _TactileRows:
    """Writes tactile events to an event sink as rows of the methods run."""

    def __init__(self, sink: EventSink[Any], methods: tuple[TactileMethod, ...]) -> None:
        self._sink = sink
        self._methods = methods

    def write(self, event: TactileEvent) -> None:
        self._sink.write(_Row(event.row(self._methods)))

    def close(self) -> None:
        self._sink.close()

    def abort(self) -> str | None:
        abort = getattr(self._sink, "abort", None)
        if abort is None:
            self._sink.close()
            return None
        note: str | None = abort()
        return note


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
    columns = TactileEvent.columns(methods)
    points = None
    lost = added = 0
    initial = final = markers = markers_final = None

    def tally(step: Step[TactileAnalysis, TactileEvent]) -> None:
        nonlocal lost, added, initial, final, markers, markers_final
        event, analysis = step.event, step.analysis
        if analysis.lk is not None:
            lk = analysis.lk
            lost += lk.lost
            added += lk.added
            final = len(lk)
            if event.frame == tracker.reference_index:
                initial = final
            if points is not None:
                for i, r, c in zip(lk.ids, lk.reference_xy, lk.current_xy, strict=True):
                    points.write(
                        f"{event.frame},{event.stamp_s:.6g},{i},"
                        f"{r[0]:.3f},{r[1]:.3f},{c[0]:.3f},{c[1]:.3f}\n"
                    )
        if analysis.blob is not None:
            markers = analysis.blob.markers
            markers_final = len(analysis.blob)

    if points_path is not None:
        from gripsight.sinks.events import open_for_writing

        points = open_for_writing(points_path)
        points.write("frame,stamp_s,id,ref_x_px,ref_y_px,x_px,y_px\n")
    try:
        summary = _run(
            source,
            tracker,
            event_sinks=lambda: [
                _TactileRows(sink, methods) for sink in _event_sinks(events_path, csv_path, columns)
            ],
            frame_sinks=lambda: _frame_sinks(
                source,
                video_path=video_path,
                draw=lambda frame, a: draw_tactile(frame.colour, a, gain=video_gain),
                rerun=rerun,
                kind="tactile",
            ),
            progress=progress,
            on_event=on_event,
            on_step=tally,
        )
    finally:
        if points is not None:
            points.close()
    return TactileSummary(
        frames=summary.frames,
        valid_frames=summary.valid_frames,
        reference_frame=tracker.reference_index,
        lk_points_initial=initial,
        lk_points_final=final,
        lk_points_lost=lost,
        lk_points_added=added,
        blob_markers=markers,
        blob_markers_final=markers_final,
        tracker_seconds=summary.detector_seconds,
        seconds=summary.seconds,
        invalid_reasons=summary.invalid_reasons,
    )
