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

pytest.importorskip("rosbags")

from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from gripsight.errors import InputError, SourceError  # noqa: E402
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
    yuv = np.zeros((HEIGHT, WIDTH, 2), dtype=np.uint8)
    records = [
        Record(
            "/cam/yuv",
            IMAGE,
            START_NS + i * PERIOD_NS,
            image(START_NS + i * PERIOD_NS, yuv, "yuv422"),
        )
        for i in range(3)
    ]
    path = write_bag(tmp_path, "mcap", records)
    with pytest.raises(SourceError) as caught:
        RosbagSource(path, rgb_topic="/cam/yuv")
    message = str(caught.value)
    assert message.startswith(f"{path}: topic /cam/yuv: unsupported image encoding 'yuv422'; ")
    assert "supported: rgb8, bgr8, rgba8, bgra8, mono8 (colour), 16UC1" in message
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
    msg = SimpleNamespace(height=2, width=2, encoding="yuv422", is_bigendian=0, step=4, data=b"")
    with pytest.raises(
        SourceError,
        match=r"topic /t: unsupported image encoding 'yuv422'; "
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
