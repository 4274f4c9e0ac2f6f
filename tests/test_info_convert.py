"""`gripsight info` and `gripsight convert` on the source kinds that need no SDK."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gripsight.sources import SequenceSource, VideoSource, open_source
from tests.optional import require

GELSIGHT_CLIP = (Path(__file__).resolve().parents[2] / "shared" / "data" / "tactile" / "gelsight"
                 / "glass_box" / "exp_num_1_camera_0")


def gripsight(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gripsight", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def fields(stdout: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for line in stdout.splitlines():
        key, _, value = line.partition("  ")
        out.setdefault(key.strip(), value.strip())
    return out


@pytest.mark.slow  # slow: the full demo sample is written, converted and read back (about 35 s)
def test_info_and_convert_of_the_demo_sample(tmp_path: Path) -> None:
    saved = gripsight("demo", "--save", tmp_path / "sample")
    assert saved.returncode == 0, saved.stderr
    info = gripsight("info", tmp_path / "sample", "--count")
    assert info.returncode == 0, info.stderr
    values = fields(info.stdout)
    assert values["kind"] == "SequenceSource" and values["frames"] == "150"
    assert values["depth"] == "yes" and values["frames read"] == "150"
    assert values["with depth"] == "150" and values["intrinsics"].startswith("640x480")
    converted = gripsight("convert", tmp_path / "sample", tmp_path / "copy", "--quiet",
                          "--depth-scale", "0.0001")
    assert converted.returncode == 0, converted.stderr
    a, b = SequenceSource(tmp_path / "sample"), SequenceSource(tmp_path / "copy")
    assert b.info.depth_scale == 0.0001 and b.info.label == a.info.label
    for fa, fb in zip(a, b, strict=True):
        assert np.array_equal(fa.colour, fb.colour)
        both = np.isfinite(fa.depth) & np.isfinite(fb.depth)
        assert np.array_equal(np.isfinite(fa.depth), np.isfinite(fb.depth))
        assert np.abs(fa.depth[both] - fb.depth[both]).max() <= 0.0005 + 1e-6
        assert fa.gripper == fb.gripper
    again = gripsight("convert", tmp_path / "sample", tmp_path / "copy")
    assert again.returncode == 2 and "--overwrite replaces it" in again.stderr


@pytest.mark.skipif(not GELSIGHT_CLIP.is_dir(), reason="shared/data not present")
def test_convert_a_video_file_cut_short(tmp_path: Path) -> None:
    video = GELSIGHT_CLIP / "rgb.avi"
    result = gripsight("convert", video, tmp_path / "seq", "--max-frames", "12", "--quiet")
    assert result.returncode == 0, result.stderr
    seq = open_source(tmp_path / "seq")
    frames = list(seq)
    assert len(frames) == 12 and seq.info.label.onset_frame is None
    original = [f for _, f in zip(range(12), VideoSource(video), strict=False)]
    # PNG is lossless: the decoded video frames come back unchanged
    assert all(np.array_equal(a.colour, b.colour) for a, b in zip(original, frames, strict=True))
    assert fields(gripsight("info", video).stdout)["kind"] == "VideoSource"


def test_bag_options_on_a_plain_source_are_refused(tmp_path: Path) -> None:
    gripsight("demo", "--save", tmp_path / "sample")
    result = gripsight("info", tmp_path / "sample", "--rgb-topic", "/camera/color")
    assert result.returncode == 2 and "--rgb-topic: apply to ROS bags only" in result.stderr
    both = gripsight("info", tmp_path / "sample", "--realsense")
    assert both.returncode == 2 and "give no SOURCE" in both.stderr
    neither = gripsight("info")
    assert neither.returncode == 2 and "expected SOURCE" in neither.stderr


def test_convert_a_bag_with_camera_info_stamps_and_a_rising_gripper(tmp_path: Path) -> None:
    require("rosbags")
    from tests.sources.test_rosbag import (
        GRIPPER_TOPIC,
        JOINTS,
        PERIOD_NS,
        START_NS,
        Record,
        joints,
        rgbd_records,
        with_camera_info,
        write_bag,
    )

    # A gripper joint that rises as it closes: 0.1 (open) to 0.6 (closed), in radians.
    records = [r for r in rgbd_records() if r.topic != GRIPPER_TOPIC]
    records += [
        Record(GRIPPER_TOPIC, JOINTS, START_NS + i * PERIOD_NS + 2,
               joints(START_NS + i * PERIOD_NS, [0.1 + 0.1 * i]))
        for i in range(6)
    ]
    bag = write_bag(tmp_path, "mcap", with_camera_info(sorted(records, key=lambda r: r.record_ns)))
    out = tmp_path / "seq"
    result = gripsight("convert", bag, out, "--quiet", "--gripper-topic", GRIPPER_TOPIC,
                       "--gripper-open", "0.1", "--gripper-closed", "0.6")
    assert result.returncode == 0, result.stderr
    summary = fields(result.stdout)
    assert summary["colour without depth"] == "1"  # the label no longer runs into its number
    assert summary["intrinsics"] == "8x6 fx 5.5 fy 5.25 cx 3.9 cy 2.8"
    assert summary["gripper"] == "6 of 6 frames"
    document = json.loads((out / "sequence.json").read_text())
    assert document["fps"] == 30.0
    assert document["intrinsics"] == {"width": 8, "height": 6, "fx": 5.5, "fy": 5.25,
                                      "cx": 3.9, "cy": 2.8}
    stamps = (out / "stamps.csv").read_text().splitlines()
    assert stamps[0] == "frame,stamp_s,stamp_ns"
    assert [int(row.split(",")[2]) for row in stamps[1:]] == [
        START_NS + i * PERIOD_NS for i in range(6)
    ]
    closures = [f.gripper.left_closure for f in SequenceSource(out) if f.gripper is not None]
    assert closures == pytest.approx([i / 5 for i in range(6)])
    # the vision path of `motion` takes its intrinsics from the bag
    motion = gripsight("motion", "--rgbd", bag, "--quiet")
    assert motion.returncode == 0, motion.stderr


def test_convert_says_why_the_gripper_is_dropped(tmp_path: Path) -> None:
    require("rosbags")
    from tests.sources.test_rosbag import (
        GRIPPER_TOPIC,
        JOINTS,
        PERIOD_NS,
        START_NS,
        Record,
        joints,
        rgbd_records,
        write_bag,
    )

    records = [r for r in rgbd_records() if r.topic != GRIPPER_TOPIC]
    records += [
        Record(GRIPPER_TOPIC, JOINTS, START_NS + i * PERIOD_NS + 2,
               joints(START_NS + i * PERIOD_NS, [0.04, 0.04]))
        for i in range(6)
    ]
    bag = write_bag(tmp_path, "ros1", sorted(records, key=lambda r: r.record_ns))
    result = gripsight("convert", bag, tmp_path / "seq", "--quiet", "--gripper-topic",
                       GRIPPER_TOPIC)
    assert result.returncode == 0, result.stderr
    assert fields(result.stdout)["gripper"] == (
        f"none written: positions constant at 0.04 on {GRIPPER_TOPIC}: closure unknown (give "
        "the open and closed positions: gripper_open_m and gripper_closed_m, --gripper-open "
        "and --gripper-closed)"
    )
    assert not (tmp_path / "seq" / "gripper.csv").exists()
    fixed = gripsight("convert", bag, tmp_path / "fixed", "--quiet", "--gripper-topic",
                      GRIPPER_TOPIC, "--gripper-open", "0.08")
    assert fields(fixed.stdout)["gripper"] == "6 of 6 frames"
