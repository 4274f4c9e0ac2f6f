"""Real RealSense recordings made with pyrealsense2's software device, for tests.

:func:`write_recording` builds a ``rs.software_device`` with a colour and a depth sensor,
wraps it in ``rs.recorder`` and injects known frames, so that what librealsense writes
can be read back and compared with what went in. Only import this module after
``tests.optional.require("pyrealsense2")``.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyrealsense2 as rs
from numpy.typing import NDArray

from gripsight.frames import Intrinsics

__all__ = [
    "COLOUR_LAYOUTS",
    "DEFAULT_INTRINSICS",
    "DEPTH_LEVELS",
    "Recording",
    "colour_pattern",
    "depth_pattern",
    "write_recording",
]

#: Metres per depth unit written by default (the D400 default, 1 mm).
DEFAULT_DEPTH_SCALE_M = 0.001
#: Depth values written, in depth units. librealsense's align maps these back exactly
#: onto images as small as :data:`DEFAULT_INTRINSICS` (and 64x48) with the same
#: intrinsics for both streams; arbitrary values, or larger images (160x120 and up),
#: lose a few pixels per frame to its rounding (holes, or a neighbour's value).
DEPTH_LEVELS: tuple[int, ...] = (256, 512, 1024, 2048)
#: Colour formats :func:`write_recording` writes, and their channel order.
COLOUR_LAYOUTS: dict[str, str] = {"rgb8": "rgb", "bgr8": "bgr", "rgba8": "rgba", "bgra8": "bgra"}
#: Intrinsics of both streams by default: a small image, principal point at the centre.
DEFAULT_INTRINSICS = Intrinsics(width=32, height=24, fx=32.0, fy=32.0, cx=16.0, cy=12.0)


@dataclass(frozen=True)
class Recording:
    """What :func:`write_recording` wrote.

    Parameters
    ----------
    path : Path
        The recording.
    colours : list of ndarray, shape (H, W, 3), uint8
        Colour frames in RGB order, whatever format was written; empty without colour.
    depths_raw : list of (ndarray, shape (H, W), uint16) or None
        Depth frames in depth units (None where a frame was left out); empty without depth.
    frame_numbers : list of int
        Frame number given to frame ``i`` of both streams.
    stamps_ms : list of float
        Timestamp in milliseconds given to frame ``i`` of both streams.
    intrinsics, depth_intrinsics : Intrinsics
        Intrinsics of the colour and of the depth stream.
    depth_scale : float
        Metres per depth unit.
    fps : int
        Nominal frame rate of both streams.
    """

    path: Path
    colours: list[NDArray[np.uint8]]
    depths_raw: list[NDArray[np.uint16] | None]
    frame_numbers: list[int]
    stamps_ms: list[float]
    intrinsics: Intrinsics
    depth_intrinsics: Intrinsics
    depth_scale: float
    fps: int


def colour_pattern(index: int, height: int, width: int) -> NDArray[np.uint8]:
    """A colour frame that differs in every channel, pixel and frame (RGB order)."""
    y, x = np.mgrid[0:height, 0:width]
    red = (x * 3 + index * 7) % 256
    green = (y * 5 + index * 11) % 256
    blue = (x + y + index * 13) % 256
    return np.stack([red, green, blue], axis=-1).astype(np.uint8)


def depth_pattern(index: int, height: int, width: int) -> NDArray[np.uint16]:
    """A depth frame in depth units: 4x4 blocks of :data:`DEPTH_LEVELS` that shift with
    ``index``, and a block of zeros (no reading) at rows 2-5, columns 3-8."""
    y, x = np.mgrid[0:height, 0:width]
    levels = np.asarray(DEPTH_LEVELS, dtype=np.uint16)
    depth: NDArray[np.uint16] = levels[(x // 4 + y // 4 + index) % len(levels)]
    depth[2:6, 3:9] = 0
    return depth


def _rs_intrinsics(intrinsics: Intrinsics) -> rs.intrinsics:
    result = rs.intrinsics()
    result.width = intrinsics.width
    result.height = intrinsics.height
    result.fx = intrinsics.fx
    result.fy = intrinsics.fy
    result.ppx = intrinsics.cx
    result.ppy = intrinsics.cy
    result.model = rs.distortion.none
    result.coeffs = [0.0, 0.0, 0.0, 0.0, 0.0]
    return result


def _shift(translation_m: tuple[float, float, float]) -> rs.extrinsics:
    extrinsics = rs.extrinsics()
    extrinsics.rotation = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    extrinsics.translation = list(translation_m)
    return extrinsics


def _video_stream(
    kind: rs.stream, uid: int, fmt: rs.format, bpp: int, fps: int, intrinsics: rs.intrinsics
) -> rs.video_stream:
    stream = rs.video_stream()
    stream.type = kind
    stream.index = 0
    stream.uid = uid
    stream.width = intrinsics.width
    stream.height = intrinsics.height
    stream.fps = fps
    stream.bpp = bpp
    stream.fmt = fmt
    stream.intrinsics = intrinsics
    return stream


def _inject(
    sensor: rs.software_sensor,
    profile: rs.stream_profile,
    pixels: NDArray[np.generic],
    *,
    bpp: int,
    frame_number: int,
    stamp_ms: float,
    depth_units: float | None = None,
) -> None:
    frame = rs.software_video_frame()
    frame.pixels = np.ascontiguousarray(pixels)
    frame.bpp = bpp
    frame.stride = pixels.shape[1] * bpp
    frame.timestamp = stamp_ms
    frame.domain = rs.timestamp_domain.hardware_clock
    frame.frame_number = frame_number
    frame.profile = profile.as_video_stream_profile()
    if depth_units is not None:
        frame.depth_units = depth_units
    sensor.on_video_frame(frame)


def write_recording(
    path: Path,
    *,
    frames: int = 6,
    intrinsics: Intrinsics | None = None,
    depth_intrinsics: Intrinsics | None = None,
    depth_to_colour_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    fps: int = 30,
    depth_scale: float = DEFAULT_DEPTH_SCALE_M,
    colour: bool = True,
    depth: bool = True,
    colour_format: str = "rgb8",
    frame_numbers: Sequence[int] | None = None,
    stamps_ms: Sequence[float] | None = None,
    missing_depth: Collection[int] = (),
    compress: bool = False,
) -> Recording:
    """Record known frames from a software device with ``rs.recorder``.

    By default both streams share the same intrinsics (no distortion) and identity
    extrinsics, so depth aligned to colour is the depth written (exactly for small
    images: see :data:`DEPTH_LEVELS`).

    Parameters
    ----------
    path : Path
        Where to write; pyrealsense2 2.59 accepts only a ``.db3`` name.
    frames : int
        How many frames to write on each stream.
    intrinsics : Intrinsics, optional
        Intrinsics (and image size) of the colour stream; default
        :data:`DEFAULT_INTRINSICS`.
    depth_intrinsics : Intrinsics, optional
        Intrinsics of the depth stream; default the colour ones.
    depth_to_colour_m : tuple of float
        Translation from the depth to the colour camera in metres (no rotation).
    fps : int
        Nominal frame rate of both streams.
    depth_scale : float
        Metres per depth unit (the depth sensor's read-only ``depth_units`` option).
    colour, depth : bool
        Which streams to record.
    colour_format : {"rgb8", "bgr8", "rgba8", "bgra8"}
        Pixel format of the colour stream (alpha written as 255).
    frame_numbers : sequence of int, optional
        Frame number of frame ``i`` (default ``i``).
    stamps_ms : sequence of float, optional
        Timestamp of frame ``i`` in milliseconds (default ``1000 * i / fps``).
    missing_depth : collection of int
        Frames ``i`` for which no depth frame is injected.
    compress : bool
        Let the recorder compress the images (its default is on).

    Returns
    -------
    Recording
        What was written.
    """
    if colour_format not in COLOUR_LAYOUTS:
        raise ValueError(f"colour_format: expected one of {list(COLOUR_LAYOUTS)}")
    layout = COLOUR_LAYOUTS[colour_format]
    colour_bpp = len(layout)
    numbers = list(frame_numbers) if frame_numbers is not None else list(range(frames))
    stamps = list(stamps_ms) if stamps_ms is not None else [1000.0 * i / fps for i in range(frames)]
    if len(numbers) != frames or len(stamps) != frames:
        raise ValueError("frame_numbers and stamps_ms need one entry per frame")
    if intrinsics is None:
        intrinsics = DEFAULT_INTRINSICS
    if depth_intrinsics is None:
        depth_intrinsics = intrinsics
    width, height = intrinsics.width, intrinsics.height
    depth_width, depth_height = depth_intrinsics.width, depth_intrinsics.height
    rs_intrinsics = _rs_intrinsics(intrinsics)
    device = rs.software_device()
    device.register_info(rs.camera_info.name, "gripsight test device")
    device.register_info(rs.camera_info.serial_number, "0000")
    sensors: list[tuple[rs.software_sensor, rs.stream_profile]] = []
    depth_sensor = colour_sensor = None
    depth_profile = colour_profile = None
    if depth:
        depth_sensor = device.add_sensor("Depth")
        depth_profile = depth_sensor.add_video_stream(
            _video_stream(
                rs.stream.depth, 0, rs.format.z16, 2, fps, _rs_intrinsics(depth_intrinsics)
            ),
            True,
        )
        depth_sensor.add_read_only_option(rs.option.depth_units, depth_scale)
        sensors.append((depth_sensor, depth_profile))
    if colour:
        fmt = getattr(rs.format, colour_format)
        colour_sensor = device.add_sensor("Color")
        colour_profile = colour_sensor.add_video_stream(
            _video_stream(rs.stream.color, 1, fmt, colour_bpp, fps, rs_intrinsics), True
        )
        sensors.append((colour_sensor, colour_profile))
    if depth_profile is not None and colour_profile is not None:
        back_m = (-depth_to_colour_m[0], -depth_to_colour_m[1], -depth_to_colour_m[2])
        depth_profile.register_extrinsics_to(colour_profile, _shift(depth_to_colour_m))
        colour_profile.register_extrinsics_to(depth_profile, _shift(back_m))
    device.create_matcher(rs.matchers.default)

    recorder = rs.recorder(str(path), device, compress)
    sync = rs.syncer(max(frames, 1) * 2)
    for sensor, profile in sensors:
        sensor.open(profile)
    for sensor, _ in sensors:
        sensor.start(sync)

    colours: list[NDArray[np.uint8]] = []
    depths_raw: list[NDArray[np.uint16] | None] = []
    for i in range(frames):
        if depth_sensor is not None and depth_profile is not None:
            if i in missing_depth:
                depths_raw.append(None)
            else:
                raw = depth_pattern(i, depth_height, depth_width)
                depths_raw.append(raw)
                _inject(
                    depth_sensor,
                    depth_profile,
                    raw,
                    bpp=2,
                    frame_number=numbers[i],
                    stamp_ms=stamps[i],
                    depth_units=depth_scale,
                )
        if colour_sensor is not None and colour_profile is not None:
            rgb = colour_pattern(i, height, width)
            colours.append(rgb)
            opaque = np.full_like(rgb[:, :, :1], 255)
            channels = {"r": rgb[:, :, :1], "g": rgb[:, :, 1:2], "b": rgb[:, :, 2:], "a": opaque}
            pixels = np.concatenate([channels[c] for c in layout], axis=-1)
            _inject(
                colour_sensor,
                colour_profile,
                pixels,
                bpp=colour_bpp,
                frame_number=numbers[i],
                stamp_ms=stamps[i],
            )
    for sensor, _ in sensors:
        sensor.stop()
    for sensor, _ in sensors:
        sensor.close()
    del recorder  # the file is complete once the recorder is gone
    return Recording(
        path=path,
        colours=colours,
        depths_raw=depths_raw,
        frame_numbers=numbers,
        stamps_ms=stamps,
        intrinsics=intrinsics,
        depth_intrinsics=depth_intrinsics,
        depth_scale=depth_scale,
        fps=fps,
    )
