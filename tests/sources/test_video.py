from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from gripsight.errors import InputError, SourceError
from gripsight.sources.video import VideoSource


def smooth_colours(count: int, height: int = 48, width: int = 64) -> list[np.ndarray]:
    y, x = np.mgrid[0:height, 0:width]
    return [
        np.stack(
            [(x * 3 + i * 4) % 256, (y * 4 + i * 2) % 256, np.full_like(x, 40 + i * 5)],
            axis=-1,
        ).astype(np.uint8)
        for i in range(count)
    ]


def write_video(
    path: Path, colours: list[np.ndarray], *, fourcc: str = "mp4v", fps: float = 30.0
) -> None:
    height, width = colours[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*fourcc), fps, (width, height))
    assert writer.isOpened()
    for colour in colours:
        writer.write(np.ascontiguousarray(colour[:, :, ::-1]))
    writer.release()


def test_reads_all_frames_as_rgb(tmp_path: Path) -> None:
    path = tmp_path / "clip.mp4"
    colours = smooth_colours(30)
    write_video(path, colours, fps=25.0)
    source = VideoSource(path)
    assert source.info.fps == pytest.approx(25.0)
    assert source.info.frames == 30
    assert (source.info.width, source.info.height) == (64, 48)
    assert not source.info.has_depth
    frames = list(source)
    assert len(frames) == 30
    for index, (colour, frame) in enumerate(zip(colours, frames, strict=True)):
        assert frame.index == index
        assert frame.depth is None
        assert frame.stamp_s == pytest.approx(index / 25.0)
        error = np.abs(frame.colour.astype(np.int16) - colour.astype(np.int16))
        assert error.mean() < 12.0
    # RGB order: the third channel is the near-constant one written as blue.
    assert abs(float(frames[0].colour[..., 2].mean()) - 40.0) < 8.0


def test_fps_override_and_restart(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    write_video(path, smooth_colours(5), fourcc="MJPG")
    source = VideoSource(path, fps=10.0)
    assert source.info.fps == 10.0
    first = [frame.stamp_s for frame in source]
    second = [frame.stamp_s for frame in source]
    assert first == second == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    with pytest.raises(InputError, match="fps"):
        VideoSource(path, fps=0.0)


def test_missing_and_unopenable_files(tmp_path: Path) -> None:
    missing = tmp_path / "none.mp4"
    with pytest.raises(SourceError, match=re.escape(str(missing)) + ": no such file"):
        VideoSource(missing)
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(np.random.default_rng(21).bytes(4096))
    with pytest.raises(SourceError, match=re.escape(str(garbage)) + ": cannot open"):
        VideoSource(garbage)


def test_truncated_mp4(tmp_path: Path) -> None:
    path = tmp_path / "cut.mp4"
    write_video(path, smooth_colours(30))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(SourceError, match=re.escape(str(path))):
        list(VideoSource(path))


def test_truncated_avi_fails_where_it_ends(tmp_path: Path) -> None:
    path = tmp_path / "cut.avi"
    rng = np.random.default_rng(4)
    colours = [rng.integers(0, 256, size=(48, 64, 3), dtype=np.uint8) for _ in range(30)]
    write_video(path, colours, fourcc="MJPG")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    source = VideoSource(path)
    assert source.info.frames == 30  # the container still promises 30
    read = 0
    with pytest.raises(SourceError, match=re.escape(str(path)) + r": video ends after \d+ frames"):
        for _ in source:
            read += 1
    assert 0 < read < 29
