"""Frames from a plain video file (``.mp4``, ``.avi``, ``.mkv``, ...) through OpenCV."""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from gripsight.csvtable import check_regular_file
from gripsight.errors import InputError, SourceError
from gripsight.frames import ColourImage, Frame
from gripsight.sources.base import SourceInfo

__all__ = ["VIDEO_EXTENSIONS", "VideoSource", "iter_video_colour", "probe_video"]

#: File name endings read as video (lower case, with the dot).
VIDEO_EXTENSIONS: tuple[str, ...] = (".mp4", ".avi", ".mkv", ".mov", ".m4v", ".webm")

#: Container frame counts are approximate (estimated from duration for some codecs); a
#: video this many frames short of the count is not reported as truncated.
CONTAINER_COUNT_SLACK_FRAMES = 1


def _open_capture(path: Path) -> cv2.VideoCapture:
    check_regular_file(path, "file", error=SourceError)
    capture = cv2.VideoCapture(os.fspath(path))
    if not capture.isOpened():
        capture.release()
        raise SourceError(f"{path}: cannot open as a video (unknown format or corrupt file)")
    return capture


def probe_video(path: str | os.PathLike[str]) -> tuple[float, int | None, int, int]:
    """Read what a video container says about its stream, without decoding frames.

    Parameters
    ----------
    path : str or path-like
        The video file.

    Returns
    -------
    fps : float
        Frame rate from the container; NaN when it gives none.
    frames : int or None
        Frame count from the container (approximate for some codecs); None when unknown.
    width, height : int
        Frame size in pixels (0 when unknown).

    Raises
    ------
    SourceError
        When the file is missing or cannot be opened as a video.
    """
    video_path = Path(path)
    capture = _open_capture(video_path)
    try:
        fps = float(capture.get(cv2.CAP_PROP_FPS))
        count = float(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
    finally:
        capture.release()
    if not (math.isfinite(fps) and fps > 0):
        fps = math.nan
    frames = int(round(count)) if math.isfinite(count) and count > 0 else None
    return fps, frames, width, height


def iter_video_colour(
    path: str | os.PathLike[str],
    *,
    expected_frames: int | None,
    slack_frames: int = 0,
    max_frames: int | None = None,
) -> Iterator[ColourImage]:
    """Decode a video one frame at a time, as RGB images.

    Parameters
    ----------
    path : str or path-like
        The video file.
    expected_frames : int or None
        How many frames the video should hold. If fewer decode (more than
        ``slack_frames`` fewer), :class:`SourceError` is raised where the video ends.
        None: decode to the end and only fail when no frame decodes.
    slack_frames : int
        How many frames short of ``expected_frames`` still count as complete.
    max_frames : int or None
        Stop after this many frames (None: decode to the end of the video).

    Yields
    ------
    ndarray, shape (H, W, 3), uint8
        Colour frames in RGB order.

    Raises
    ------
    SourceError
        When the file cannot be opened, a frame changes size, or the video ends early.
    """
    video_path = Path(path)
    capture = _open_capture(video_path)
    decoded = 0
    size: tuple[int, int] | None = None
    try:
        while max_frames is None or decoded < max_frames:
            ok, bgr = capture.read()
            if not ok or bgr is None:
                break
            if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
                raise SourceError(
                    f"{video_path}: frame {decoded}: expected 8-bit 3-channel colour, "
                    f"got {bgr.dtype} with shape {bgr.shape}"
                )
            if size is None:
                size = (bgr.shape[0], bgr.shape[1])
            elif size != (bgr.shape[0], bgr.shape[1]):
                raise SourceError(
                    f"{video_path}: frame {decoded}: expected size {size[1]}x{size[0]} "
                    f"like frame 0, got {bgr.shape[1]}x{bgr.shape[0]}"
                )
            rgb: ColourImage = np.ascontiguousarray(bgr[:, :, ::-1], dtype=np.uint8)
            decoded += 1
            yield rgb
    finally:
        capture.release()
    if expected_frames is None:
        if decoded == 0:
            raise SourceError(f"{video_path}: no frame could be decoded")
    elif decoded < expected_frames - slack_frames:
        raise SourceError(
            f"{video_path}: video ends after {decoded} frames, expected {expected_frames} "
            "(truncated or corrupt file)"
        )


class VideoSource:
    """Frames of a plain video file: colour only, no depth.

    Parameters
    ----------
    path : str or path-like
        The video file (anything OpenCV's ``VideoCapture`` opens).
    fps : float, optional
        Frame rate in frames per second; by default the container's. Frame ``i`` is
        stamped ``i / fps`` seconds.

    Raises
    ------
    SourceError
        When the file is missing or cannot be opened, or the container gives no frame
        rate and ``fps`` is not given. While iterating: when the video ends more than
        one frame before the count its container promised (a truncated file).
    InputError
        When ``fps`` is not positive.

    Examples
    --------
    >>> source = VideoSource("grasp.mp4")  # doctest: +SKIP
    >>> for frame in source:  # doctest: +SKIP
    ...     print(frame.index, frame.colour.shape)
    """

    def __init__(self, path: str | os.PathLike[str], *, fps: float | None = None) -> None:
        self._path = Path(path)
        if fps is not None and not (math.isfinite(fps) and fps > 0):
            raise InputError(f"fps: expected a positive number, got {fps}")
        container_fps, frames, width, height = probe_video(self._path)
        if fps is None:
            if math.isnan(container_fps):
                raise SourceError(
                    f"{self._path}: the container gives no frame rate; pass fps= explicitly"
                )
            fps = container_fps
        self._frames = frames
        self.info = SourceInfo(
            path=self._path,
            fps=float(fps),
            frames=frames,
            width=width if width > 0 else None,
            height=height if height > 0 else None,
            has_depth=False,
        )

    def __iter__(self) -> Iterator[Frame]:
        fps = self.info.fps
        colours = iter_video_colour(
            self._path, expected_frames=self._frames, slack_frames=CONTAINER_COUNT_SLACK_FRAMES
        )
        for index, colour in enumerate(colours):
            yield Frame(colour=colour, depth=None, stamp_s=index / fps, index=index)

    def __repr__(self) -> str:
        return f"VideoSource({str(self._path)!r}, fps={self.info.fps})"
