"""Annotated video output (MP4)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.errors import InputError, SourceError
from gripsight.sinks.base import Sink

__all__ = ["VideoSink"]


class VideoSink(Sink):
    """Writes RGB images to a video file; the size is fixed by the first image.

    ``.mp4`` files use the MPEG-4 Part 2 codec (``mp4v``), which OpenCV's wheels can
    always write; ``.avi`` uses MJPG.
    """

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path = Path(path)
        self.fps = fps
        self._writer: cv2.VideoWriter | None = None
        self._size: tuple[int, int] | None = None
        self.frames = 0

    def write(self, image: NDArray[np.uint8]) -> None:
        """Append one ``(H, W, 3)`` uint8 RGB image."""
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise InputError(
                f"image: expected (H, W, 3) uint8 RGB, got {image.shape} {image.dtype}"
            )
        size = (int(image.shape[1]), int(image.shape[0]))
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            codec = "MJPG" if self.path.suffix.lower() == ".avi" else "mp4v"
            writer = cv2.VideoWriter(
                str(self.path), cv2.VideoWriter.fourcc(*codec), self.fps, size
            )
            if not writer.isOpened():
                raise SourceError(f"{self.path}: cannot open for writing a {codec} video")
            self._writer, self._size = writer, size
        elif size != self._size:
            raise InputError(f"image: expected size {self._size} like the first, got {size}")
        self._writer.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        """Finish the file."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None

