"""Annotated video output: H.264 in MP4 (or MOV, MKV, AVI), written with PyAV."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gripsight.errors import InputError, SourceError
from gripsight.sinks.base import FileSink, PartialFile, check_output_path

__all__ = ["VideoSink", "VIDEO_CONTAINERS"]

#: File name endings the sink writes, and the FFmpeg container of each.
VIDEO_CONTAINERS: dict[str, str] = {
    ".mp4": "mp4",
    ".m4v": "mp4",
    ".mov": "mov",
    ".mkv": "matroska",
    ".avi": "avi",
}
#: x264's constant rate factor: 0 lossless .. 51 worst; 23 is x264's own default.
_CRF = 23


class VideoSink(FileSink):
    """Writes RGB images to an H.264 video; the size is fixed by the first image.

    H.264 (``yuv420p``, what browsers and players read) through PyAV's FFmpeg with
    libx264; the container follows the file name (``.mp4``, ``.m4v``, ``.mov``, ``.mkv``,
    ``.avi``). Odd widths and heights are padded by one black pixel (H.264 in 4:2:0
    needs even sizes). The file is written as ``OUT.partial`` and moved to ``OUT`` on
    :meth:`close` (see :mod:`gripsight.sinks.base`).

    Parameters
    ----------
    path : path
        The video file; its folder must exist.
    fps : float
        Frames per second.

    Raises
    ------
    InputError
        ``fps`` is not positive, or the file name has another ending.
    UsageError
        ``path`` is a folder or its folder does not exist.
    """

    def __init__(self, path: str | Path, fps: float) -> None:
        target = check_output_path(path)
        container = VIDEO_CONTAINERS.get(target.suffix.lower())
        if container is None:
            raise InputError(
                f"{target}: expected a video file name ending in "
                f"{', '.join(VIDEO_CONTAINERS)}, got {target.suffix or 'no ending'}"
            )
        if not fps > 0:
            raise InputError(f"fps: expected a positive number, got {fps}")
        self._file = PartialFile(target)
        self.path = self._file.target
        self.fps = float(fps)
        self._container_name = container
        self._output: Any = None
        self._stream: Any = None
        self._size: tuple[int, int] | None = None
        self._closed = False
        #: Frames written so far.
        self.frames = 0

    def _error(self, err: Exception) -> SourceError:
        return SourceError(f"{self.path}: cannot write the video: {err}")

    def _open(self, size: tuple[int, int]) -> None:
        import av

        try:
            output = av.open(str(self._file.writing), "w", format=self._container_name)
        except OSError as err:
            raise self._error(err) from err
        try:
            rate = Fraction(self.fps).limit_denominator(1001)
            stream = output.add_stream("libx264", rate=rate)
            stream.width = size[0] + size[0] % 2
            stream.height = size[1] + size[1] % 2
            stream.pix_fmt = "yuv420p"
            stream.options = {"crf": str(_CRF)}
        except (av.FFmpegError, ValueError) as err:
            output.close()
            raise self._error(err) from err
        self._output, self._stream = output, stream

    def write(self, image: NDArray[np.uint8]) -> None:
        """Append one ``(H, W, 3)`` uint8 RGB image."""
        import av

        if self._closed:
            raise InputError(f"{self.path}: the video is closed")
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise InputError(
                f"image: expected (H, W, 3) uint8 RGB, got {image.shape} {image.dtype}"
            )
        size = (int(image.shape[1]), int(image.shape[0]))
        if self._size is None:
            self._open(size)
            self._size = size
        elif size != self._size:
            raise InputError(f"image: expected size {self._size} like the first, got {size}")
        pad_y, pad_x = image.shape[0] % 2, image.shape[1] % 2
        if pad_y or pad_x:
            image = np.pad(image, ((0, pad_y), (0, pad_x), (0, 0)))
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
        try:
            for packet in self._stream.encode(frame):
                self._output.mux(packet)
        except (av.FFmpegError, OSError) as err:
            raise self._error(err) from err
        self.frames += 1

    def _finish(self) -> bool:
        """Flush the encoder and close the file; False if closed already."""
        import av

        if self._closed:
            return False
        self._closed = True
        if self._output is None:
            return False
        try:
            for packet in self._stream.encode():
                self._output.mux(packet)
        except (av.FFmpegError, OSError) as err:
            raise self._error(err) from err
        finally:
            self._output.close()
        return True

    def _written(self) -> int:
        return self.frames
