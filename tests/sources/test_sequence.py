from __future__ import annotations

import json
import re
import tracemalloc
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from gripsight.errors import InputError, SourceError
from gripsight.frames import Frame, GripperState, Intrinsics
from gripsight.sinks.sequence import SequenceWriter
from gripsight.sources.base import ObjectInfo, SequenceLabel
from gripsight.sources.sequence import SequenceSource

DEPTH_SCALE_M = 0.001
FPS = 15.0


def make_frames(count: int, *, height: int = 24, width: int = 32) -> list[Frame]:
    rng = np.random.default_rng(7)
    frames = []
    for index in range(count):
        colour = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
        depth: np.ndarray | None = rng.uniform(0.2, 2.0, size=(height, width)).astype(
            np.float32
        )
        assert depth is not None
        depth[index % height, :5] = np.nan
        if index == 2:
            depth = None
        gripper = GripperState(
            left_closure=0.1 * index,
            right_closure=0.05 * index + 0.01,
            object_mass_kg=0.25 if index % 2 == 0 else None,
        )
        labels = {"slipping": index % 2, "held": 1} if index != 3 else {}
        frames.append(
            Frame(
                colour=colour,
                depth=depth,
                stamp_s=100.0 + index / FPS + 0.0012345,
                index=index,
                gripper=gripper,
                labels=labels,
            )
        )
    return frames


def write_sequence(path: Path, frames: list[Frame], **kwargs: Any) -> Path:
    with SequenceWriter(path, fps=FPS, depth_scale=DEPTH_SCALE_M, **kwargs) as writer:
        for frame in frames:
            writer.write(frame)
    return path


def write_json(folder: Path, **fields: object) -> None:
    document = {"format": "gripsight-sequence/1", "fps": 30.0}
    document.update(fields)
    (folder / "sequence.json").write_text(json.dumps(document))


def escaped(path: Path) -> str:
    return re.escape(str(path))


def test_round_trip_is_exact(tmp_path: Path) -> None:
    frames = make_frames(5)
    intrinsics = Intrinsics(width=32, height=24, fx=30.0, fy=31.0, cx=16.0, cy=12.5)
    label = SequenceLabel(slip=True, onset_frame=3, held_at_end=False)
    obj = ObjectInfo(name="box", textured=True, transparent=False, compliant=None)
    folder = write_sequence(
        tmp_path / "seq",
        frames,
        intrinsics=intrinsics,
        camera="external",
        label=label,
        object=obj,
    )
    source = SequenceSource(folder)

    assert source.info.fps == FPS
    assert source.info.frames == 5
    assert source.info.has_depth
    assert source.info.depth_scale == DEPTH_SCALE_M
    assert source.info.intrinsics == intrinsics
    assert source.info.camera == "external"
    assert source.info.label == label
    assert source.info.object == obj
    assert source.info.path == folder

    read = list(source)
    assert [frame.index for frame in read] == [0, 1, 2, 3, 4]
    for original, copy in zip(frames, read, strict=True):
        np.testing.assert_array_equal(copy.colour, original.colour)
        assert copy.colour.dtype == np.uint8
        if original.depth is None:
            assert copy.depth is None
        else:
            assert copy.depth is not None
            assert copy.depth.dtype == np.float32
            np.testing.assert_array_equal(np.isnan(copy.depth), np.isnan(original.depth))
            valid = ~np.isnan(original.depth)
            error_m = np.abs(copy.depth[valid] - original.depth[valid])
            assert error_m.max() <= DEPTH_SCALE_M / 2 + 1e-6
        assert copy.gripper == original.gripper
        assert copy.stamp_s == original.stamp_s
        assert copy.labels == original.labels


def test_layout_matches_spec(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(3))
    assert sorted(p.name for p in (folder / "rgb").iterdir()) == [
        "000000.png",
        "000001.png",
        "000002.png",
    ]
    # Frame 2 has no depth, so no depth file is written for it.
    assert sorted(p.name for p in (folder / "depth").iterdir()) == ["000000.png", "000001.png"]
    raw = cv2.imread(str(folder / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    assert raw is not None and raw.dtype == np.uint16 and raw.ndim == 2
    document = json.loads((folder / "sequence.json").read_text())
    assert document["format"] == "gripsight-sequence/1"
    assert document["frames"] == 3
    assert document["camera"] == "eye-in-hand"
    header = (folder / "gripper.csv").read_text().splitlines()[0]
    assert header == "frame,stamp_s,left_closure,right_closure,object_mass_kg"
    assert (folder / "labels.csv").read_text().splitlines()[0] == "frame,slipping,held"


def test_optional_files_are_optional(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    frames = [
        Frame(
            colour=rng.integers(0, 256, size=(8, 10, 3), dtype=np.uint8),
            depth=None,
            stamp_s=0.0,
            index=i,
        )
        for i in range(3)
    ]
    folder = write_sequence(tmp_path / "plain", frames)
    assert not (folder / "depth").exists()
    assert not (folder / "gripper.csv").exists()
    assert not (folder / "labels.csv").exists()
    source = SequenceSource(folder)
    assert not source.info.has_depth
    read = list(source)
    assert [frame.stamp_s for frame in read] == [0.0, 1 / FPS, 2 / FPS]
    assert all(frame.gripper is None and frame.labels == {} for frame in read)
    assert all(frame.depth is None for frame in read)


def test_depth_zero_reads_as_nan_and_scale_applies(tmp_path: Path) -> None:
    folder = tmp_path / "seq"
    (folder / "rgb").mkdir(parents=True)
    (folder / "depth").mkdir()
    cv2.imwrite(str(folder / "rgb" / "000000.png"), np.zeros((4, 5, 3), np.uint8))
    raw = np.array([[0, 1, 2, 3, 65535]] * 4, dtype=np.uint16)
    cv2.imwrite(str(folder / "depth" / "000000.png"), raw)
    write_json(folder, depth_scale=0.5)
    (frame,) = list(SequenceSource(folder))
    assert frame.depth is not None
    assert np.isnan(frame.depth[:, 0]).all()
    np.testing.assert_allclose(frame.depth[0, 1:], [0.5, 1.0, 1.5, 32767.5])


def test_iterating_twice_restarts(tmp_path: Path) -> None:
    source = SequenceSource(write_sequence(tmp_path / "seq", make_frames(3)))
    first = [frame.colour for frame in source]
    second = [frame.colour for frame in source]
    assert len(first) == len(second) == 3
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


def test_missing_depth_frame_is_none(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(3))
    (folder / "depth" / "000001.png").unlink()
    depths = [frame.depth for frame in SequenceSource(folder)]
    assert depths[0] is not None
    assert depths[1] is None
    assert depths[2] is None


def test_jpg_colour_frames(tmp_path: Path) -> None:
    folder = tmp_path / "seq"
    (folder / "rgb").mkdir(parents=True)
    bgr = np.zeros((16, 16, 3), np.uint8)
    bgr[..., 2] = 200  # red in BGR order
    for index in range(2):
        cv2.imwrite(str(folder / "rgb" / f"{index:06d}.jpg"), bgr)
    write_json(folder)
    frames = list(SequenceSource(folder))
    assert len(frames) == 2
    mean_rgb = frames[0].colour.reshape(-1, 3).mean(axis=0)
    assert mean_rgb[0] > 180 and mean_rgb[1] < 20 and mean_rgb[2] < 20


def write_video(path: Path, colours: list[np.ndarray], fourcc: str = "mp4v") -> None:
    height, width = colours[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*fourcc), 30.0, (width, height))
    assert writer.isOpened()
    for colour in colours:
        writer.write(np.ascontiguousarray(colour[:, :, ::-1]))
    writer.release()


def smooth_colours(count: int, height: int = 48, width: int = 64) -> list[np.ndarray]:
    y, x = np.mgrid[0:height, 0:width]
    colours = []
    for index in range(count):
        colour = np.stack(
            [
                (x * 3 + index * 4) % 256,
                (y * 4 + index * 2) % 256,
                np.full_like(x, 40 + index * 5),
            ],
            axis=-1,
        ).astype(np.uint8)
        colours.append(colour)
    return colours


def test_rgb_mp4_variant(tmp_path: Path) -> None:
    folder = tmp_path / "seq"
    folder.mkdir()
    colours = smooth_colours(12)
    write_video(folder / "rgb.mp4", colours)
    write_json(folder, frames=12, camera="external")
    source = SequenceSource(folder)
    assert source.info.frames == 12
    assert (source.info.width, source.info.height) == (64, 48)
    assert source.info.camera == "external"
    frames = list(source)
    assert len(frames) == 12
    for colour, frame in zip(colours, frames, strict=True):
        assert frame.colour.shape == colour.shape
        error = np.abs(frame.colour.astype(np.int16) - colour.astype(np.int16))
        assert error.mean() < 12.0
    # Channel order survives: blue is the near-constant channel.
    assert abs(float(frames[0].colour[..., 2].mean()) - 40.0) < 8.0


def test_truncated_mp4_in_sequence(tmp_path: Path) -> None:
    folder = tmp_path / "seq"
    folder.mkdir()
    video = folder / "rgb.mp4"
    write_video(video, smooth_colours(30))
    data = video.read_bytes()
    video.write_bytes(data[: len(data) // 2])
    write_json(folder, frames=30)
    with pytest.raises(SourceError, match=escaped(video)):
        list(SequenceSource(folder))


def test_video_shorter_than_frames_fails_where_it_ends(tmp_path: Path) -> None:
    folder = tmp_path / "seq"
    folder.mkdir()
    video = folder / "rgb.avi"
    write_video(video, smooth_colours(10), fourcc="MJPG")
    write_json(folder, frames=12)
    source = SequenceSource(folder)
    read = 0
    with pytest.raises(SourceError, match=escaped(video) + ".*ends after 10 frames, expected 12"):
        for _ in source:
            read += 1
    assert read == 10


@pytest.mark.parametrize(
    ("document", "message"),
    [
        ({"format": "gripsight-sequence/1"}, "missing required field 'fps'"),
        ({"format": "gripsight-sequence/1", "fps": 0}, "fps: expected a number > 0"),
        ({"format": "gripsight-sequence/1", "fps": "30"}, "fps: expected a number > 0"),
        ({"fps": 30}, "missing required field 'format'"),
        ({"format": "gripsight-sequence/2", "fps": 30}, "format: expected 'gripsight-sequence/1'"),
        (
            {"format": "gripsight-sequence/1", "fps": 30, "camera": "wrist"},
            "camera: expected one of",
        ),
        (
            {"format": "gripsight-sequence/1", "fps": 30, "depth_scale": -1},
            "depth_scale: expected a number > 0",
        ),
        (
            {"format": "gripsight-sequence/1", "fps": 30, "intrinsics": {"width": 4}},
            "intrinsics: expected keys",
        ),
        (
            {"format": "gripsight-sequence/1", "fps": 30, "label": {"slip": "yes"}},
            "label.slip: expected true, false or null",
        ),
        ([1, 2], "expected a JSON object"),
    ],
)
def test_bad_sequence_json(tmp_path: Path, document: object, message: str) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(1))
    json_path = folder / "sequence.json"
    json_path.write_text(json.dumps(document))
    with pytest.raises(SourceError, match=escaped(json_path) + ": " + re.escape(message)):
        SequenceSource(folder)


def test_invalid_json(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(1))
    json_path = folder / "sequence.json"
    json_path.write_text('{"format": "gripsight-sequence/1", "fps": 30,')
    with pytest.raises(SourceError, match=escaped(json_path) + ": invalid JSON at line 1"):
        SequenceSource(folder)


def test_missing_sequence_json(tmp_path: Path) -> None:
    folder = tmp_path / "seq"
    folder.mkdir()
    with pytest.raises(SourceError, match=escaped(folder / "sequence.json")):
        SequenceSource(folder)


def test_colour_depth_size_mismatch(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(2))
    depth_path = folder / "depth" / "000001.png"
    cv2.imwrite(str(depth_path), np.full((12, 16), 500, np.uint16))
    source = SequenceSource(folder)
    with pytest.raises(SourceError, match=escaped(depth_path) + ".*expected size 32x24.*got 16x12"):
        list(source)


def test_corrupt_colour_png(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(3))
    bad = folder / "rgb" / "000001.png"
    bad.write_bytes(np.random.default_rng(11).bytes(500))
    source = SequenceSource(folder)  # images are read lazily
    read = 0
    with pytest.raises(SourceError, match=escaped(bad) + ": cannot decode"):
        for _ in source:
            read += 1
    assert read == 1


def test_corrupt_depth_png(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(2))
    bad = folder / "depth" / "000000.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + np.random.default_rng(12).bytes(200))
    with pytest.raises(SourceError, match=escaped(bad)):
        list(SequenceSource(folder))


def test_eight_bit_depth_rejected(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(1))
    bad = folder / "depth" / "000000.png"
    cv2.imwrite(str(bad), np.full((24, 32), 7, np.uint8))
    with pytest.raises(SourceError, match=escaped(bad) + ".*16-bit single-channel.*got uint8"):
        list(SequenceSource(folder))


def test_three_channel_depth_rejected(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(1))
    bad = folder / "depth" / "000000.png"
    cv2.imwrite(str(bad), np.full((24, 32, 3), 700, np.uint16))
    with pytest.raises(SourceError, match=escaped(bad) + ".*got uint16 with 3 channels"):
        list(SequenceSource(folder))


def test_empty_rgb_folder(tmp_path: Path) -> None:
    folder = tmp_path / "seq"
    (folder / "rgb").mkdir(parents=True)
    write_json(folder)
    with pytest.raises(SourceError, match=escaped(folder / "rgb") + ": .*found none"):
        SequenceSource(folder)


def test_no_colour_at_all(tmp_path: Path) -> None:
    folder = tmp_path / "seq"
    folder.mkdir()
    write_json(folder)
    with pytest.raises(SourceError, match=escaped(folder) + ": expected colour frames"):
        SequenceSource(folder)


def test_missing_rgb_frame(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(4))
    (folder / "rgb" / "000002.png").unlink()
    with pytest.raises(SourceError, match=escaped(folder / "rgb") + ".*starting at 000002"):
        SequenceSource(folder)


def test_gripper_csv_bad_header(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(2))
    csv_path = folder / "gripper.csv"
    csv_path.write_text("frame,time,left,right\n0,0.0,0.1,0.1\n")
    with pytest.raises(SourceError, match=escaped(csv_path) + ": expected header frame,stamp_s"):
        SequenceSource(folder)


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("0,abc,0.1,0.2", "line 2: stamp_s: expected a number, got 'abc'"),
        ("0,0.0,0.1", "line 2: expected 4 values"),
        ("7,0.0,0.1,0.2", "line 2: frame: expected 0 to 1, got 7"),
        ("0,0.0,1.5,0.2", "line 2: gripper: expected left_closure in [0, 1]"),
    ],
)
def test_gripper_csv_bad_row(tmp_path: Path, row: str, message: str) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(2))
    csv_path = folder / "gripper.csv"
    csv_path.write_text(f"frame,stamp_s,left_closure,right_closure\n{row}\n")
    with pytest.raises(SourceError, match=escaped(csv_path) + ": " + re.escape(message)):
        SequenceSource(folder)


def test_labels_csv_errors(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(2))
    csv_path = folder / "labels.csv"
    csv_path.write_text("frame,slipping,colour\n0,1,2\n")
    with pytest.raises(SourceError, match=escaped(csv_path) + ": expected header frame"):
        SequenceSource(folder)
    csv_path.write_text("frame,slipping\n0,2\n")
    message = ": line 2: slipping: expected 0 or 1"
    with pytest.raises(SourceError, match=escaped(csv_path) + message):
        SequenceSource(folder)


def test_labels_subset_of_columns(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(3))
    (folder / "labels.csv").write_text("frame,held\n1,1\n")
    labels = [frame.labels for frame in SequenceSource(folder)]
    assert labels == [{}, {"held": 1}, {}]


def test_unknown_json_keys_land_in_extra(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(1))
    json_path = folder / "sequence.json"
    document = json.loads(json_path.read_text())
    document["robot"] = "arm-7"
    json_path.write_text(json.dumps(document))
    assert SequenceSource(folder).info.extra == {"robot": "arm-7"}


def test_writer_refuses_non_empty_folder_and_bad_frames(tmp_path: Path) -> None:
    folder = write_sequence(tmp_path / "seq", make_frames(2))
    with pytest.raises(InputError, match="overwrite=True"):
        SequenceWriter(folder, fps=FPS)
    with SequenceWriter(folder, fps=FPS, overwrite=True) as writer:
        writer.write(make_frames(1)[0])
        with pytest.raises(InputError, match="expected size 32x24"):
            writer.write(Frame(np.zeros((5, 5, 3), np.uint8), None, 0.0, 1))
        with pytest.raises(InputError, match="labels"):
            writer.write(
                Frame(np.zeros((24, 32, 3), np.uint8), None, 0.0, 1, labels={"spin": 1})
            )
    assert SequenceSource(folder).info.frames == 1
    assert not (folder / "rgb" / "000001.png").exists()
    with pytest.raises(InputError, match="fps"):
        SequenceWriter(tmp_path / "other", fps=0.0)


def test_depth_out_of_range_is_written_as_no_reading(tmp_path: Path) -> None:
    depth = np.array([[0.5, -1.0, 100.0, np.inf, np.nan, 0.0001]], dtype=np.float32)
    frame = Frame(np.zeros((1, 6, 3), np.uint8), depth, 0.0, 0)
    folder = write_sequence(tmp_path / "seq", [frame])
    (read,) = list(SequenceSource(folder))
    assert read.depth is not None
    assert read.depth[0, 0] == pytest.approx(0.5, abs=DEPTH_SCALE_M / 2)
    assert np.isnan(read.depth[0, 1:]).all()


def test_streaming_does_not_hold_frames(tmp_path: Path) -> None:
    frames_count, height, width = 200, 48, 64
    folder = tmp_path / "long"
    rng = np.random.default_rng(5)
    colour = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    depth = rng.uniform(0.3, 1.0, size=(height, width)).astype(np.float32)
    with SequenceWriter(folder, fps=30.0) as writer:
        for index in range(frames_count):
            writer.write(Frame(colour, depth, index / 30.0, index))
    source = SequenceSource(folder)
    bytes_per_frame = colour.nbytes + depth.nbytes
    bound = 50 * bytes_per_frame  # a list of all frames holds 200 of them

    tracemalloc.start()
    try:
        count = 0
        for frame in source:
            count += frame.index >= 0
        _, streaming_peak = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        held = list(source)
        _, list_peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert count == frames_count
    assert len(held) == frames_count
    # The control: holding every frame does exceed the bound, so the bound can fail.
    assert list_peak > bound
    assert streaming_peak < bound
