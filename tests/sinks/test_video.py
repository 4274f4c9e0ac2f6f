"""VideoSink: H.264 files, read back with PyAV (FFmpeg) and OpenCV."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest

from gripsight.errors import InputError, UsageError
from gripsight.sinks.video import VideoSink


def _images(count: int, height: int, width: int) -> list[np.ndarray]:
    """Smooth colour ramps with a grey square that moves 2 px per frame."""
    ys, xs = np.mgrid[0:height, 0:width]
    ramp = np.stack((255 * xs / width, 255 * ys / height, np.full_like(xs, 128)), axis=-1)
    images = []
    for i in range(count):
        image = ramp.astype(np.uint8)
        image[4:12, 2 * i + 2 : 2 * i + 10] = 200
        images.append(image)
    return images


@pytest.mark.parametrize("name", ["out.mp4", "out.mkv", "out.mov", "out.avi"])
def test_written_video_is_h264_with_every_frame(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    images = _images(7, 64, 96)
    with VideoSink(path, fps=15.0) as sink:
        for image in images:
            sink.write(image)
        assert not path.exists()  # only once complete
    assert not (tmp_path / f"{name}.partial").exists()
    with av.open(str(path)) as video:
        stream = video.streams.video[0]
        assert stream.codec_context.name == "h264"
        assert float(stream.average_rate) == pytest.approx(15.0)
        decoded = [f.to_ndarray(format="rgb24") for f in video.decode(stream)]
    assert len(decoded) == len(images) == sink.frames
    # Lossy, but the picture is the one written.
    error = np.abs(decoded[3].astype(int) - images[3].astype(int)).mean()
    assert error < 4.0


def test_odd_sizes_are_padded_to_even(tmp_path: Path) -> None:
    path = tmp_path / "odd.mp4"
    with VideoSink(path, fps=30.0) as sink:
        for image in _images(3, 31, 45):
            sink.write(image)
    with av.open(str(path)) as video:
        stream = video.streams.video[0]
        assert (stream.width, stream.height) == (46, 32)
        assert sum(1 for _ in video.decode(stream)) == 3


def test_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"ending in \.mp4, .*got \.gif"):
        VideoSink(tmp_path / "x.gif", fps=30.0)
    with pytest.raises(InputError, match="fps: expected a positive number"):
        VideoSink(tmp_path / "x.mp4", fps=0.0)
    with pytest.raises(UsageError, match="is a folder"):
        VideoSink(tmp_path, fps=30.0)
    sink = VideoSink(tmp_path / "x.mp4", fps=30.0)
    sink.write(_images(1, 16, 16)[0])
    with pytest.raises(InputError, match="like the first"):
        sink.write(_images(1, 16, 18)[0])
    sink.close()
    with pytest.raises(InputError, match="closed"):
        sink.write(_images(1, 16, 16)[0])


def test_no_frames_no_file(tmp_path: Path) -> None:
    VideoSink(tmp_path / "x.mp4", fps=30.0).close()
    assert list(tmp_path.iterdir()) == []
