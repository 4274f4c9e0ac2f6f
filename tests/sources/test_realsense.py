from __future__ import annotations

import re
import sqlite3
from itertools import islice
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from tests.optional import require

rs = require("pyrealsense2")

from gripsight.errors import InputError, SourceError  # noqa: E402
from gripsight.frames import Frame, Intrinsics  # noqa: E402
from gripsight.sources import open_source  # noqa: E402
from gripsight.sources.realsense import (  # noqa: E402
    REPORT_KEYS,
    RealSenseSource,
    _Colour,
    _Depth,
    _Pairer,
    depth_from_z16,
    rgb_from_colour,
)

from .realsense_recordings import COLOUR_LAYOUTS, write_recording  # noqa: E402


def metres(raw: NDArray[np.uint16], depth_scale: float) -> NDArray[np.float32]:
    depth = raw.astype(np.float32) * np.float32(depth_scale)
    depth[raw == 0] = np.nan
    return depth


def problems(report: dict[str, int]) -> dict[str, int]:
    return {key: value for key, value in report.items() if key != "frames" and value}


@pytest.mark.parametrize("compress", [False, True], ids=["raw", "compressed"])
def test_every_frame_reads_back_as_written(tmp_path: Path, compress: bool) -> None:
    recording = write_recording(tmp_path / "grasp.db3", frames=12, compress=compress)
    source = RealSenseSource(recording.path)
    info = source.info
    assert info.frames == 12
    assert info.fps == 30.0
    assert (info.width, info.height) == (32, 24)
    assert info.has_depth
    assert info.depth_scale == pytest.approx(0.001, rel=1e-6)
    assert info.intrinsics == recording.intrinsics
    assert info.extra["colour_format"] == "rgb8"
    assert info.extra["recording_format"] == "rosbag2 (.db3)"

    frames = list(source)
    assert len(frames) == 12
    for i, frame in enumerate(frames):
        assert frame.index == i
        np.testing.assert_array_equal(frame.colour, recording.colours[i])
        raw = recording.depths_raw[i]
        assert raw is not None and frame.depth is not None
        assert frame.depth.dtype == np.float32
        # Aligned to colour through the same intrinsics: exactly what was written.
        np.testing.assert_allclose(frame.depth, metres(raw, 0.001), rtol=1e-6)
        assert np.isnan(frame.depth[2:6, 3:9]).all()
    stamps = [frame.stamp_s for frame in frames]
    assert stamps[0] == 0.0
    assert np.all(np.diff(stamps) > 0)
    assert stamps == pytest.approx([ms / 1000 for ms in recording.stamps_ms])
    assert source.report == {key: 12 if key == "frames" else 0 for key in REPORT_KEYS}


def test_intrinsics_and_depth_scale_come_from_the_file(tmp_path: Path) -> None:
    intrinsics = Intrinsics(width=64, height=48, fx=60.0, fy=61.0, cx=31.5, cy=23.25)
    recording = write_recording(
        tmp_path / "l515.db3", frames=4, intrinsics=intrinsics, depth_scale=0.00025, fps=15
    )
    source = RealSenseSource(recording.path)
    assert source.info.intrinsics == intrinsics
    assert source.info.extra["depth_intrinsics"] == intrinsics
    assert source.info.depth_scale == pytest.approx(0.00025, rel=1e-6)
    assert source.info.fps == 15.0
    frames = list(source)
    assert len(frames) == 4
    for frame, raw in zip(frames, recording.depths_raw, strict=True):
        assert raw is not None and frame.depth is not None
        assert frame.depth.shape == (48, 64)
        np.testing.assert_allclose(frame.depth, metres(raw, 0.00025), rtol=1e-6)
    assert frames[1].stamp_s == pytest.approx(1 / 15)


@pytest.mark.parametrize("colour_format", list(COLOUR_LAYOUTS))
def test_colour_formats_become_rgb(tmp_path: Path, colour_format: str) -> None:
    recording = write_recording(tmp_path / "c.db3", frames=3, colour_format=colour_format)
    source = RealSenseSource(recording.path)
    assert source.info.extra["colour_format"] == colour_format
    frames = list(source)
    assert len(frames) == 3
    for frame, colour in zip(frames, recording.colours, strict=True):
        np.testing.assert_array_equal(frame.colour, colour)


def test_a_longer_recording_loses_no_frame(tmp_path: Path) -> None:
    intrinsics = Intrinsics(width=160, height=120, fx=150.0, fy=150.0, cx=80.0, cy=60.0)
    recording = write_recording(tmp_path / "long.db3", frames=150, intrinsics=intrinsics)
    source = RealSenseSource(recording.path)
    colour_means = [float(frame.colour.mean()) for frame in source]
    expected = [float(colour.mean()) for colour in recording.colours]
    assert colour_means == pytest.approx(expected)
    assert problems(source.report) == {}


def test_iterating_again_starts_from_the_beginning(tmp_path: Path) -> None:
    recording = write_recording(tmp_path / "again.db3", frames=6)
    source = RealSenseSource(recording.path)
    first_three = list(islice(source, 3))  # stopping early stops playback
    assert source.report["frames"] == 3
    full = list(source)
    again = list(source)
    assert len(full) == len(again) == 6
    assert [f.stamp_s for f in full] == [f.stamp_s for f in again]
    for a, b, c in zip(first_three, full, again, strict=False):
        np.testing.assert_array_equal(a.colour, b.colour)
        np.testing.assert_array_equal(b.colour, c.colour)
    assert source.report["frames"] == 6


def test_dropped_frame_and_duplicate_stamp_are_counted(tmp_path: Path) -> None:
    # Frame number 3 never came; frames 4 and 5 (numbers 5 and 6) share a stamp.
    numbers = [0, 1, 2, 4, 5, 6, 7, 8]
    stamps_ms = [0.0, 33.0, 66.0, 100.0, 133.0, 133.0, 200.0, 233.0]
    recording = write_recording(
        tmp_path / "gap.db3", frames=8, frame_numbers=numbers, stamps_ms=stamps_ms
    )
    source = RealSenseSource(recording.path)
    seen: list[dict[str, int]] = []
    frames: list[Frame] = []
    for frame in source:
        frames.append(frame)
        seen.append(dict(source.report))
    assert len(frames) == 8  # every frame, the one with the repeated stamp too
    for frame, colour in zip(frames, recording.colours, strict=True):
        np.testing.assert_array_equal(frame.colour, colour)
    assert all(frame.depth is not None for frame in frames)
    assert problems(source.report) == {
        "dropped_frames": 1,
        "duplicate_stamps": 1,
        "dropped_depth_frames": 1,
    }
    # Updated while iterating: each count rises at the frame that shows the problem.
    assert [r["frames"] for r in seen] == list(range(1, 9))
    assert [r["dropped_frames"] for r in seen] == [0, 0, 0, 1, 1, 1, 1, 1]
    assert [r["duplicate_stamps"] for r in seen] == [0, 0, 0, 0, 0, 1, 1, 1]
    assert frames[5].stamp_s == frames[4].stamp_s


def test_unordered_stamps_and_frame_numbers_are_counted(tmp_path: Path) -> None:
    numbers = [0, 1, 2, 2, 3, 4]
    stamps_ms = [0.0, 33.0, 66.0, 50.0, 133.0, 166.0]
    recording = write_recording(
        tmp_path / "back.db3", frames=6, frame_numbers=numbers, stamps_ms=stamps_ms
    )
    source = RealSenseSource(recording.path)
    frames = list(source)
    assert len(frames) == 6
    assert frames[3].stamp_s == pytest.approx(0.050)
    assert problems(source.report) == {"unordered_stamps": 1, "unordered_frame_numbers": 1}


def test_frames_missing_depth_are_counted(tmp_path: Path) -> None:
    recording = write_recording(tmp_path / "holes.db3", frames=7, missing_depth={2, 5})
    source = RealSenseSource(recording.path)
    frames = list(source)
    assert len(frames) == 7
    assert [frame.depth is None for frame in frames] == [i in {2, 5} for i in range(7)]
    for frame, raw in zip(frames, recording.depths_raw, strict=True):
        if raw is not None:
            assert frame.depth is not None
            np.testing.assert_allclose(frame.depth, metres(raw, 0.001), rtol=1e-6)
    assert problems(source.report) == {"colour_without_depth": 2, "dropped_depth_frames": 2}


def test_colour_only_recording_has_no_depth(tmp_path: Path) -> None:
    recording = write_recording(tmp_path / "colour.db3", frames=4, depth=False)
    source = RealSenseSource(recording.path)
    assert not source.info.has_depth
    assert source.info.depth_scale is None
    frames = list(source)
    assert len(frames) == 4
    assert all(frame.depth is None for frame in frames)
    assert problems(source.report) == {}


def test_depth_only_recording_is_refused(tmp_path: Path) -> None:
    recording = write_recording(tmp_path / "depth.db3", frames=3, colour=False)
    with pytest.raises(SourceError, match="expected a colour stream, got only depth"):
        RealSenseSource(recording.path)


def test_unaligned_depth_as_recorded(tmp_path: Path) -> None:
    recording = write_recording(tmp_path / "raw.db3", frames=3)
    frames = list(RealSenseSource(recording.path, align_to_colour=False))
    for frame, raw in zip(frames, recording.depths_raw, strict=True):
        assert raw is not None and frame.depth is not None
        np.testing.assert_array_equal(frame.depth, metres(raw, 0.001))


def test_truncated_recording_is_one_line_naming_the_file(tmp_path: Path) -> None:
    recording = write_recording(tmp_path / "whole.db3", frames=8)
    data = recording.path.read_bytes()
    cut = tmp_path / "cut.db3"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(SourceError, match=re.escape(str(cut)) + ": cannot read") as caught:
        RealSenseSource(cut)
    assert "\n" not in str(caught.value)


def test_a_cut_message_ends_playback_with_source_error(tmp_path: Path) -> None:
    # pyrealsense2's playback stops quietly at a message it cannot parse; the colour
    # messages counted in the file tell that frames are missing.
    recording = write_recording(tmp_path / "bad.db3", frames=6)
    with sqlite3.connect(recording.path) as connection:
        (message_id, data) = connection.execute(
            "SELECT messages.id, messages.data FROM messages JOIN topics "
            "ON messages.topic_id = topics.id WHERE topics.name GLOB '*Color_0/image/data*' "
            "ORDER BY messages.timestamp LIMIT 1 OFFSET 3"
        ).fetchone()
        connection.execute("UPDATE messages SET data = ? WHERE id = ?", (data[:20], message_id))
    connection.close()
    source = RealSenseSource(recording.path)
    assert source.info.frames == 6
    frames: list[Frame] = []
    with pytest.raises(SourceError, match=r"bad\.db3: playback ended after 3 colour frames"):
        frames.extend(source)
    assert len(frames) == 3


@pytest.mark.parametrize("name", ["garbage.db3", "garbage.bag"])
def test_not_a_recording(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    path.write_bytes(np.random.default_rng(5).bytes(4096))
    with pytest.raises(SourceError, match=re.escape(str(path)) + ": cannot read") as caught:
        RealSenseSource(path)
    assert "\n" not in str(caught.value)


def test_missing_file_and_wrong_kind(tmp_path: Path) -> None:
    missing = tmp_path / "none.db3"
    with pytest.raises(SourceError, match=re.escape(str(missing)) + ": no such file"):
        RealSenseSource(missing)
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"not a recording")
    with pytest.raises(SourceError, match="not a RealSense recording"):
        RealSenseSource(video)


def test_bad_arguments(tmp_path: Path) -> None:
    recording = write_recording(tmp_path / "a.db3", frames=2)
    with pytest.raises(InputError, match="fps"):
        RealSenseSource(recording.path, fps=0.0)
    with pytest.raises(InputError, match="serial"):
        RealSenseSource(recording.path, serial="123")
    assert RealSenseSource(recording.path, fps=25.0).info.fps == 25.0


def test_open_source_picks_the_realsense_reader(tmp_path: Path) -> None:
    recording = write_recording(tmp_path / "picked.db3", frames=2)
    assert isinstance(open_source(recording.path), RealSenseSource)


def test_live_camera_missing() -> None:
    if len(rs.context().query_devices()) > 0:
        pytest.skip("a RealSense camera is connected")
    with pytest.raises(SourceError, match="no RealSense camera found"):
        RealSenseSource()
    with pytest.raises(SourceError, match="no RealSense camera"):
        RealSenseSource(serial="123456")


def test_depth_from_z16() -> None:
    raw = np.array([[0, 1000], [65535, 1]], dtype=np.uint16)
    depth = depth_from_z16(raw, depth_scale=0.001)
    assert depth.dtype == np.float32
    assert np.isnan(depth[0, 0])
    np.testing.assert_allclose(depth[0, 1:], [1.0], rtol=1e-6)
    np.testing.assert_allclose(depth[1], [65.535, 0.001], rtol=1e-6)


def test_rgb_from_colour() -> None:
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    np.testing.assert_array_equal(rgb_from_colour(rgb, colour_format="rgb8"), rgb)
    np.testing.assert_array_equal(rgb_from_colour(rgb[:, :, ::-1], colour_format="bgr8"), rgb)
    bgra = np.concatenate([rgb[:, :, ::-1], np.full((2, 3, 1), 255, np.uint8)], axis=-1)
    np.testing.assert_array_equal(rgb_from_colour(bgra, colour_format="bgra8"), rgb)
    with pytest.raises(InputError, match="colour_format"):
        rgb_from_colour(rgb, colour_format="yuyv")
    with pytest.raises(InputError, match="expected shape"):
        rgb_from_colour(rgb, colour_format="rgba8")


def pairs_of(
    events: list[tuple[str, int, float]], *, has_depth: bool = True, max_waiting: int = 8
) -> tuple[list[tuple[int, int | None]], dict[str, int]]:
    """Feed ``(stream, number, stamp_ms)`` events to the pairer: (colour, depth) numbers."""
    report = dict.fromkeys(REPORT_KEYS, 0)
    pairer = _Pairer(
        report, has_depth=has_depth, tolerance_ms=1000 / 30 / 2, max_waiting=max_waiting
    )
    blank = np.zeros((1, 1, 3), np.uint8)
    ready = []
    for stream, number, stamp_ms in events:
        if stream == "c":
            ready += pairer.add_colour(_Colour(number, stamp_ms, blank))
        else:
            depth = np.full((1, 1), number, np.float32)
            ready += pairer.add_depth(_Depth(number, stamp_ms, depth))
    ready += pairer.finish()
    pairs = [(c.number, None if d is None else int(d[0, 0])) for c, d in ready]
    return pairs, problems(report)


def test_pairing_whichever_stream_runs_ahead() -> None:
    frames = range(8)
    depth_first = [("d", i, i * 33.0) for i in frames] + [("c", i, i * 33.0) for i in frames]
    colour_first = [("c", i, i * 33.0) for i in frames] + [("d", i, i * 33.0) for i in frames]
    interleaved = [(s, i, i * 33.0) for i in frames for s in ("c", "d")]
    for events in (depth_first, colour_first, interleaved):
        assert pairs_of(events) == ([(i, i) for i in frames], {})
    # Beyond max_waiting frames ahead, the oldest is let go.
    pairs, report = pairs_of(depth_first, max_waiting=6)
    assert pairs == [(0, None), (1, None)] + [(i, i) for i in range(2, 8)]
    assert report == {"colour_without_depth": 2, "depth_without_colour": 2}


def test_pairing_gaps_and_duplicates() -> None:
    # Colour 2 lost (its depth pairs with nothing); depth 4 lost; 5 and 6 share a stamp.
    events = [
        ("d", 0, 0.0), ("c", 0, 0.0), ("d", 1, 33.0), ("c", 1, 33.0), ("d", 2, 66.0),
        ("d", 3, 100.0), ("c", 3, 100.0), ("c", 4, 133.0), ("d", 5, 166.0),
        ("c", 5, 166.0), ("d", 6, 166.0), ("c", 6, 166.0),
    ]  # fmt: skip
    pairs, report = pairs_of(events)
    assert pairs == [(0, 0), (1, 1), (3, 3), (4, None), (5, 5), (6, 6)]
    assert report == {
        "dropped_frames": 1,
        "duplicate_stamps": 1,
        "colour_without_depth": 1,
        "dropped_depth_frames": 1,
        "depth_without_colour": 1,
    }


def test_pairing_lets_go_when_depth_stops() -> None:
    events = [("c", i, i * 33.0) for i in range(8)]  # depth never comes
    pairs, report = pairs_of(events, max_waiting=4)
    assert pairs == [(i, None) for i in range(8)]
    assert report == {"colour_without_depth": 8}
    assert pairs_of(events, has_depth=False) == ([(i, None) for i in range(8)], {})


def test_info_and_convert_commands_on_a_recording(tmp_path: Path) -> None:
    import subprocess
    import sys

    from gripsight.sources import SequenceSource

    recording = write_recording(tmp_path / "rec.db3", frames=8, compress=True)

    def gripsight(*args: object) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "gripsight", *map(str, args)],
            capture_output=True,
            text=True,
            timeout=300,
        )

    info = gripsight("info", recording.path, "--count")
    assert info.returncode == 0, info.stderr
    values = dict(
        re.split(r"\s{2,}", line.strip(), maxsplit=1) for line in info.stdout.splitlines()
    )
    assert values["kind"] == "RealSenseSource" and values["frames read"] == "8"
    assert values["with depth"] == "8" and values["dropped frames"] == "0"
    converted = gripsight("convert", recording.path, tmp_path / "seq", "--quiet")
    assert converted.returncode == 0, converted.stderr
    original = list(RealSenseSource(recording.path))
    back = list(SequenceSource(tmp_path / "seq"))
    assert len(back) == len(original) == 8
    for a, b in zip(original, back, strict=True):
        assert np.array_equal(a.colour, b.colour)
        assert a.depth is not None and b.depth is not None
        assert np.allclose(a.depth, b.depth, equal_nan=True, atol=5e-4)
    seq_info = SequenceSource(tmp_path / "seq").info
    assert seq_info.intrinsics is not None and seq_info.intrinsics.fx == pytest.approx(
        RealSenseSource(recording.path).info.intrinsics.fx
    )  # type: ignore[union-attr]
    topics = gripsight("info", recording.path, "--rgb-topic", "/x")
    assert topics.returncode == 1 and "apply to ROS bags" in topics.stderr


def test_live_camera_option_without_a_camera() -> None:
    import subprocess
    import sys

    if len(rs.context().query_devices()) > 0:
        pytest.skip("a RealSense camera is connected")
    result = subprocess.run([sys.executable, "-m", "gripsight", "watch", "--realsense"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    assert "no RealSense camera" in result.stderr and len(result.stderr.splitlines()) == 1
