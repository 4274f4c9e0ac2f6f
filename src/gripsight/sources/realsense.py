"""Frames from Intel RealSense cameras and their recordings, through pyrealsense2.

pyrealsense2 is optional: ``pip install 'gripsight[realsense]'``. It is imported only here.

Recordings
----------
librealsense 2.59 records rosbag2 SQLite files: pyrealsense2 2.59.1's ``rs.recorder``
writes ``.db3`` only (it refuses any other name). Its playback reads those ``.db3`` files
and, through its ROS 1 reader, the ``.bag`` files older librealsense versions and the
RealSense Viewer wrote; :class:`RealSenseSource` hands either to that playback.

Tested: ``.db3`` files written by pyrealsense2 2.59.1's recorder (PNG-compressed, its
default, and uncompressed) from a software device: every frame, colour (``rgb8``,
``bgr8``, ``rgba8``, ``bgra8``), depth, intrinsics, depth scale and stamps read back as
written. ``.bag`` files go to the same playback but were not tested (2.59.1 cannot write
one).

A ``.db3`` file is an SQLite database, so the number of colour (and depth) frames it
holds is counted exactly from its messages (``info.frames``) before playback; a ``.bag``
gives only an estimate. The recorder stores the depth scale as text with six decimals: a
scale of 1/1024 m reads back as 0.000977 m (0.001, 0.0001 and 0.00025 are exact).

Reading every frame
-------------------
Playback is not real time (``playback.set_real_time(False)``): librealsense then waits
for the reader instead of dropping frames. Found by experiment with pyrealsense2
2.59.1, and handled here:

- ``rs.pipeline``'s syncer drops frames when one stream runs ahead of the other (which
  playback's per-sensor threads do under load), so sensors are read directly, through a
  callback that blocks while the reader is behind, and colour and depth are paired here;
- playback starts reading when its first sensor starts, so the first frames of a second
  sensor are lost, and pausing until both have started can stall for 10 s
  (``playback.resume()`` holds Python's lock while it waits for the callbacks, which
  need it): the recording is opened once per stream instead, one sensor each;
- librealsense drops new frames while about 32 of a stream are held, so frames are
  copied out and released as they arrive (depth is aligned first).

Pairing
-------
The two streams are merged by stamp; colour frames are yielded in the order recorded,
each with the depth frame stamped nearest to it within half a colour frame period. A
colour frame waits until such a depth frame arrives, a later one shows there is none, or
the recording ends; one that gets none has depth None
(``report["colour_without_depth"]``). Depth is aligned to colour with
``rs.align(rs.stream.color)``, librealsense's mapping through both streams' intrinsics
and extrinsics (its rounding leaves holes, NaN, in a few percent of the pixels of
images of 160x120 and more, even between identical cameras).

References
----------
librealsense: ``rs2::playback``, ``rs2::align``, ``rs2::depth_sensor::get_depth_scale``
(metres per ``z16`` unit; 0 means no reading).
"""

from __future__ import annotations

import math
import os
import queue
import sqlite3
import threading
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gripsight.errors import InputError, SourceError
from gripsight.frames import ColourImage, DepthImage, Frame, Intrinsics
from gripsight.sources.base import SourceInfo

__all__ = [
    "RECORDING_EXTENSIONS",
    "COLOUR_FORMATS",
    "REPORT_KEYS",
    "RealSenseSource",
    "depth_from_z16",
    "rgb_from_colour",
]

_INSTALL_HINT = "pip install 'gripsight[realsense]'"

#: File name endings pyrealsense2's playback reads: rosbag2 SQLite (what librealsense
#: 2.59 records) and ROS 1 bags (what earlier versions recorded).
RECORDING_EXTENSIONS: tuple[str, ...] = (".db3", ".bag")
#: Colour pixel formats read (librealsense format names), and what each is.
COLOUR_FORMATS: dict[str, str] = {
    "rgb8": "8-bit RGB",
    "bgr8": "8-bit BGR",
    "rgba8": "8-bit RGBA (alpha dropped)",
    "bgra8": "8-bit BGRA (alpha dropped)",
}
#: The counts of :attr:`RealSenseSource.report`, in order.
REPORT_KEYS: tuple[str, ...] = (
    "frames",
    "dropped_frames",
    "unordered_frame_numbers",
    "duplicate_stamps",
    "unordered_stamps",
    "colour_without_depth",
    "dropped_depth_frames",
    "depth_without_colour",
)
#: Frame rate asked of a live camera when ``fps`` is not given (every D400 supports it).
DEFAULT_CAMERA_FPS = 30
#: Frames from the sensors waiting for the reader; their callbacks block beyond this
#: (librealsense drops frames while about 32 of a stream are held).
_QUEUE_FRAMES = 8
#: How long one wait for a frame lasts, in seconds.
_POLL_S = 0.05
#: Playback has ended when it has stopped and nothing came for this long, in seconds,
#: once every frame a ``.db3`` holds has arrived (or for a ``.bag``) ...
_PLAYBACK_END_S = 0.1
#: ... and otherwise after this long (a ``.db3`` then raises SourceError for the rest).
_PLAYBACK_STOPPED_GRACE_S = 1.0
#: Playback that yields nothing for this long ends even if it has not stopped, seconds.
_PLAYBACK_STALL_S = 10.0
#: A live camera that sends nothing for this long is reported as lost, in seconds.
_CAMERA_TIMEOUT_S = 5.0
#: A colour and a depth frame pair when their stamps are at most this fraction of a
#: colour frame period apart.
_PAIR_TOLERANCE_PERIODS = 0.5
#: At most this many colour frames wait for depth, and this many depth frames for
#: colour; the oldest is let go beyond it (a stream that stopped).
_MAX_WAITING_FRAMES = 30


def _import_rs() -> Any:
    try:
        import pyrealsense2 as rs
    except ModuleNotFoundError as err:
        raise SourceError(
            f"RealSense cameras and recordings need pyrealsense2: {_INSTALL_HINT}"
        ) from err
    except ImportError as err:  # installed, but a shared library it links is missing
        raise SourceError(
            f"pyrealsense2 is installed but cannot load ({_one_line(err)}): "
            f"{_libusb_hint(err)}"
        ) from err
    return rs


def _libusb_hint(err: ImportError) -> str:
    """What to install when pyrealsense2's native library fails to load."""
    if "libusb" in str(err):
        return (
            "it needs the libusb 1.0 runtime (Debian/Ubuntu: sudo apt-get install "
            "libusb-1.0-0; Fedora: sudo dnf install libusb1; macOS: brew install libusb)"
        )
    return "reinstall it with pip install --force-reinstall pyrealsense2"


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def depth_from_z16(raw: NDArray[np.uint16], *, depth_scale: float) -> DepthImage:
    """Depth in metres from RealSense ``z16`` units.

    Parameters
    ----------
    raw : ndarray, shape (H, W), uint16
        Depth in units of ``depth_scale`` metres; 0 where the camera has no reading.
    depth_scale : float
        Metres per unit (the depth sensor's ``depth_units``; 0.001 on most D400 cameras).

    Returns
    -------
    ndarray, shape (H, W), float32
        Depth in metres, NaN where ``raw`` is 0. A new array.

    Examples
    --------
    >>> depth_from_z16(np.array([[0, 1000, 2000]], dtype=np.uint16), depth_scale=0.001)
    array([[nan,  1.,  2.]], dtype=float32)
    """
    depth = raw.astype(np.float32) * np.float32(depth_scale)
    depth[raw == 0] = np.nan
    return depth


def rgb_from_colour(pixels: NDArray[np.uint8], *, colour_format: str) -> ColourImage:
    """An RGB image from a RealSense colour frame's pixels.

    Parameters
    ----------
    pixels : ndarray, shape (H, W, 3) or (H, W, 4), uint8
        The frame's data as librealsense lays it out.
    colour_format : str
        Its librealsense format name, one of :data:`COLOUR_FORMATS`.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        RGB order; always a new array (the frame's buffer is librealsense's to reuse).

    Raises
    ------
    InputError
        An unknown format, or pixels that do not have its channels.

    Examples
    --------
    >>> bgr = np.array([[[3, 2, 1]]], dtype=np.uint8)
    >>> rgb_from_colour(bgr, colour_format="bgr8").tolist()
    [[[1, 2, 3]]]
    """
    if colour_format not in COLOUR_FORMATS:
        raise InputError(
            f"colour_format: expected one of {', '.join(COLOUR_FORMATS)}, got {colour_format!r}"
        )
    channels = 4 if colour_format.endswith("a8") else 3
    if pixels.ndim != 3 or pixels.shape[2] != channels:
        raise InputError(
            f"pixels: expected shape (H, W, {channels}) for {colour_format}, got {pixels.shape}"
        )
    order = slice(2, None, -1) if colour_format.startswith("bgr") else slice(0, 3)
    rgb: ColourImage = np.array(pixels[:, :, order], dtype=np.uint8, order="C", copy=True)
    return rgb


# --------------------------------------------------------------------------- streams


@dataclass(frozen=True)
class _Stream:
    """What a recording or a camera says about one stream before it starts."""

    index: int
    width: int
    height: int
    fps: int
    format: str
    intrinsics: Intrinsics
    distortion: str
    coefficients: tuple[float, ...]


def _stream_of(profile: Any) -> _Stream:
    video = profile.as_video_stream_profile()
    intr = video.get_intrinsics()
    return _Stream(
        index=int(profile.stream_index()),
        width=int(video.width()),
        height=int(video.height()),
        fps=int(profile.fps()),
        format=str(profile.format().name),
        intrinsics=Intrinsics(
            width=int(intr.width),
            height=int(intr.height),
            fx=float(intr.fx),
            fy=float(intr.fy),
            cx=float(intr.ppx),
            cy=float(intr.ppy),
        ),
        distortion=str(intr.model.name),
        coefficients=tuple(float(c) for c in intr.coeffs),
    )


def _first_stream(profiles: list[Any], kind: Any) -> Any | None:
    matching = [p for p in profiles if p.stream_type() == kind and p.is_video_stream_profile()]
    return min(matching, key=lambda p: int(p.stream_index())) if matching else None


def _find_profile(sensors: list[Any], kind: Any, stream: _Stream) -> tuple[int, Any]:
    """Which of ``sensors`` streams ``stream``, and its profile."""
    for number, sensor in enumerate(sensors):
        for profile in sensor.get_stream_profiles():
            if (
                profile.stream_type() == kind
                and profile.is_video_stream_profile()
                and int(profile.stream_index()) == stream.index
                and int(profile.fps()) == stream.fps
                and str(profile.format().name) == stream.format
            ):
                video = profile.as_video_stream_profile()
                if (int(video.width()), int(video.height())) == (stream.width, stream.height):
                    return number, profile
    raise RuntimeError(f"the device no longer offers {kind} {stream.width}x{stream.height}")


def _count_db3_messages(path: Path, stream_name: str) -> int | None:
    """Image messages of one stream (``Color_0``, ``Depth_0``) in a librealsense rosbag2
    file; None if it cannot tell."""
    pattern = f"/device_*/sensor_*/{stream_name}/image/data*"
    try:
        connection = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
        try:
            row = connection.execute(
                "SELECT COUNT(*) FROM messages JOIN topics ON messages.topic_id = topics.id "
                "WHERE topics.name GLOB ?",
                (pattern,),
            ).fetchone()
        finally:
            connection.close()
    except sqlite3.Error:
        return None
    count = int(row[0]) if row is not None else 0
    return count if count > 0 else None


# --------------------------------------------------------------------------- pairing


@dataclass(frozen=True, eq=False)
class _Colour:
    number: int
    stamp_ms: float
    rgb: ColourImage


@dataclass(frozen=True, eq=False)
class _Depth:
    number: int
    stamp_ms: float
    depth: DepthImage


class _Pairer:
    """Pairs colour and depth frames by stamp; colour comes out in arrival order.

    ``add_colour``, ``add_depth`` and ``finish`` (at the end of the recording) return the
    ``(colour, depth or None)`` pairs that are settled; ``report`` is tallied as they are.
    """

    def __init__(
        self,
        report: dict[str, int],
        *,
        has_depth: bool,
        tolerance_ms: float,
        max_waiting: int = _MAX_WAITING_FRAMES,
    ) -> None:
        self._report = report
        self._has_depth = has_depth
        self._tolerance_ms = tolerance_ms
        self._max_waiting = max_waiting
        self._colours: deque[_Colour] = deque()
        self._depths: deque[_Depth] = deque()
        self._newest_depth_ms: float | None = None
        self._last_depth_number: int | None = None
        self._last_number: int | None = None
        self._last_stamp_ms: float | None = None
        self.finished = False

    def _emit(self, colour: _Colour, depth: DepthImage | None) -> tuple[_Colour, DepthImage | None]:
        report = self._report
        if self._last_number is not None:
            if colour.number > self._last_number + 1:
                report["dropped_frames"] += colour.number - self._last_number - 1
            elif colour.number <= self._last_number:
                report["unordered_frame_numbers"] += 1
        if self._last_stamp_ms is not None:
            if colour.stamp_ms == self._last_stamp_ms:
                report["duplicate_stamps"] += 1
            elif colour.stamp_ms < self._last_stamp_ms:
                report["unordered_stamps"] += 1
        self._last_number = colour.number
        self._last_stamp_ms = colour.stamp_ms
        if self._has_depth and depth is None:
            report["colour_without_depth"] += 1
        return colour, depth

    def _drop_depth(self) -> None:
        self._depths.popleft()
        self._report["depth_without_colour"] += 1

    def _settle(self, ended: bool) -> list[tuple[_Colour, DepthImage | None]]:
        ready: list[tuple[_Colour, DepthImage | None]] = []
        while self._colours:
            colour = self._colours[0]
            if not self._has_depth:
                ready.append(self._emit(colour, None))
                self._colours.popleft()
                continue
            gaps = [abs(d.stamp_ms - colour.stamp_ms) for d in self._depths]
            near = [i for i, gap in enumerate(gaps) if gap <= self._tolerance_ms]
            if near:
                best = min(near, key=lambda i: (gaps[i], i))
                for _ in range(best):  # depth that came before the match pairs with nothing
                    self._drop_depth()
                ready.append(self._emit(colour, self._depths.popleft().depth))
            elif (
                ended
                or len(self._colours) > self._max_waiting
                or (
                    self._newest_depth_ms is not None
                    and self._newest_depth_ms > colour.stamp_ms + self._tolerance_ms
                )
            ):
                ready.append(self._emit(colour, None))
            else:
                break
            self._colours.popleft()
            # Depth stamped before this colour frame would pair with no later one.
            while self._depths and self._depths[0].stamp_ms < colour.stamp_ms - self._tolerance_ms:
                self._drop_depth()
        while len(self._depths) > self._max_waiting or (ended and self._depths):
            self._drop_depth()
        return ready

    def add_colour(
        self, colour: _Colour, *, depth_ahead_ms: float | None = None
    ) -> list[tuple[_Colour, DepthImage | None]]:
        """Settle what can be; ``depth_ahead_ms``: the stamp of a depth frame known to
        come next (it tells that no earlier depth frame will)."""
        self._colours.append(colour)
        if depth_ahead_ms is not None:
            newest = self._newest_depth_ms
            self._newest_depth_ms = (
                depth_ahead_ms if newest is None else max(newest, depth_ahead_ms)
            )
        return self._settle(ended=False)

    def add_depth(self, depth: _Depth) -> list[tuple[_Colour, DepthImage | None]]:
        if self._last_depth_number is not None and depth.number > self._last_depth_number + 1:
            self._report["dropped_depth_frames"] += depth.number - self._last_depth_number - 1
        self._last_depth_number = depth.number
        self._newest_depth_ms = depth.stamp_ms
        self._depths.append(depth)
        return self._settle(ended=False)

    def finish(self) -> list[tuple[_Colour, DepthImage | None]]:
        self.finished = True
        return self._settle(ended=True)


class _Aligner:
    """Depth frames aligned to colour with ``rs.align``, one at a time.

    ``rs.align`` takes a frameset of a depth and a colour frame but reads only the colour
    frame's profile, so a processing block makes the frameset from the depth frame and a
    blank frame of the colour profile: depth is aligned as it arrives, before it is
    paired, and its frame released. (Checked against framesets with the real colour
    frames: the same aligned depth.)
    """

    def __init__(self, rs: Any, colour_profile: Any, colour_format: str) -> None:
        self._align = rs.align(rs.stream.color)
        self._slot: dict[str, Any] = {}
        slot = self._slot  # the block holds the closure, not self: no reference cycle
        video = colour_profile.as_video_stream_profile()
        width, height = int(video.width()), int(video.height())
        bpp = 4 if colour_format.endswith("a8") else 3
        kind = rs.extension.video_frame

        def compose(frame: Any, source: Any) -> None:
            blank = source.allocate_video_frame(
                colour_profile, frame, bpp, width, height, width * bpp, kind
            )
            slot["frameset"] = source.allocate_composite_frame([blank, frame])

        self._block = rs.processing_block(compose)
        self._sink = rs.frame_queue(1)
        self._block.start(self._sink)

    def raw(self, depth: Any) -> NDArray[np.uint16]:
        """``depth`` (a ``z16`` frame) aligned to colour, as a new array."""
        try:
            self._block.invoke(depth)
            frameset = self._slot["frameset"].as_frameset()
        finally:
            self._slot.clear()
        aligned = self._align.process(frameset).get_depth_frame()
        raw: NDArray[np.uint16] = np.array(aligned.get_data(), dtype=np.uint16, copy=True)
        return raw


class _Feeds:
    """Started sensors and the frames each stream sent, one queue per stream.

    A sensor calls back from its own thread; the callback waits while
    :data:`_QUEUE_FRAMES` of its stream wait for the reader, which holds librealsense
    back instead of letting it drop frames. The reader peeks at the oldest frame of each
    stream (its head) and takes the one it needs.
    """

    def __init__(self) -> None:
        self._closing = threading.Event()
        self._queues: dict[str, queue.Queue[Any]] = {}
        self._heads: dict[str, Any] = {}
        self._opened: list[Any] = []
        self._started: list[Any] = []

    def start(self, sensor: Any, profiles: dict[str, Any]) -> None:
        """Open ``sensor`` for ``profiles`` (stream name to profile) and start it."""
        routes: dict[Any, queue.Queue[Any]] = {}
        for name, profile in profiles.items():
            routes[profile.stream_type()] = self._queues[name] = queue.Queue(_QUEUE_FRAMES)
        closing = self._closing  # the callback holds these, not self

        def on_frame(frame: Any) -> None:
            frames = routes.get(frame.get_profile().stream_type())
            while frames is not None and not closing.is_set():
                try:
                    frames.put(frame, timeout=_POLL_S)
                    return
                except queue.Full:
                    continue

        chosen = list(profiles.values())
        sensor.open(chosen if len(chosen) > 1 else chosen[0])
        self._opened.append(sensor)
        sensor.start(on_frame)
        self._started.append(sensor)

    def head(self, name: str, timeout_s: float) -> Any | None:
        """The oldest frame of stream ``name`` not taken yet; None if none came within
        ``timeout_s``."""
        if name not in self._heads:
            try:
                self._heads[name] = self._queues[name].get(timeout=timeout_s)
            except queue.Empty:
                return None
        return self._heads[name]

    def take(self, name: str) -> Any:
        return self._heads.pop(name)

    def close(self) -> None:
        self._closing.set()
        self._heads.clear()
        for frames in self._queues.values():
            while True:
                try:
                    frames.get_nowait()
                except queue.Empty:
                    break
        for sensor in self._started:
            try:
                sensor.stop()
            except RuntimeError:
                pass  # a sensor that failed or was stopped already
        for sensor in self._opened:
            try:
                sensor.close()
            except RuntimeError:
                pass
        self._started.clear()
        self._opened.clear()


class _Playing:
    """One iteration's devices and frames; per stream (``"colour"``, ``"depth"``) its
    playback (none for a camera), the frames it holds and has sent, for how long it has
    sent nothing, and whether it has ended."""

    def __init__(self, names: tuple[str, ...], expected: dict[str, int | None]) -> None:
        self.names = names
        self.expected = expected
        self.feeds = _Feeds()
        self.aligner: _Aligner | None = None
        self.playbacks: dict[str, Any] = {}
        self.devices: list[Any] = []
        self.seen = dict.fromkeys(names, 0)
        self.idle_s = dict.fromkeys(names, 0.0)
        self.ended = dict.fromkeys(names, False)

    def close(self) -> None:
        self.feeds.close()
        self.aligner = None
        self.playbacks.clear()
        self.devices.clear()


# --------------------------------------------------------------------------- source


class RealSenseSource:
    """Colour and aligned depth from a RealSense recording or a live RealSense camera.

    With a path, the recording is opened once when the source is made to read its
    streams, so :attr:`info` is complete before the first frame; every iteration plays
    it again from the start, not in real time, yielding every colour frame it holds.
    Without a path, frames come from a live camera while iterating (each iteration
    starts the camera again, from the current moment).

    Parameters
    ----------
    path : str or path-like or None
        A recording (``.db3`` as librealsense 2.59 records, or a ``.bag`` of earlier
        versions); None for a live camera.
    serial : str, optional
        Live camera only: the serial number of the camera to read; None or ``""`` for
        the first one found.
    align_to_colour : bool
        Map depth onto the colour image with ``rs.align(rs.stream.color)``. Without it
        depth is yielded as recorded, which needs depth of the colour size.
    fps : float, optional
        Recording: the nominal frame rate in :attr:`info` (default: the colour stream's
        recorded rate; stamps come from the recording either way). Live camera: the
        frame rate to ask of it, a whole number (default 30).

    Attributes
    ----------
    info : SourceInfo
        ``fps``, ``width``, ``height``, ``intrinsics`` (colour), ``has_depth``,
        ``depth_scale`` (metres per ``z16`` unit, from the file or camera) and
        ``frames``: for a ``.db3`` recording the exact count of colour frames it holds
        (its colour messages); None for a ``.bag`` and a camera. ``extra`` holds
        ``source`` (``"recording"`` or ``"camera"``), ``device``, ``serial``,
        ``colour_format``, ``colour_distortion`` (model and coefficients),
        ``depth_intrinsics`` and ``depth_distortion`` (when there is depth) and, for
        recordings, ``recording_format``, ``depth_frames`` (exact, ``.db3`` only),
        ``duration_s`` and ``estimated_frames``: duration × fps, an estimate only (the
        duration is the time the recorder ran, which need not match the frame stamps).
    report : dict of str to int
        Counts of input problems, updated as frames are yielded and reset when iteration
        starts; no problem stops the iteration. ``frames``: colour frames yielded;
        ``dropped_frames``: colour frame numbers skipped (a gap from ``n`` to ``n + 3``
        counts 2); ``unordered_frame_numbers``: colour frames numbered no higher than
        the one before; ``duplicate_stamps`` / ``unordered_stamps``: colour frames
        stamped the same as / earlier than the one before (they are yielded as
        stamped); ``colour_without_depth``: frames yielded with depth None although the
        source has depth (no depth frame within half a frame period);
        ``dropped_depth_frames``: depth frame numbers skipped;
        ``depth_without_colour``: depth frames paired with no colour frame.

    Raises
    ------
    SourceError
        pyrealsense2 is missing; the file is missing, not a recording pyrealsense2 reads,
        truncated or corrupt (one line naming the file); it has no colour stream (a
        depth-only recording), a colour format not in :data:`COLOUR_FORMATS`, or depth
        of another size than colour with ``align_to_colour=False``. Live: no RealSense
        camera found (or none with ``serial``), or the camera cannot stream. While
        iterating: playback or the camera fails or stalls, or a ``.db3`` recording ends
        before the colour frames it holds were all yielded (pyrealsense2's playback
        stops quietly at a message it cannot read).
    InputError
        ``fps`` not positive (or not whole for a camera), or ``serial`` with a path.

    Examples
    --------
    >>> source = RealSenseSource("grasp.db3")  # doctest: +SKIP
    >>> source.info.frames, source.info.depth_scale  # doctest: +SKIP
    (300, 0.001)
    >>> for frame in source:  # doctest: +SKIP
    ...     print(frame.index, frame.stamp_s, frame.depth is not None)
    >>> source.report["dropped_frames"]  # doctest: +SKIP
    0
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | None = None,
        *,
        serial: str | None = None,
        align_to_colour: bool = True,
        fps: float | None = None,
    ) -> None:
        if fps is not None and not (math.isfinite(fps) and fps > 0):
            raise InputError(f"fps: expected a positive number, got {fps}")
        if path is not None and serial:
            raise InputError(
                f"serial: picks a live camera, expected none with a path, got {serial!r}"
            )
        if path is None and fps is not None and fps != int(fps):
            raise InputError(f"fps: a camera streams at a whole frame rate, got {fps}")
        self._rs = _import_rs()
        self._align = align_to_colour
        self.report: dict[str, int] = dict.fromkeys(REPORT_KEYS, 0)
        self._path: Path | None = None if path is None else Path(path)
        self._serial = ""
        self._expected_frames: int | None = None
        self._expected_depth_frames: int | None = None
        if self._path is None:
            self._open_camera(serial or "", int(fps) if fps is not None else None)
        else:
            self._open_recording(self._path, fps)

    # ------------------------------------------------------------------- opening

    def _check_streams(self, where: str, colour: Any | None, depth: Any | None) -> None:
        if colour is None:
            what = "only depth" if depth is not None else "no video stream"
            raise SourceError(
                f"{where}: expected a colour stream, got {what}; depth-only sources are "
                "not read (a frame needs colour)"
            )
        colour_stream = _stream_of(colour)
        if colour_stream.format not in COLOUR_FORMATS:
            raise SourceError(
                f"{where}: colour stream is {colour_stream.format}; expected one of "
                f"{', '.join(COLOUR_FORMATS)}"
            )
        self._colour_stream = colour_stream
        self._depth_stream = _stream_of(depth) if depth is not None else None
        if self._depth_stream is not None:
            depth_stream = self._depth_stream
            if depth_stream.format != "z16":
                raise SourceError(f"{where}: depth stream is {depth_stream.format}; expected z16")
            depth_size = (depth_stream.width, depth_stream.height)
            if not self._align and depth_size != (colour_stream.width, colour_stream.height):
                raise SourceError(
                    f"{where}: depth is {depth_stream.width}x{depth_stream.height}, colour "
                    f"{colour_stream.width}x{colour_stream.height}; pass align_to_colour=True "
                    "to map depth onto colour"
                )

    def _extra(self, device: Any) -> dict[str, Any]:
        rs = self._rs
        extra: dict[str, Any] = {}
        for key, field in (
            ("device", rs.camera_info.name),
            ("serial", rs.camera_info.serial_number),
        ):
            extra[key] = str(device.get_info(field)) if device.supports(field) else None
        colour = self._colour_stream
        extra["colour_format"] = colour.format
        extra["colour_distortion"] = {"model": colour.distortion, "coeffs": colour.coefficients}
        if self._depth_stream is not None:
            depth = self._depth_stream
            extra["depth_intrinsics"] = depth.intrinsics
            extra["depth_distortion"] = {"model": depth.distortion, "coeffs": depth.coefficients}
        return extra

    def _open_recording(self, path: Path, fps: float | None) -> None:
        rs = self._rs
        if not path.is_file():
            raise SourceError(
                f"{path}: no such file" if not path.exists() else f"{path}: not a file"
            )
        suffix = path.suffix.lower()
        if suffix not in RECORDING_EXTENSIONS:
            raise SourceError(
                f"{path}: not a RealSense recording; expected {' or '.join(RECORDING_EXTENSIONS)}"
            )
        try:
            device = rs.context().load_device(os.fspath(path))
            playback = device.as_playback()
            profiles = [
                p for sensor in device.query_sensors() for p in sensor.get_stream_profiles()
            ]
            colour = _first_stream(profiles, rs.stream.color)
            depth = _first_stream(profiles, rs.stream.depth)
            self._check_streams(str(path), colour, depth)
            depth_scale = (
                float(device.first_depth_sensor().get_depth_scale()) if depth is not None else None
            )
            duration_s = float(playback.get_duration().total_seconds())
            extra = self._extra(device)
        except RuntimeError as err:
            raise self._error(err) from err
        except InputError as err:  # intrinsics that cannot be (zero focal length)
            raise SourceError(f"{path}: {err}") from err
        colour_stream = self._colour_stream
        if suffix == ".db3":
            self._expected_frames = _count_db3_messages(path, f"Color_{colour_stream.index}")
            if self._depth_stream is not None:
                depth_name = f"Depth_{self._depth_stream.index}"
                self._expected_depth_frames = _count_db3_messages(path, depth_name)
        self._depth_scale = depth_scale
        nominal = float(fps) if fps is not None else float(colour_stream.fps)
        extra = {
            "source": "recording",
            "recording_format": "rosbag2 (.db3)" if suffix == ".db3" else "ROS 1 bag (.bag)",
            "depth_frames": self._expected_depth_frames,
            "duration_s": duration_s,
            "estimated_frames": int(round(duration_s * colour_stream.fps)),
            **extra,
        }
        self.info = SourceInfo(
            path=path,
            fps=nominal,
            frames=self._expected_frames,
            width=colour_stream.width,
            height=colour_stream.height,
            has_depth=self._depth_stream is not None,
            depth_scale=depth_scale,
            intrinsics=colour_stream.intrinsics,
            extra=extra,
        )

    def _find_camera(self, serial: str) -> tuple[str, Any]:
        rs = self._rs
        try:
            devices = list(rs.context().query_devices())
            serials = [str(d.get_info(rs.camera_info.serial_number)) for d in devices]
        except RuntimeError as err:
            raise SourceError(f"no RealSense camera found: {_one_line(err)}") from err
        if not devices:
            raise SourceError("no RealSense camera found (is one connected and not in use?)")
        if serial and serial not in serials:
            raise SourceError(
                f"no RealSense camera with serial {serial} found; connected: {', '.join(serials)}"
            )
        chosen = serial or serials[0]
        return chosen, devices[serials.index(chosen)]

    def _open_camera(self, serial: str, fps: int | None) -> None:
        rs = self._rs
        chosen, device = self._find_camera(serial)
        self._serial = chosen
        rate = fps if fps is not None else DEFAULT_CAMERA_FPS
        where = f"RealSense camera {chosen}"
        try:
            has_depth = any(sensor.is_depth_sensor() for sensor in device.query_sensors())
            config = rs.config()
            config.enable_device(chosen)
            config.enable_stream(rs.stream.color, rs.format.rgb8, rate)
            if has_depth:
                config.enable_stream(rs.stream.depth, rs.format.z16, rate)
            resolved = config.resolve(rs.pipeline_wrapper(rs.pipeline()))
            profiles = list(resolved.get_streams())
            colour = _first_stream(profiles, rs.stream.color)
            depth = _first_stream(profiles, rs.stream.depth)
            self._check_streams(where, colour, depth)
            depth_scale = (
                float(device.first_depth_sensor().get_depth_scale()) if depth is not None else None
            )
            extra = self._extra(device)
        except InputError as err:
            raise SourceError(f"{where}: {err}") from err
        except RuntimeError as err:
            raise SourceError(
                f"{where}: cannot stream colour at {rate} fps: {_one_line(err)}"
            ) from err
        self._depth_scale = depth_scale
        colour_stream = self._colour_stream
        self.info = SourceInfo(
            path=None,
            fps=float(colour_stream.fps),
            frames=None,
            width=colour_stream.width,
            height=colour_stream.height,
            has_depth=self._depth_stream is not None,
            depth_scale=depth_scale,
            intrinsics=colour_stream.intrinsics,
            extra={"source": "camera", **extra},
        )

    # ------------------------------------------------------------------- reading

    @property
    def _where(self) -> str:
        return str(self._path) if self._path is not None else f"RealSense camera {self._serial}"

    def _error(self, err: BaseException) -> SourceError:
        if self._path is not None:
            return SourceError(
                f"{self._path}: cannot read as a RealSense recording: {_one_line(err)}"
            )
        return SourceError(f"{self._where}: {_one_line(err)}")

    def _start(self) -> _Playing:
        """Open the device(s) for one iteration and start the sensors.

        A recording is opened once per stream, each with a single sensor started:
        playback starts reading when a sensor starts, so the frames of a second sensor
        started a moment later would be lost, and pausing until it has started does not
        help (``playback.resume()`` holds Python's lock while it waits for the sensors'
        callbacks, which need it: librealsense gives up after 10 s).
        """
        rs = self._rs
        depth_stream = self._depth_stream
        streams = {"colour": (rs.stream.color, self._colour_stream)}
        if depth_stream is not None:
            streams["depth"] = (rs.stream.depth, depth_stream)
        expected = {"colour": self._expected_frames, "depth": self._expected_depth_frames}
        playing = _Playing(tuple(streams), expected)
        try:
            if self._path is None:
                _, device = self._find_camera(self._serial)
                devices = dict.fromkeys(streams, device)
            else:
                devices = {}
                for name in streams:
                    devices[name] = rs.context().load_device(os.fspath(self._path))
                    playing.playbacks[name] = devices[name].as_playback()
                    playing.playbacks[name].set_real_time(False)
            playing.devices.extend(devices.values())
            if depth_stream is not None and self._align:
                sensors = list(devices["depth"].query_sensors())
                _, colour_profile = _find_profile(sensors, rs.stream.color, self._colour_stream)
                playing.aligner = _Aligner(rs, colour_profile, self._colour_stream.format)
            by_sensor: dict[tuple[int, int], tuple[Any, dict[str, Any]]] = {}
            for name, (kind, stream) in streams.items():
                sensors = list(devices[name].query_sensors())
                number, profile = _find_profile(sensors, kind, stream)
                key = (id(devices[name]), number)  # a camera's sensor may stream both
                by_sensor.setdefault(key, (sensors[number], {}))[1][name] = profile
            for sensor, profiles in by_sensor.values():
                playing.feeds.start(sensor, profiles)
        except BaseException:
            playing.close()
            raise
        return playing

    def _end_of(self, playing: _Playing, name: str) -> bool:
        """Whether stream ``name`` of a recording has ended (and nothing more will come)."""
        playback = playing.playbacks[name]
        idle_s = playing.idle_s[name]
        if idle_s >= _PLAYBACK_STALL_S:
            return True
        if playback.current_status() != self._rs.playback_status.stopped:
            return False
        expected = playing.expected[name]
        seen = playing.seen[name]
        all_came = seen >= expected if expected is not None else seen > 0
        return idle_s >= (_PLAYBACK_END_S if all_came else _PLAYBACK_STOPPED_GRACE_S)

    def _next(self, playing: _Playing) -> tuple[str, Any, float | None] | None:
        """The next frame in stamp order over the streams: its stream, the frame and the
        stamp of the next depth frame when that is known already; None at the end."""
        names = playing.names
        while True:
            waiting = [n for n in names if not playing.ended[n]]
            missing = [n for n in waiting if playing.feeds.head(n, 0.0) is None]
            for name in missing:
                if playing.feeds.head(name, _POLL_S / len(missing)) is not None:
                    playing.idle_s[name] = 0.0
                    continue
                playing.idle_s[name] += _POLL_S / len(missing)
                if self._path is None:
                    if playing.idle_s[name] >= _CAMERA_TIMEOUT_S:
                        raise SourceError(
                            f"{self._where}: no {name} frames for {_CAMERA_TIMEOUT_S:g} s "
                            "(camera disconnected?)"
                        )
                elif self._end_of(playing, name):
                    playing.ended[name] = True
            heads = {n: playing.feeds.head(n, 0.0) for n in names if not playing.ended[n]}
            present = {n: head for n, head in heads.items() if head is not None}
            if len(present) < len(heads):
                continue
            if not present:
                return None
            # Oldest stamp first; depth before colour on a tie, so colour finds its depth.
            name = min(present, key=lambda n: (float(present[n].get_timestamp()), n != "depth"))
            frame = playing.feeds.take(name)
            playing.seen[name] += 1
            depth_head = present.get("depth") if name == "colour" else None
            ahead_ms = float(depth_head.get_timestamp()) if depth_head is not None else None
            return name, frame, ahead_ms

    def __iter__(self) -> Iterator[Frame]:
        for key in REPORT_KEYS:
            self.report[key] = 0
        colour_format = self._colour_stream.format
        depth_scale = self._depth_scale or 0.0
        pairer = _Pairer(
            self.report,
            has_depth=self._depth_stream is not None,
            tolerance_ms=_PAIR_TOLERANCE_PERIODS * 1000.0 / self._colour_stream.fps,
        )
        try:
            playing = self._start()
        except RuntimeError as err:
            raise self._error(err) from err
        first_ms: float | None = None
        index = 0
        try:
            while True:
                try:
                    item = self._next(playing)
                    if item is None:
                        ready = pairer.finish()
                    elif item[0] == "colour":
                        _, frame, ahead_ms = item
                        pixels = np.asanyarray(frame.get_data())
                        rgb = rgb_from_colour(pixels, colour_format=colour_format)
                        colour = _Colour(
                            int(frame.get_frame_number()), float(frame.get_timestamp()), rgb
                        )
                        ready = pairer.add_colour(colour, depth_ahead_ms=ahead_ms)
                    else:
                        _, frame, _ = item
                        if playing.aligner is not None:
                            raw = playing.aligner.raw(frame)
                        else:
                            raw = np.asanyarray(frame.get_data())
                        depth_m = depth_from_z16(raw, depth_scale=depth_scale)
                        number, stamp_ms = (
                            int(frame.get_frame_number()),
                            float(frame.get_timestamp()),
                        )
                        ready = pairer.add_depth(_Depth(number, stamp_ms, depth_m))
                except RuntimeError as err:
                    raise self._error(err) from err
                item = frame = None  # release librealsense's frame before waiting on the next
                for colour, depth in ready:
                    if first_ms is None:
                        first_ms = colour.stamp_ms
                    if depth is not None and depth.shape != colour.rgb.shape[:2]:
                        raise SourceError(
                            f"{self._where}: frame {index}: depth "
                            f"{depth.shape[1]}x{depth.shape[0]} does not match colour "
                            f"{colour.rgb.shape[1]}x{colour.rgb.shape[0]}"
                        )
                    stamp_s = (colour.stamp_ms - first_ms) / 1000.0
                    self.report["frames"] += 1
                    yield Frame(colour=colour.rgb, depth=depth, stamp_s=stamp_s, index=index)
                    index += 1
                if pairer.finished:
                    break
        finally:
            playing.close()
        expected = self._expected_frames
        if expected is not None and self.report["frames"] < expected:
            raise SourceError(
                f"{self._where}: playback ended after {self.report['frames']} colour frames, "
                f"the file holds {expected} (corrupt file?)"
            )

    def __repr__(self) -> str:
        if self._path is not None:
            return f"RealSenseSource({str(self._path)!r})"
        return f"RealSenseSource(serial={self._serial!r})"
