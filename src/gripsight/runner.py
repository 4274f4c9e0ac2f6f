"""Stream a source through the slip detector into sinks, and summarise the run."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from gripsight.config import SlipParams
from gripsight.events import SlipEvent
from gripsight.sinks.events import CsvSink, JsonLinesSink
from gripsight.sinks.video import VideoSink
from gripsight.slip.detector import SlipDetector
from gripsight.sources.base import Source

__all__ = ["SlipSummary", "run_slip"]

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
