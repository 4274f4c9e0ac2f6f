"""The streaming seam: sources give frames, detectors turn them into events, sinks take them.

Every streaming component meets one small contract, so the loop that drives them is written
once, here, and the command line, :func:`gripsight.watch` and the ROS 2 node build on it:

- a :class:`Detector` has ``analyse(frame) -> Analysis`` (the event and what the detector
  saw), ``update(frame) -> Event`` and ``reset()``; it never raises on data, a frame it
  cannot judge gives an event with ``valid=False`` and a ``reason``;
- an :class:`EventSink` takes every event (``write``) and is closed once (``close``);
- a :class:`FrameSink` takes every frame with its analysis (annotated video, Rerun);
- :class:`Pipe` takes frames pushed one at a time (from callbacks); :func:`stream` runs
  a source through a detector into sinks, yielding each :class:`Step`, and :func:`run`
  runs it to the end, tallying a :class:`StreamSummary`.
"""

from gripsight.pipeline.protocols import Analysis, Detector, Event, EventSink, FrameSink
from gripsight.pipeline.stream import (
    Pipe,
    ProgressCallback,
    Step,
    StreamSummary,
    Tally,
    finish_sinks,
    run,
    stream,
)

__all__ = [
    "Analysis",
    "Detector",
    "Event",
    "EventSink",
    "FrameSink",
    "Pipe",
    "ProgressCallback",
    "Step",
    "StreamSummary",
    "Tally",
    "finish_sinks",
    "run",
    "stream",
]
