"""The streaming loop over real detectors and sinks."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from gripsight.events import SlipEvent
from gripsight.frames import Frame
from gripsight.grasp.monitor import GraspMonitor
from gripsight.pipeline import Detector, EventSink, FrameSink, run, stream
from gripsight.sinks.events import CsvSink, JsonLinesSink
from gripsight.slip.detector import SlipAnalysis, SlipDetector
from gripsight.tactile.tracker import TactileTracker
from tests.slip.conftest import build_scene


def frames(n: int = 6) -> list[Frame]:
    return list(build_scene(n, object_motion=lambda i: (0.0, 3.0 * i)))


class Recorder:
    """A frame sink that keeps what it was given (the frame index and the event)."""

    def __init__(self) -> None:
        self.seen: list[tuple[int, bool]] = []
        self.closed = 0

    def write_frame(self, frame: Frame, analysis: SlipAnalysis) -> None:
        self.seen.append((frame.index, analysis.event.slip))

    def close(self) -> None:
        self.closed += 1


def test_the_detectors_and_sinks_meet_the_protocols(tmp_path: Path) -> None:
    for detector in (SlipDetector(), GraspMonitor(), TactileTracker()):
        assert isinstance(detector, Detector)
    assert isinstance(JsonLinesSink(tmp_path / "e.jsonl"), EventSink)
    assert isinstance(Recorder(), FrameSink)


def test_every_event_reaches_every_sink_in_order(tmp_path: Path) -> None:
    recorder = Recorder()
    seen: list[SlipEvent] = []
    progress: list[tuple[int, int | None]] = []
    summary = run(
        frames(),
        SlipDetector(),
        event_sinks=[JsonLinesSink(tmp_path / "e.jsonl"), CsvSink(tmp_path / "e.csv",
                                                                   SlipEvent.FIELDS)],
        frame_sinks=[recorder],
        total=6,
        progress=lambda done, total: progress.append((done, total)),
        on_event=seen.append,
    )
    lines = [json.loads(line) for line in (tmp_path / "e.jsonl").read_text().splitlines()]
    assert [line["frame"] for line in lines] == list(range(6))
    assert [e.to_dict() for e in seen] == lines
    assert len((tmp_path / "e.csv").read_text().splitlines()) == 7
    assert recorder.seen == [(e.frame, e.slip) for e in seen] and recorder.closed == 1
    assert progress == [(i, 6) for i in range(1, 7)]
    assert summary.frames == 6
    assert summary.valid_frames == sum(e.valid for e in seen) == 5
    assert summary.invalid_reasons == {"first frame": 1}
    assert any(e.slip for e in seen)  # the object moves 3 px a frame
    assert summary.detector_seconds > 0 and summary.seconds >= summary.detector_seconds


def test_the_same_events_as_the_detector_alone() -> None:
    detector = SlipDetector()
    alone = [detector.update(f) for f in frames()]
    streamed = [step.event for step in stream(frames(), SlipDetector())]
    assert streamed == alone


def test_sinks_are_closed_when_the_caller_stops_early() -> None:
    recorder = Recorder()
    steps = iter(stream(frames(), SlipDetector(), frame_sinks=[recorder]))
    taken = [next(steps).event.frame for _ in range(3)]
    assert recorder.closed == 0
    steps.close()  # what a `break` out of a for loop does
    assert taken == [0, 1, 2] and [i for i, _ in recorder.seen] == [0, 1, 2]
    assert recorder.closed == 1


def test_sinks_are_closed_when_the_source_fails() -> None:
    recorder = Recorder()

    def broken() -> Iterator[Frame]:
        yield from frames(3)
        raise OSError("disk gone")

    with pytest.raises(OSError, match="disk gone"):
        run(broken(), SlipDetector(), frame_sinks=[recorder])
    assert len(recorder.seen) == 3 and recorder.closed == 1


def test_frames_pushed_one_at_a_time_give_the_streamed_events(tmp_path: Path) -> None:
    from gripsight.pipeline import Pipe

    pipe = Pipe(SlipDetector(), event_sinks=[JsonLinesSink(tmp_path / "e.jsonl")])
    pushed = [pipe.push(frame).event for frame in frames()]
    pipe.close()
    pipe.close()  # safe to repeat
    streamed = [step.event for step in stream(frames(), SlipDetector())]
    assert pushed == streamed and pipe.frames == 6
    assert len((tmp_path / "e.jsonl").read_text().splitlines()) == 6
