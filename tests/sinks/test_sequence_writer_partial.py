"""SequenceWriter: a sequence appears under its name only when complete; stamps; fps."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gripsight.errors import SourceError
from gripsight.frames import Frame
from gripsight.sinks.sequence import SequenceWriter, round_fps
from gripsight.sources import SequenceSource

FPS = 30.000000300000004  # 1 / a median stamp difference of 33 333 333 ns


def frames(count: int, *, seed: int = 4) -> list[Frame]:
    rng = np.random.default_rng(seed)
    return [
        Frame(rng.integers(0, 256, (6, 8, 3), dtype=np.uint8), None, i / 30.0, i)
        for i in range(count)
    ]


def test_folder_appears_only_when_complete(tmp_path: Path) -> None:
    target = tmp_path / "seq"
    with SequenceWriter(target, fps=FPS) as writer:
        for frame in frames(3):
            writer.write(frame)
            assert not target.exists()  # written beside it meanwhile
        partial = writer.partial_path
        assert partial.parent == tmp_path and partial.name.startswith("seq.partial-")
    assert not partial.exists()
    assert SequenceSource(target).info.frames == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seq"]


def test_failure_mid_way_keeps_frames_aside_and_says_where(tmp_path: Path) -> None:
    target = tmp_path / "seq"
    with pytest.raises(SourceError) as caught:
        with SequenceWriter(target, fps=FPS) as writer:
            for frame in frames(2):
                writer.write(frame)
            raise SourceError("bag.mcap: message 2: cannot decode")
    partial = writer.partial_path
    assert str(caught.value) == (
        f"bag.mcap: message 2: cannot decode; the 2 frame(s) written before it are in "
        f"{partial}, unfinished (no sequence.json); {target} was not written"
    )
    assert not target.exists()
    assert sorted(p.name for p in (partial / "rgb").iterdir()) == ["000000.png", "000001.png"]
    assert not (partial / "sequence.json").exists()


def test_failure_keeps_the_sequence_it_would_overwrite(tmp_path: Path) -> None:
    target = tmp_path / "seq"
    with SequenceWriter(target, fps=30.0) as writer:
        for frame in frames(4):
            writer.write(frame)
    (target / "trajectory.csv").write_text("stamp_s\n")  # not the writer's: kept
    with pytest.raises(SourceError, match="1 frame"):
        with SequenceWriter(target, fps=30.0, overwrite=True) as writer:
            writer.write(frames(1, seed=9)[0])
            raise SourceError("video.mp4: truncated")
    assert SequenceSource(target).info.frames == 4
    with SequenceWriter(target, fps=30.0, overwrite=True) as writer:
        writer.write(frames(1, seed=9)[0])
    assert SequenceSource(target).info.frames == 1
    assert not (target / "rgb" / "000001.png").exists()
    assert (target / "trajectory.csv").read_text() == "stamp_s\n"


def test_other_exceptions_and_empty_failures_leave_nothing(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError):
        with SequenceWriter(tmp_path / "a", fps=30.0) as writer:
            writer.write(frames(1)[0])
            raise RuntimeError("interrupted")
    with pytest.raises(SourceError, match="^nothing read$"):
        with SequenceWriter(tmp_path / "b", fps=30.0):
            raise SourceError("nothing read")
    assert list(tmp_path.iterdir()) == []


def test_stamps_file_keeps_absolute_time(tmp_path: Path) -> None:
    origin = 1_700_000_000_123_456_789
    with SequenceWriter(tmp_path / "seq", fps=FPS, stamp_origin_ns=origin) as writer:
        for frame in frames(3):
            writer.write(frame)
    lines = (tmp_path / "seq" / "stamps.csv").read_text().splitlines()
    assert lines[0] == "frame,stamp_s,stamp_ns"
    assert [int(line.split(",")[2]) for line in lines[1:]] == [
        origin, origin + 33_333_333, origin + 66_666_667
    ]
    without = tmp_path / "plain"
    with SequenceWriter(without, fps=30.0) as writer:
        writer.write(frames(1)[0])
    assert not (without / "stamps.csv").exists()


def test_fps_is_written_rounded(tmp_path: Path) -> None:
    with SequenceWriter(tmp_path / "seq", fps=FPS) as writer:
        writer.write(frames(1)[0])
    assert json.loads((tmp_path / "seq" / "sequence.json").read_text())["fps"] == 30.0
    assert round_fps(29.9994) == 30.0  # 1 us off in each 33 ms period
    assert round_fps(30000 / 1001) == 29.97 and round_fps(29.94) == 29.94
    assert round_fps(17.123456789) == 17.1235
