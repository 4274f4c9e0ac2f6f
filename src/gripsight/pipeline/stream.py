"""One streaming loop: a source through a detector into sinks, with a typed summary."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from gripsight.frames import Frame
from gripsight.pipeline.protocols import Analysis, Detector, Event, EventSink, FrameSink

__all__ = [
    "Pipe",
    "ProgressCallback",
    "Step",
    "Stream",
    "StreamSummary",
    "Tally",
    "finish_sinks",
    "run",
    "stream",
]

#: Called as ``progress(frames_done, frames_total_or_None)`` after every frame.
ProgressCallback = Callable[[int, int | None], None]

A = TypeVar("A", bound=Analysis[Any])
E = TypeVar("E", bound=Event)


@dataclass(frozen=True, kw_only=True)
class Step(Generic[A, E]):
    """One frame through the detector: the frame, what the detector saw, its event."""

    frame: Frame
    analysis: A
    event: E


@dataclass(frozen=True, kw_only=True)
class StreamSummary:
    """What one pass over a source counted.

    ``detector_seconds`` is the wall time spent in ``analyse`` (reading and writing
    excluded); ``seconds`` the whole pass.
    """

    frames: int
    valid_frames: int
    #: How many frames could not be judged, by reason, most frequent first.
    invalid_reasons: dict[str, int] = field(default_factory=dict)
    detector_seconds: float
    seconds: float

    @property
    def fps(self) -> float:
        """Frames per second through the detector."""
        return self.frames / self.detector_seconds if self.detector_seconds > 0 else 0.0

    @property
    def ms_per_frame(self) -> float:
        """Milliseconds per frame in the detector."""
        return 1000.0 * self.detector_seconds / self.frames if self.frames else 0.0


class Tally:
    """Counts frames, valid frames and the reasons of the others, event by event."""

    def __init__(self) -> None:
        self.frames = 0
        self.valid_frames = 0
        self.reasons: Counter[str] = Counter()

    def add(self, event: Event) -> None:
        """Count one event."""
        self.frames += 1
        if event.valid:
            self.valid_frames += 1
        else:
            self.reasons[event.reason or "unknown"] += 1

    def summary(self, *, detector_seconds: float, seconds: float) -> StreamSummary:
        """The counts so far as a :class:`StreamSummary`."""
        return StreamSummary(
            frames=self.frames,
            valid_frames=self.valid_frames,
            invalid_reasons=dict(self.reasons.most_common()),
            detector_seconds=detector_seconds,
            seconds=seconds,
        )


def finish_sinks(
    sinks: Iterable[EventSink[Any] | FrameSink[Any]], error: BaseException | None = None
) -> None:
    """Close ``sinks``, or abort them after ``error`` (the exception that stopped the run).

    A sink that has ``abort()`` is aborted when there is an error, and the line it returns
    is added to ``error``'s notes; any other sink is closed. Every sink is finished even
    when another fails; the first failure is raised after.
    """
    first: BaseException | None = None
    for sink in sinks:
        try:
            abort = getattr(sink, "abort", None) if error is not None else None
            if abort is None:
                sink.close()
                continue
            note = abort()
            if note and error is not None:
                error.add_note(note)
        except Exception as err:  # finishes the others, then raises the first
            first = first or err
    if first is not None:
        raise first


class Pipe(Generic[A, E]):
    """The push side of the seam: frames handed in one at a time, as a callback gets them.

    ``push(frame)`` runs the detector on it and hands the event to every event sink, the
    frame to every frame sink, then to ``on_event``; :class:`Stream` is this, driven by an
    iterable. Used where frames arrive by callback (the ROS 2 node).
    """

    def __init__(
        self,
        detector: Detector[A, E],
        *,
        event_sinks: Sequence[EventSink[E]] = (),
        frame_sinks: Sequence[FrameSink[A]] = (),
        on_event: Callable[[E], None] | None = None,
    ) -> None:
        self.detector = detector
        self.event_sinks = tuple(event_sinks)
        self.frame_sinks = tuple(frame_sinks)
        self.on_event = on_event
        #: Wall time spent in ``detector.analyse`` so far, in seconds.
        self.detector_seconds = 0.0
        #: Frames pushed so far.
        self.frames = 0

    def push(self, frame: Frame) -> Step[A, E]:
        """Run the detector on ``frame`` and hand the result to the sinks."""
        t0 = time.perf_counter()
        analysis = self.detector.analyse(frame)
        self.detector_seconds += time.perf_counter() - t0
        event: E = analysis.event
        for sink in self.event_sinks:
            sink.write(event)
        for frame_sink in self.frame_sinks:
            frame_sink.write_frame(frame, analysis)
        if self.on_event is not None:
            self.on_event(event)
        self.frames += 1
        return Step(frame=frame, analysis=analysis, event=event)

    def close(self, error: BaseException | None = None) -> None:
        """Finish every sink; safe to repeat.

        Without ``error`` each sink is closed (its output completed). With the exception
        that stopped the run, a sink that has ``abort()`` is aborted instead and the line
        it returns is added to ``error``'s notes. Every sink is finished even when another
        fails; the first failure is raised after.
        """
        sinks: list[EventSink[E] | FrameSink[A]] = [*self.event_sinks, *self.frame_sinks]
        self.event_sinks = ()
        self.frame_sinks = ()
        finish_sinks(sinks, error)


class Stream(Generic[A, E]):
    """One pass of a detector over frames; iterate it for the :class:`Step` of each frame.

    Each event has gone to every event sink, each frame to every frame sink, then to
    ``on_event`` and ``progress``, before its step is yielded (a :class:`Pipe` fed from
    ``frames``). Every sink is closed when the source ends; when the iteration stops
    before (an error, Ctrl-C, the caller's ``break``) the sinks that can are aborted, so
    their outputs are not taken for complete ones (see :meth:`Pipe.close`).
    """

    def __init__(
        self,
        frames: Iterable[Frame],
        detector: Detector[A, E],
        *,
        event_sinks: Sequence[EventSink[E]] = (),
        frame_sinks: Sequence[FrameSink[A]] = (),
        total: int | None = None,
        progress: ProgressCallback | None = None,
        on_event: Callable[[E], None] | None = None,
    ) -> None:
        self.frames = frames
        self.pipe = Pipe(
            detector, event_sinks=event_sinks, frame_sinks=frame_sinks, on_event=on_event
        )
        self.total = total
        self.progress = progress

    @property
    def detector_seconds(self) -> float:
        """Wall time spent in the detector's ``analyse`` so far, in seconds."""
        return self.pipe.detector_seconds

    def __iter__(self) -> Iterator[Step[A, E]]:
        try:
            for frame in self.frames:
                step = self.pipe.push(frame)
                if self.progress is not None:
                    self.progress(self.pipe.frames, self.total)
                yield step
        except BaseException as err:  # an error, Ctrl-C, or the caller stopping early
            self.pipe.close(err)
            raise
        self.pipe.close()

    def close(self) -> None:
        """Close every sink now (each one, even when closing another fails)."""
        self.pipe.close()


def stream(
    frames: Iterable[Frame],
    detector: Detector[A, E],
    *,
    event_sinks: Sequence[EventSink[E]] = (),
    frame_sinks: Sequence[FrameSink[A]] = (),
    total: int | None = None,
    progress: ProgressCallback | None = None,
    on_event: Callable[[E], None] | None = None,
) -> Stream[A, E]:
    """Stream ``frames`` through ``detector`` into the sinks; iterate for each step.

    Parameters
    ----------
    frames : iterable of Frame
        A :class:`~gripsight.sources.base.Source` or any iterable of frames, in order.
    detector : Detector
        Its ``analyse`` is called once per frame.
    event_sinks : sequence of EventSink
        Each gets every event.
    frame_sinks : sequence of FrameSink
        Each gets every frame with its analysis.
    total : int or None
        The number of frames when known, passed on to ``progress``.
    progress : callable or None
        ``progress(frames_done, total)`` after every frame.
    on_event : callable or None
        Called with every event, in order.

    Returns
    -------
    Stream
        Iterate it for one :class:`Step` per frame; ``detector_seconds`` adds up the
        time in the detector.

    Examples
    --------
    >>> from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene  # doctest: +SKIP
    >>> from gripsight.slip import SlipDetector  # doctest: +SKIP
    >>> for step in stream(SyntheticGraspSource(demo_scene()), SlipDetector()):  # doctest: +SKIP
    ...     print(step.event.frame, step.event.slip)
    """
    return Stream(
        frames,
        detector,
        event_sinks=event_sinks,
        frame_sinks=frame_sinks,
        total=total,
        progress=progress,
        on_event=on_event,
    )


def run(
    frames: Iterable[Frame],
    detector: Detector[A, E],
    *,
    event_sinks: Sequence[EventSink[E]] = (),
    frame_sinks: Sequence[FrameSink[A]] = (),
    total: int | None = None,
    progress: ProgressCallback | None = None,
    on_event: Callable[[E], None] | None = None,
    on_step: Callable[[Step[A, E]], None] | None = None,
) -> StreamSummary:
    """Run :func:`stream` to the end of ``frames`` and count what it saw.

    ``on_step`` is called with every :class:`Step` (for tallies of a detector's own, such
    as slip frames or state changes); the other parameters are those of :func:`stream`.

    Returns
    -------
    StreamSummary
    """
    tally = Tally()
    start = time.perf_counter()
    passing = stream(
        frames,
        detector,
        event_sinks=event_sinks,
        frame_sinks=frame_sinks,
        total=total,
        progress=progress,
        on_event=on_event,
    )
    for step in passing:
        tally.add(step.event)
        if on_step is not None:
            on_step(step)
    return tally.summary(
        detector_seconds=passing.detector_seconds, seconds=time.perf_counter() - start
    )
