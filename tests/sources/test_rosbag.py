"""RosbagSource on real bags written with rosbags' own writers (ROS 1, ROS 2 sqlite3, mcap)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import cv2
import numpy as np
import pytest

from tests.optional import require

require("rosbags")

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from gripsight.errors import InputError, SourceError  # noqa: E402
from gripsight.frames import Intrinsics  # noqa: E402
from gripsight.sources.rosbag import (  # noqa: E402
    RosbagSource,
    TopicInfo,
    compressed_image_from_message,
    image_from_message,
    image_topics,
    list_topics,
)

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
JOINTS = "sensor_msgs/msg/JointState"
PERIOD_NS = 33_333_333  # 30 fps
START_NS = 1_700_000_000_000_000_000
COLOUR_TOPIC = "/camera/color/image_raw"
DEPTH_TOPIC = "/camera/aligned_depth_to_color/image_raw"
GRIPPER_TOPIC = "/gripper/joint_states"
HEIGHT, WIDTH = 6, 8
KINDS = ("ros1", "sqlite3", "mcap")

Build = Callable[[Any], object]  # typestore -> message


@dataclass(frozen=True)
class Record:
    topic: str
    msgtype: str
    record_ns: int
    build: Build


def _header(store: Any, stamp_ns: int) -> object:
    header = store.types["std_msgs/msg/Header"]
    time = store.types["builtin_interfaces/msg/Time"]
    stamp = time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    extra = {"seq": 0} if "seq" in header.__dataclass_fields__ else {}
    return header(stamp=stamp, frame_id="camera", **extra)


def image(
    stamp_ns: int,
    pixels: np.ndarray,
    encoding: str,
    *,
    pad_bytes: int = 0,
    bigendian: bool = False,
) -> Build:
    """An Image message with rows ``pad_bytes`` longer than the pixels."""
    height, width = pixels.shape[:2]
    dtype = pixels.dtype.newbyteorder(">" if bigendian else "<")
    rows = np.ascontiguousarray(pixels.astype(dtype)).reshape(height, -1).view(np.uint8)
    padded = np.concatenate([rows, np.full((height, pad_bytes), 0xEE, np.uint8)], axis=1)

    def build(store: Any) -> object:
        return store.types[IMAGE](
            header=_header(store, stamp_ns),
            height=height,
            width=width,
            encoding=encoding,
            is_bigendian=int(bigendian),
            step=padded.shape[1],
            data=padded.reshape(-1).copy(),
        )

    return build


def compressed(stamp_ns: int, data: bytes, fmt: str) -> Build:
    def build(store: Any) -> object:
        return store.types[COMPRESSED](
            header=_header(store, stamp_ns), format=fmt, data=np.frombuffer(data, np.uint8)
        )

    return build


def joints(stamp_ns: int, positions: list[float]) -> Build:
    def build(store: Any) -> object:
        empty = np.zeros(0, dtype=np.float64)
        return store.types[JOINTS](
            header=_header(store, stamp_ns),
            name=[f"finger_{i}" for i in range(len(positions))],
            position=np.asarray(positions, dtype=np.float64),
            velocity=empty,
            effort=empty,
        )

    return build


def write_bag(folder: Path, kind: str, records: list[Record]) -> Path:
    """Write ``records`` in order as a ROS 1 .bag, or a ROS 2 sqlite3 / mcap bag folder."""
    if kind == "ros1":
        path = folder / "test.bag"
        store = get_typestore(Stores.ROS1_NOETIC)
        writer: Any = Writer1(path)
    else:
        path = folder / f"test_{kind}"
        store = get_typestore(Stores.ROS2_HUMBLE)
        plugin = StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        connections: dict[str, Any] = {}
        for record in records:
            if record.topic not in connections:
                connections[record.topic] = writer.add_connection(
                    record.topic, record.msgtype, typestore=store
                )
            msg = record.build(store)
            if kind == "ros1":
                data = store.serialize_ros1(msg, record.msgtype)
            else:
                data = store.serialize_cdr(msg, record.msgtype)
            writer.write(connections[record.topic], record.record_ns, data)
    return path


def colours(count: int, seed: int = 7) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8) for _ in range(count)]


def depths_mm(count: int, seed: int = 11) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    result = []
    for _ in range(count):
        depth = rng.integers(300, 2000, (HEIGHT, WIDTH), dtype=np.uint16)
        depth[0, :3] = 0  # no reading
        result.append(depth)
    return result


def expected_metres(depth_mm: np.ndarray) -> np.ndarray:
    metres = depth_mm.astype(np.float64) / 1000.0
    metres[depth_mm == 0] = np.nan
    return metres


FRAMES = 6
OPEN_M, CLOSED_M = 0.04, 0.0
#: Depth stamp offset per frame, ns: frame 2 is 5 ms off (pairs), frame 3 100 ms (does not).
DEPTH_OFFSETS_NS = {2: 5_000_000, 3: 100_000_000}


def gripper_positions() -> list[float]:
    return [OPEN_M - (OPEN_M - CLOSED_M) * i / (FRAMES - 1) for i in range(FRAMES)]


def rgbd_records() -> list[Record]:
    records = []
    positions = gripper_positions()
    for i, (rgb, depth) in enumerate(zip(colours(FRAMES), depths_mm(FRAMES), strict=True)):
        stamp = START_NS + i * PERIOD_NS
        depth_stamp = stamp + DEPTH_OFFSETS_NS.get(i, 0)
        records.append(Record(COLOUR_TOPIC, IMAGE, stamp, image(stamp, rgb, "rgb8")))
        records.append(Record(DEPTH_TOPIC, IMAGE, stamp + 1, image(depth_stamp, depth, "16UC1")))
        grip_stamp = stamp + 1_000_000
        records.append(
            Record(GRIPPER_TOPIC, JOINTS, stamp + 2, joints(grip_stamp, [positions[i]] * 2))
        )
    return sorted(records, key=lambda r: r.record_ns)


@pytest.mark.parametrize("kind", KINDS)
def test_rgb8_depth_16uc1_gripper_round_trip(tmp_path: Path, kind: str) -> None:
    path = write_bag(tmp_path, kind, rgbd_records())
    source = RosbagSource(path, gripper_topic=GRIPPER_TOPIC)
    info = source.info
    assert info.frames == FRAMES
    assert info.fps == pytest.approx(30.0, rel=1e-6)
    assert (info.width, info.height) == (WIDTH, HEIGHT)
    assert info.has_depth
    assert info.extra["rgb_topic"] == f"{COLOUR_TOPIC} (rgb8)"
    assert info.extra["depth_topic"] == f"{DEPTH_TOPIC} (16UC1)"
    assert {"name": COLOUR_TOPIC, "msgtype": IMAGE, "count": FRAMES} in info.extra["topics"]
    assert info.extra["counts"]["colour_without_depth"] == 1
    assert source.report["frames"] == 0  # nothing read yet

    frames = list(source)
    assert [f.index for f in frames] == list(range(FRAMES))
    for i, (frame, rgb, depth) in enumerate(
        zip(frames, colours(FRAMES), depths_mm(FRAMES), strict=True)
    ):
        assert frame.stamp_s == pytest.approx(i * PERIOD_NS / 1e9, abs=1e-9)
        np.testing.assert_array_equal(frame.colour, rgb)
        if i == 3:  # its depth is 100 ms off
            assert frame.depth is None
        else:
            assert frame.depth is not None and frame.depth.dtype == np.float32
            np.testing.assert_allclose(frame.depth, expected_metres(depth), rtol=1e-6)
        assert frame.gripper is not None
        closure = (gripper_positions()[i] - OPEN_M) / (CLOSED_M - OPEN_M)
        assert frame.gripper.left_closure == pytest.approx(closure)
        assert frame.gripper.right_closure == pytest.approx(closure)
    assert source.report["colour_without_depth"] == 1
    assert source.report["colour_without_gripper"] == 0
    assert source.report["frames"] == FRAMES
    assert source.report == info.extra["counts"]
    # Iterating again starts over and counts afresh.
    again = list(source)
    np.testing.assert_array_equal(again[-1].colour, frames[-1].colour)
    assert source.report["frames"] == FRAMES


def test_pairing_tolerance(tmp_path: Path) -> None:
    path = write_bag(tmp_path, "mcap", rgbd_records())
    tight = list(RosbagSource(path, tolerance_s=0.004))  # the 5 ms pair is lost too
    assert [f.depth is None for f in tight] == [False, False, True, True, False, False]
    wide = RosbagSource(path, tolerance_s=0.2)  # frame 3 takes the nearest depth
    assert all(f.depth is not None for f in wide)
    assert wide.report["colour_without_depth"] == 0


def test_gripper_given_range_clips(tmp_path: Path) -> None:
    path = write_bag(tmp_path, "ros1", rgbd_records())
    source = RosbagSource(
        path, gripper_topic=GRIPPER_TOPIC, gripper_open_m=0.03, gripper_closed_m=0.01
    )
    closures = [f.gripper.left_closure for f in source if f.gripper is not None]
    expected = [min(max((p - 0.03) / (0.01 - 0.03), 0.0), 1.0) for p in gripper_positions()]
    assert closures == pytest.approx(expected)
    assert closures[0] == 0.0 and closures[-1] == 1.0


def test_sqlite3_bgr8_mono8_padded_rows_32fc1(tmp_path: Path) -> None:
    rgb = colours(3)
    grey = [c[:, :, 1].copy() for c in rgb]
    rng = np.random.default_rng(3)
    depth_m = [rng.uniform(0.2, 3.0, (HEIGHT, WIDTH)).astype(np.float32) for _ in range(3)]
    depth_m[0][1, 1] = np.nan
    depth_m[0][1, 2] = 0.0
    depth_m[0][1, 3] = np.inf
    records = []
    for i in range(3):
        stamp = START_NS + i * PERIOD_NS
        bgr = rgb[i][:, :, ::-1]
        records += [
            Record("/cam/bgr", IMAGE, stamp, image(stamp, bgr, "bgr8", pad_bytes=5)),
            Record("/cam/mono", IMAGE, stamp + 1, image(stamp, grey[i], "mono8", pad_bytes=3)),
            Record("/cam/depth", IMAGE, stamp + 2, image(stamp, depth_m[i], "32FC1", pad_bytes=4)),
        ]
    path = write_bag(tmp_path, "sqlite3", records)

    source = RosbagSource(path, rgb_topic="/cam/bgr", depth_topic="/cam/depth")
    frames = list(source)
    assert len(frames) == 3
    for frame, expected_rgb, expected_depth in zip(frames, rgb, depth_m, strict=True):
        np.testing.assert_array_equal(frame.colour, expected_rgb)
        assert frame.depth is not None
        want = expected_depth.copy()
        want[~np.isfinite(want) | (want <= 0)] = np.nan
        np.testing.assert_array_equal(frame.depth, want)
    assert np.isnan(frames[0].depth[1, 1:4]).all()  # type: ignore[index]

    # The .db3 file inside the folder reads as the folder.
    db3 = next(path.glob("*.db3"))
    mono = list(RosbagSource(db3, rgb_topic="/cam/mono", depth_topic=""))
    for frame, expected_grey in zip(mono, grey, strict=True):
        assert frame.depth is None
        np.testing.assert_array_equal(frame.colour, np.repeat(expected_grey[:, :, None], 3, 2))


def test_mcap_compressed_png_colour_and_depth(tmp_path: Path) -> None:
    rgb = colours(3)
    depth = depths_mm(3)
    records = []
    for i in range(3):
        stamp = START_NS + i * PERIOD_NS
        ok, png = cv2.imencode(".png", np.ascontiguousarray(rgb[i][:, :, ::-1]))
        ok_depth, depth_png = cv2.imencode(".png", depth[i])
        assert ok and ok_depth
        records += [
            Record(COLOUR_TOPIC, IMAGE, stamp, image(stamp, rgb[i], "rgb8")),
            Record(
                f"{COLOUR_TOPIC}/compressed",
                COMPRESSED,
                stamp + 1,
                compressed(stamp, png.tobytes(), "rgb8; png compressed bgr8"),
            ),
            Record(
                "/camera/depth/image_raw/compressed",
                COMPRESSED,
                stamp + 2,
                compressed(stamp, depth_png.tobytes(), "16UC1; png compressed"),
            ),
            Record(GRIPPER_TOPIC, JOINTS, stamp + 3, joints(stamp, [0.01 * i])),
        ]
    path = write_bag(tmp_path, "mcap", records)

    auto = RosbagSource(path)  # a raw Image before its compressed copy
    assert auto.info.extra["rgb_topic"] == f"{COLOUR_TOPIC} (rgb8)"
    assert auto.info.extra["depth_topic"].startswith("/camera/depth/image_raw/compressed")

    source = RosbagSource(path, rgb_topic=f"{COLOUR_TOPIC}/compressed", gripper_topic=GRIPPER_TOPIC)
    frames = list(source)
    for i, frame in enumerate(frames):
        np.testing.assert_array_equal(frame.colour, rgb[i])  # PNG is lossless
        assert frame.depth is not None
        np.testing.assert_allclose(frame.depth, expected_metres(depth[i]), rtol=1e-6)
        assert frame.gripper is not None  # one joint drives both fingers
        # open = largest position seen (0.02), closed = smallest (0.0)
        assert frame.gripper.left_closure == pytest.approx(1.0 - i / 2)
        assert frame.gripper.right_closure == frame.gripper.left_closure


def test_report_counts_duplicates_gaps_and_unordered(tmp_path: Path) -> None:
    # Frame stamps in periods: 0, 1, 1 (duplicate), 2, 6 (gap: 3 frames dropped), 7, 8;
    # recorded with 8 before 7 (unordered header stamps).
    slots = [0, 1, 1, 2, 6, 8, 7]
    rgb = colours(len(slots))
    records = [
        Record(
            COLOUR_TOPIC,
            IMAGE,
            START_NS + n * PERIOD_NS,
            image(START_NS + slot * PERIOD_NS, rgb[n], "rgb8"),
        )
        for n, slot in enumerate(slots)
    ]
    path = write_bag(tmp_path, "ros1", records)
    source = RosbagSource(path)
    assert source.info.fps == pytest.approx(30.0, rel=1e-6)
    assert not source.info.has_depth
    frames = list(source)
    assert [round(f.stamp_s / (PERIOD_NS / 1e9)) for f in frames] == [0, 1, 1, 2, 6, 7, 8]
    np.testing.assert_array_equal(frames[5].colour, rgb[6])  # yielded in stamp order
    np.testing.assert_array_equal(frames[6].colour, rgb[5])
    assert source.report == {
        "frames": 7,
        "duplicate_stamps": 1,
        "unordered_stamps": 1,
        "gaps": 1,
        "dropped_frames": 3,
        "unstamped": 0,
    }
    # The counts grow while iterating.
    iterator = iter(source)
    next(iterator)
    assert source.report["frames"] == 1
    assert source.report["gaps"] == 0


def test_fps_given(tmp_path: Path) -> None:
    path = write_bag(tmp_path, "mcap", rgbd_records())
    assert RosbagSource(path, fps=15.0).info.fps == 15.0
    with pytest.raises(InputError, match="fps: expected a positive number"):
        RosbagSource(path, fps=0.0)
    with pytest.raises(InputError, match="tolerance_s"):
        RosbagSource(path, tolerance_s=-1.0)


def test_list_topics_and_image_topics(tmp_path: Path) -> None:
    path = write_bag(tmp_path, "ros1", rgbd_records())
    topics = list_topics(path)
    assert topics == [
        TopicInfo(DEPTH_TOPIC, IMAGE, FRAMES),
        TopicInfo(COLOUR_TOPIC, IMAGE, FRAMES),
        TopicInfo(GRIPPER_TOPIC, JOINTS, FRAMES),
    ]
    assert [t.name for t in image_topics(path)] == [DEPTH_TOPIC, COLOUR_TOPIC]


def test_wrong_topic_lists_the_topics(tmp_path: Path) -> None:
    path = write_bag(tmp_path, "sqlite3", rgbd_records())
    with pytest.raises(SourceError) as caught:
        RosbagSource(path, rgb_topic="/x")
    assert str(caught.value) == (
        f"topic /x not in {path}; topics: {DEPTH_TOPIC} (sensor_msgs/msg/Image, 6), "
        f"{COLOUR_TOPIC} (sensor_msgs/msg/Image, 6), "
        f"{GRIPPER_TOPIC} (sensor_msgs/msg/JointState, 6)"
    )
    with pytest.raises(
        SourceError,
        match="gripper_topic /camera/color/image_raw: expected sensor_msgs/msg/JointState",
    ):
        RosbagSource(path, gripper_topic=COLOUR_TOPIC)
    with pytest.raises(SourceError, match="rgb_topic .*: '16UC1' is depth"):
        RosbagSource(path, rgb_topic=DEPTH_TOPIC, depth_topic="")


def test_unsupported_encoding_names_topic_and_encoding(tmp_path: Path) -> None:
    nv21 = np.zeros((HEIGHT, WIDTH), dtype=np.uint8)
    records = [
        Record(
            "/cam/yuv",
            IMAGE,
            START_NS + i * PERIOD_NS,
            image(START_NS + i * PERIOD_NS, nv21, "nv21"),
        )
        for i in range(3)
    ]
    path = write_bag(tmp_path, "mcap", records)
    with pytest.raises(SourceError) as caught:
        RosbagSource(path, rgb_topic="/cam/yuv")
    message = str(caught.value)
    assert message.startswith(f"{path}: topic /cam/yuv: unsupported image encoding 'nv21'; ")
    assert "supported: rgb8, bgr8, rgba8, bgra8, mono8, mono16, " in message
    assert "bayer_grbg16 (colour), 16UC1" in message
    # Found by itself, it is not taken for a colour topic.
    with pytest.raises(SourceError, match="no colour image topic"):
        RosbagSource(path)


def test_depth_of_another_size_is_refused(tmp_path: Path) -> None:
    stamp = START_NS
    records = [
        Record(COLOUR_TOPIC, IMAGE, stamp, image(stamp, colours(1)[0], "rgb8")),
        Record(
            "/camera/depth/image_rect_raw",
            IMAGE,
            stamp + 1,
            image(stamp, np.ones((4, 4), np.uint16), "16UC1"),
        ),
    ]
    path = write_bag(tmp_path, "ros1", records)
    with pytest.raises(SourceError, match="is 4x4 but colour topic .* is 8x6"):
        RosbagSource(path, fps=30.0)
    assert RosbagSource(path, fps=30.0, depth_topic="").info.has_depth is False


def test_single_frame_needs_fps(tmp_path: Path) -> None:
    records = [Record(COLOUR_TOPIC, IMAGE, START_NS, image(START_NS, colours(1)[0], "rgb8"))]
    path = write_bag(tmp_path, "mcap", records)
    with pytest.raises(SourceError, match="cannot tell the frame rate .* pass fps="):
        RosbagSource(path)
    assert len(list(RosbagSource(path, fps=10.0))) == 1


@pytest.mark.parametrize("kind", ["ros1", "mcap", "sqlite3"])
def test_truncated_bag_is_one_source_error(tmp_path: Path, kind: str) -> None:
    path = write_bag(tmp_path, kind, rgbd_records())
    target = path if kind == "ros1" else next(p for p in path.iterdir() if p.suffix != ".yaml")
    data = target.read_bytes()
    target.write_bytes(data[: len(data) // 2])
    with pytest.raises(SourceError) as caught:
        RosbagSource(path)
    assert "\n" not in str(caught.value)
    assert str(caught.value).startswith(f"{path}: cannot read as a ROS bag: ")
    with pytest.raises(SourceError):
        list_topics(path)


def test_not_a_bag(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(SourceError, match="not a ROS bag"):
        RosbagSource(tmp_path / "notes.txt")
    with pytest.raises(SourceError, match="no such file or folder"):
        RosbagSource(tmp_path / "missing.bag")
    garbage = tmp_path / "garbage.bag"
    garbage.write_bytes(b"#ROSBAG V2.0\n" + bytes(100))
    with pytest.raises(SourceError, match="cannot read as a ROS bag"):
        RosbagSource(garbage)


# --------------------------------------------------------------------------- decoding


def test_image_from_message_big_endian_and_padding() -> None:
    store = get_typestore(Stores.ROS2_HUMBLE)
    depth = np.array([[1000, 0, 65535], [1, 2, 3]], dtype=np.uint16)
    msg = image(0, depth, "16UC1", pad_bytes=2, bigendian=True)(store)
    result = image_from_message(msg)  # type: ignore[arg-type]
    np.testing.assert_allclose(result, expected_metres(depth), rtol=1e-6)
    rgba = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4)
    for encoding, pixels, expected in [
        ("rgba8", rgba, rgba[:, :, :3]),
        ("bgra8", rgba, rgba[:, :, 2::-1]),
    ]:
        decoded = image_from_message(image(0, pixels, encoding, pad_bytes=1)(store))  # type: ignore[arg-type]
        np.testing.assert_array_equal(decoded, expected)


def test_image_from_message_errors() -> None:
    msg = SimpleNamespace(height=2, width=2, encoding="nv12", is_bigendian=0, step=4, data=b"")
    with pytest.raises(
        SourceError,
        match=r"topic /t: unsupported image encoding 'nv12'; "
        r"supported: rgb8",
    ):
        image_from_message(msg, topic="/t")
    short = SimpleNamespace(
        height=2, width=2, encoding="rgb8", is_bigendian=0, step=6, data=bytes(8)
    )
    with pytest.raises(SourceError, match="needs 12 bytes, got 8"):
        image_from_message(short)
    narrow = SimpleNamespace(
        height=2, width=2, encoding="rgb8", is_bigendian=0, step=5, data=bytes(12)
    )
    with pytest.raises(SourceError, match="step 5 is shorter than a row"):
        image_from_message(narrow)


def test_compressed_image_jpeg_and_errors() -> None:
    rgb = np.zeros((16, 16, 3), dtype=np.uint8)
    rgb[..., 0] = 200  # red
    ok, jpeg = cv2.imencode(".jpg", np.ascontiguousarray(rgb[:, :, ::-1]))
    assert ok
    decoded = compressed_image_from_message(SimpleNamespace(format="jpeg", data=jpeg.tobytes()))
    assert decoded.shape == (16, 16, 3)
    assert abs(int(decoded[..., 0].mean()) - 200) < 4 and decoded[..., 2].mean() < 4
    with pytest.raises(SourceError, match="unsupported compressed format 'tiff'"):
        compressed_image_from_message(SimpleNamespace(format="tiff", data=b"II*\x00"), topic="/c")
    with pytest.raises(SourceError, match="cannot decode 'png' image data"):
        compressed_image_from_message(SimpleNamespace(format="png", data=b"\x89PNG broken"))
    # image_transport's compressedDepth: a 12-byte header before a 16-bit PNG.
    depth = np.array([[500, 0], [1500, 2000]], dtype=np.uint16)
    ok, png = cv2.imencode(".png", depth)
    assert ok
    msg = SimpleNamespace(format="16UC1; compressedDepth png", data=bytes(12) + png.tobytes())
    result = compressed_image_from_message(msg)
    np.testing.assert_allclose(result, expected_metres(depth), rtol=1e-6)
    assert math.isnan(float(result[0, 1]))


@pytest.mark.parametrize("kind", KINDS)
def test_commands_read_bags(tmp_path: Path, kind: str) -> None:
    import subprocess
    import sys

    from gripsight.sources import SequenceSource, open_source

    path = write_bag(tmp_path, kind, rgbd_records())
    assert isinstance(open_source(path), RosbagSource)

    def gripsight(*args: object) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "gripsight", *map(str, args)],
            capture_output=True,
            text=True,
            timeout=300,
        )

    info = gripsight("info", path, "--count")
    assert info.returncode == 0, info.stderr
    assert f"{COLOUR_TOPIC} (sensor_msgs/msg/Image, {FRAMES})" in info.stdout or (
        COLOUR_TOPIC in info.stdout and "sensor_msgs/msg/Image" in info.stdout
    )
    assert "frames read" in info.stdout
    out = tmp_path / "seq"
    converted = gripsight("convert", path, out, "--gripper-topic", GRIPPER_TOPIC, "--quiet")
    assert converted.returncode == 0, converted.stderr
    back = list(SequenceSource(out))
    original = list(RosbagSource(path, gripper_topic=GRIPPER_TOPIC))
    assert len(back) == len(original) == FRAMES
    for a, b in zip(original, back, strict=True):
        assert np.array_equal(a.colour, b.colour)
        assert (a.depth is None) == (b.depth is None)
        if a.depth is not None and b.depth is not None:
            assert np.allclose(a.depth, b.depth, equal_nan=True, atol=5e-4)
        assert a.gripper is not None and b.gripper is not None
        assert a.gripper.left_closure == pytest.approx(b.gripper.left_closure, abs=1e-6)
    wrong = gripsight("slip", path, "--rgb-topic", "/nope", "--quiet")
    assert wrong.returncode == 1 and "/nope" in wrong.stderr and COLOUR_TOPIC in wrong.stderr
    slip = gripsight("slip", path, "--quiet")
    assert slip.returncode == 0, slip.stderr


# --------------------------------------------------------------------------- more encodings

ENC_HEIGHT, ENC_WIDTH = 12, 16  # even, and 6x8 blocks of one colour for the Bayer images
#: Block colours (RGB) of the Bayer test image: every channel differs between blocks.
BLOCKS = np.array([[[200, 100, 50], [30, 180, 90]], [[70, 20, 240], [150, 220, 10]]], np.uint8)
#: image_encodings: bayer_<order> names the 2x2 tile, row by row.
BAYER_TILES = {"rggb": "RGGB", "bggr": "BGGR", "gbrg": "GBRG", "grbg": "GRBG"}


def blocks_rgb() -> np.ndarray:
    return np.repeat(np.repeat(BLOCKS, ENC_HEIGHT // 2, axis=0), ENC_WIDTH // 2, axis=1)


def bayer_mosaic(rgb: np.ndarray, order: str) -> np.ndarray:
    channel = {"R": 0, "G": 1, "B": 2}
    mosaic = np.zeros(rgb.shape[:2], dtype=rgb.dtype)
    for k, letter in enumerate(BAYER_TILES[order]):
        dy, dx = divmod(k, 2)
        mosaic[dy::2, dx::2] = rgb[dy::2, dx::2, channel[letter]]
    return mosaic


def yuv422_pixels(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Y per pixel, U and V per pair of pixels (BT.601 limited-range values)."""
    rng = np.random.default_rng(seed)
    y = rng.integers(16, 236, (ENC_HEIGHT, ENC_WIDTH))
    u = rng.integers(16, 241, (ENC_HEIGHT, ENC_WIDTH // 2))
    v = rng.integers(16, 241, (ENC_HEIGHT, ENC_WIDTH // 2))
    return y, u, v


def rgb_of_yuv(y: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """BT.601 YCbCr (limited range) to RGB, the textbook coefficients."""
    u, v = np.repeat(u, 2, axis=1) - 128.0, np.repeat(v, 2, axis=1) - 128.0
    luma = 1.164 * (y - 16.0)
    rgb = np.stack([luma + 1.596 * v, luma - 0.813 * v - 0.391 * u, luma + 2.018 * u], -1)
    return np.clip(rgb, 0, 255)


def encoded_cases() -> dict[str, tuple[np.ndarray, np.ndarray, float, dict[str, Any]]]:
    """encoding -> (pixels to write, expected RGB, tolerance in levels, image() options)."""
    rng = np.random.default_rng(21)
    rgb = rng.integers(0, 256, (ENC_HEIGHT, ENC_WIDTH, 3), dtype=np.uint8)
    grey = rgb[:, :, 0]
    rgba = np.concatenate([rgb, np.full_like(rgb[:, :, :1], 9)], axis=2)
    wide = rgba.astype(np.uint16) * 257  # 16-bit values whose 8-bit scaling is exact
    cases: dict[str, tuple[np.ndarray, np.ndarray, float, dict[str, Any]]] = {
        "mono16": (wide[:, :, 0], np.repeat(grey[:, :, None], 3, 2), 1, {"bigendian": True}),
        "8UC1": (grey, np.repeat(grey[:, :, None], 3, 2), 0, {"pad_bytes": 3}),
        "8UC3": (rgb[:, :, ::-1], rgb, 0, {}),  # OpenCV's BGR order
        "rgb16": (wide[:, :, :3], rgb, 1, {}),
        "bgr16": (wide[:, :, 2::-1], rgb, 1, {"pad_bytes": 2}),
        "rgba16": (wide, rgb, 1, {}),
        "bgra16": (wide[:, :, [2, 1, 0, 3]], rgb, 1, {}),
    }
    for name, first in (("yuv422", "uv"), ("yuv422_yuy2", "y"), ("uyvy", "uv"), ("yuyv", "y")):
        y, u, v = yuv422_pixels(seed=len(name))
        chroma = np.empty((ENC_HEIGHT, ENC_WIDTH), dtype=np.int64)
        chroma[:, 0::2], chroma[:, 1::2] = u, v
        pair = (chroma, y) if first == "uv" else (y, chroma)  # UYVY or YUYV bytes
        pixels = np.stack(pair, axis=-1).astype(np.uint8)
        cases[name] = (pixels, rgb_of_yuv(y, u, v), 2, {"pad_bytes": 4})
    for order in BAYER_TILES:
        mosaic = bayer_mosaic(blocks_rgb(), order)
        cases[f"bayer_{order}8"] = (mosaic, blocks_rgb(), 1, {"pad_bytes": 1})
        cases[f"bayer_{order}16"] = (mosaic.astype(np.uint16) * 257, blocks_rgb(), 1, {})
    return cases


@pytest.fixture(scope="module")
def encodings_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    records = []
    for i in range(2):
        stamp = START_NS + i * PERIOD_NS
        for n, (name, (pixels, _, _, options)) in enumerate(encoded_cases().items()):
            records.append(
                Record(
                    f"/cam/{name}/image_raw",
                    IMAGE,
                    stamp + n,
                    image(stamp, pixels, name, **options),
                )
            )
    return write_bag(tmp_path_factory.mktemp("encodings"), "mcap", records)


def _bayer_interior() -> np.ndarray:
    """Pixels two or more away from a block border or the image edge."""
    inside = np.zeros((ENC_HEIGHT, ENC_WIDTH), dtype=bool)
    half_h, half_w = ENC_HEIGHT // 2, ENC_WIDTH // 2
    for by in range(2):
        for bx in range(2):
            inside[
                by * half_h + 2 : (by + 1) * half_h - 2, bx * half_w + 2 : (bx + 1) * half_w - 2
            ] = True
    return inside


@pytest.mark.parametrize("encoding", list(encoded_cases()))
def test_library_encodings_decode_to_rgb(encodings_bag: Path, encoding: str) -> None:
    _, expected, tolerance, _ = encoded_cases()[encoding]
    source = RosbagSource(encodings_bag, rgb_topic=f"/cam/{encoding}/image_raw", depth_topic="")
    assert source.info.extra["rgb_topic"] == f"/cam/{encoding}/image_raw ({encoding})"
    frames = list(source)
    assert len(frames) == 2
    for frame in frames:
        assert frame.colour.shape == (ENC_HEIGHT, ENC_WIDTH, 3)
        assert frame.colour.dtype == np.uint8
        got = frame.colour.astype(np.float64)
        if encoding.startswith("bayer_"):
            # demosaicing is exact inside a block of one colour, not across its border
            inside = _bayer_interior()
            np.testing.assert_allclose(got[inside], expected[inside], atol=tolerance)
        else:
            np.testing.assert_allclose(got, expected, atol=tolerance)


def test_yuv_topic_found_as_colour(encodings_bag: Path) -> None:
    colour_topics = RosbagSource(encodings_bag, rgb_topic="/cam/yuv422/image_raw").info
    assert colour_topics.extra["depth_topic"] == "none"
    assert colour_topics.width == ENC_WIDTH


def test_yuv422_of_odd_width_is_refused() -> None:
    msg = SimpleNamespace(
        height=1, width=3, encoding="yuv422", is_bigendian=0, step=6, data=bytes(6)
    )
    with pytest.raises(SourceError, match="topic /t: yuv422 image: expected an even width"):
        image_from_message(msg, topic="/t")


# --------------------------------------------------------------------------- camera info

INFO = "sensor_msgs/msg/CameraInfo"
K_MATRIX = [5.5, 0.0, 3.9, 0.0, 5.25, 2.8, 0.0, 0.0, 1.0]
P_MATRIX = [5.0, 0.0, 4.1, 0.0, 0.0, 5.1, 3.1, 0.0, 0.0, 0.0, 1.0, 0.0]


def camera_info(
    stamp_ns: int, *, width: int = WIDTH, height: int = HEIGHT, k: list[float] | None = None
) -> Build:
    def build(store: Any) -> object:
        cls = store.types[INFO]
        names = cls.__dataclass_fields__  # ROS 1 spells the matrices D, K, R, P
        big = "K" in names
        roi = store.types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        matrices = {
            "d": np.array([0.1, -0.05, 0.0, 0.0, 0.0]),
            "k": np.array(K_MATRIX if k is None else k, dtype=np.float64),
            "r": np.eye(3).reshape(-1),
            "p": np.array(P_MATRIX, dtype=np.float64),
        }
        return cls(
            header=_header(store, stamp_ns),
            height=height,
            width=width,
            distortion_model="plumb_bob",
            **{(key.upper() if big else key): value for key, value in matrices.items()},
            binning_x=0,
            binning_y=0,
            roi=roi,
        )

    return build


def with_camera_info(
    records: list[Record], topic: str = "/camera/color/camera_info", **options: Any
) -> list[Record]:
    infos = [
        Record(
            topic,
            INFO,
            START_NS + i * PERIOD_NS + 3,
            camera_info(START_NS + i * PERIOD_NS, **options),
        )
        for i in range(FRAMES)
    ]
    return sorted(records + infos, key=lambda r: r.record_ns)


@pytest.mark.parametrize("kind", KINDS)
def test_camera_info_beside_the_colour_topic_gives_intrinsics(tmp_path: Path, kind: str) -> None:
    path = write_bag(tmp_path, kind, with_camera_info(rgbd_records()))
    info = RosbagSource(path).info
    assert info.intrinsics == Intrinsics(WIDTH, HEIGHT, 5.5, 5.25, 3.9, 2.8)
    assert info.extra["camera_info_topic"] == (
        "/camera/color/camera_info (K; plumb_bob distortion not applied)"
    )
    assert RosbagSource(path, camera_info_topic="").info.intrinsics is None


def test_camera_info_of_a_compressed_or_rectified_topic(tmp_path: Path) -> None:
    rgb = colours(FRAMES)
    records = []
    for i in range(FRAMES):
        stamp = START_NS + i * PERIOD_NS
        ok, png = cv2.imencode(".png", np.ascontiguousarray(rgb[i][:, :, ::-1]))
        assert ok
        records.append(
            Record(
                "/cam/image_raw/compressed",
                COMPRESSED,
                stamp,
                compressed(stamp, png.tobytes(), "png"),
            )
        )
        records.append(
            Record("/cam/image_rect_color", IMAGE, stamp + 1, image(stamp, rgb[i], "rgb8"))
        )
    path = write_bag(tmp_path, "mcap", with_camera_info(records, "/cam/camera_info"))
    compressed_info = RosbagSource(path, rgb_topic="/cam/image_raw/compressed").info
    assert compressed_info.intrinsics == Intrinsics(WIDTH, HEIGHT, 5.5, 5.25, 3.9, 2.8)
    rectified = RosbagSource(path, rgb_topic="/cam/image_rect_color").info
    assert rectified.intrinsics == Intrinsics(WIDTH, HEIGHT, 5.0, 5.1, 4.1, 3.1)
    assert rectified.extra["camera_info_topic"] == "/cam/camera_info (P)"


def test_camera_info_of_another_size_is_not_used(tmp_path: Path) -> None:
    records = with_camera_info(rgbd_records(), width=2 * WIDTH, height=2 * HEIGHT)
    path = write_bag(tmp_path, "ros1", records)
    info = RosbagSource(path).info
    assert info.intrinsics is None
    assert info.extra["camera_info_note"] == (
        "/camera/color/camera_info not used: CameraInfo is 16x12 but the images are 8x6"
    )
    with pytest.raises(
        SourceError,
        match=(
            r"camera_info_topic /camera/color/camera_info: "
            r"CameraInfo is 16x12 but the images are 8x6"
        ),
    ):
        RosbagSource(path, camera_info_topic="/camera/color/camera_info")
    with pytest.raises(
        SourceError, match="camera_info_topic .*: expected sensor_msgs/msg/CameraInfo"
    ):
        RosbagSource(path, camera_info_topic=GRIPPER_TOPIC)


def test_uncalibrated_or_elsewhere_camera_info(tmp_path: Path) -> None:
    path = write_bag(tmp_path, "mcap", with_camera_info(rgbd_records(), k=[0.0] * 9))
    info = RosbagSource(path).info
    assert info.intrinsics is None and "not calibrated" in info.extra["camera_info_note"]
    other = write_bag(
        tmp_path / "other", "mcap", with_camera_info(rgbd_records(), "/left/camera_info")
    )
    elsewhere = RosbagSource(other).info
    assert elsewhere.intrinsics is None
    assert "CameraInfo topics: /left/camera_info" in elsewhere.extra["camera_info_note"]
    chosen = RosbagSource(other, camera_info_topic="/left/camera_info").info
    assert chosen.intrinsics is not None and chosen.intrinsics.fx == 5.5


def test_stamps_ns_keep_the_bag_time(tmp_path: Path) -> None:
    path = write_bag(tmp_path, "sqlite3", rgbd_records())
    source = RosbagSource(path)
    expected = [START_NS + i * PERIOD_NS for i in range(FRAMES)]
    assert source.stamps_ns.tolist() == expected
    assert source.info.extra["start_stamp_ns"] == START_NS


# --------------------------------------------------------------------------- gripper notes


def test_gripper_that_rises_as_it_closes(tmp_path: Path) -> None:
    # Robotiq-like finger joint: 0 rad open, 0.8 rad closed.
    records = [r for r in rgbd_records() if r.topic != GRIPPER_TOPIC]
    angles = [0.8 * i / (FRAMES - 1) for i in range(FRAMES)]
    records += [
        Record(
            GRIPPER_TOPIC,
            JOINTS,
            START_NS + i * PERIOD_NS + 2,
            joints(START_NS + i * PERIOD_NS, [a]),
        )
        for i, a in enumerate(angles)
    ]
    path = write_bag(tmp_path, "mcap", sorted(records, key=lambda r: r.record_ns))
    default = [
        f.gripper.left_closure
        for f in RosbagSource(path, gripper_topic=GRIPPER_TOPIC)
        if f.gripper is not None
    ]
    assert default[0] == 1.0 and default[-1] == 0.0  # the default reads it inverted
    given = RosbagSource(path, gripper_topic=GRIPPER_TOPIC, gripper_open_m=0.0)
    closures = [f.gripper.left_closure for f in given if f.gripper is not None]
    assert closures == pytest.approx([a / 0.8 for a in angles])


def test_gripper_notes_say_why_it_is_dropped(tmp_path: Path) -> None:
    records = [r for r in rgbd_records() if r.topic != GRIPPER_TOPIC]
    constant = records + [
        Record(
            GRIPPER_TOPIC,
            JOINTS,
            START_NS + i * PERIOD_NS + 2,
            joints(START_NS + i * PERIOD_NS, [0.04, 0.04]),
        )
        for i in range(FRAMES)
    ]
    path = write_bag(tmp_path, "mcap", sorted(constant, key=lambda r: r.record_ns))
    source = RosbagSource(path, gripper_topic=GRIPPER_TOPIC)
    assert source.info.extra["gripper_note"].startswith(
        f"positions constant at 0.04 on {GRIPPER_TOPIC}: closure unknown"
    )
    assert all(f.gripper is None for f in source)
    late = records + [
        Record(
            GRIPPER_TOPIC,
            JOINTS,
            START_NS + i * PERIOD_NS + 2,
            joints(START_NS + i * PERIOD_NS + 500_000_000 * (i + 1), [0.01 * i]),
        )
        for i in range(FRAMES)
    ]
    late_path = write_bag(tmp_path / "late", "mcap", sorted(late, key=lambda r: r.record_ns))
    note = RosbagSource(late_path, gripper_topic=GRIPPER_TOPIC).info.extra["gripper_note"]
    assert (
        note == f"no reading on {GRIPPER_TOPIC} within 0.02 s of a colour stamp "
        "(a wider pair tolerance may pair them)"
    )
