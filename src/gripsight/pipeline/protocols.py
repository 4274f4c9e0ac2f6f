"""The contracts of the streaming seam: events, analyses, detectors and sinks."""

from __future__ import annotations

from typing import Any, Protocol, TypeVar, runtime_checkable

from gripsight.frames import Frame

__all__ = ["Event", "Analysis", "Detector", "EventSink", "FrameSink"]


@runtime_checkable
class Event(Protocol):
    """One detector verdict on one frame (:class:`~gripsight.events.SlipEvent`, ...)."""

    @property
    def frame(self) -> int:
        """Frame index in its source."""
        ...

    @property
    def stamp_s(self) -> float:
        """Frame time in seconds."""
        ...

    @property
    def valid(self) -> bool:
        """False when the frame could not be judged."""
        ...

    @property
    def reason(self) -> str | None:
        """Why the frame could not be judged (None when it was)."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """The event as a JSON-ready dict."""
        ...


E_co = TypeVar("E_co", bound=Event, covariant=True)
E_contra = TypeVar("E_contra", bound=Event, contravariant=True)
A_co = TypeVar("A_co", covariant=True)
A_contra = TypeVar("A_contra", contravariant=True)


class Analysis(Protocol[E_co]):
    """What a detector saw on one frame, with the event it made of it."""

    @property
    def event(self) -> E_co:
        """The event of this frame."""
        ...


AnalysisT_co = TypeVar("AnalysisT_co", bound=Analysis[Any], covariant=True)


@runtime_checkable
class Detector(Protocol[AnalysisT_co, E_co]):
    """A streaming component: one analysis and one event per frame, in order.

    ``update(frame)`` is ``analyse(frame).event``; ``reset()`` forgets every frame seen.
    Neither raises on data: a frame that cannot be judged gives ``valid=False``.
    """

    def analyse(self, frame: Frame) -> AnalysisT_co:
        """The analysis of ``frame`` (the event and what the detector saw)."""
        ...

    def update(self, frame: Frame) -> E_co:
        """The event of ``frame``."""
        ...

    def reset(self) -> None:
        """Forget the frames seen so far."""
        ...


@runtime_checkable
class EventSink(Protocol[E_contra]):
    """Where events go: a file of JSON lines, a CSV table, a topic.

    A sink may also have ``abort() -> str | None``: the loop calls it instead of
    ``close()`` when the run stops early (an error, Ctrl-C), and adds the line it returns
    (where the incomplete output is, how far it got) to the exception's notes.
    """

    def write(self, event: E_contra) -> None:
        """Take one event."""
        ...

    def close(self) -> None:
        """Finish: flush and release what the sink holds."""
        ...


@runtime_checkable
class FrameSink(Protocol[A_contra]):
    """Where frames go with what the detector saw on them: a video, a Rerun recording.

    ``abort()``, where a sink has it, is called as for an :class:`EventSink`.
    """

    def write_frame(self, frame: Frame, analysis: A_contra) -> None:
        """Take one frame and its analysis."""
        ...

    def close(self) -> None:
        """Finish: flush and release what the sink holds."""
        ...
