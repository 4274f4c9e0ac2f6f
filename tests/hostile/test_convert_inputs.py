"""`gripsight info` / `convert` on inputs meant to break them: bad numbers, options that
do not fit the source, sources that fail mid-way."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from gripsight.frames import Frame
from gripsight.sinks.sequence import SequenceWriter
from gripsight.sources import SequenceSource
from tests.optional import require


def gripsight(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gripsight", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
    )


def one_line(result: subprocess.CompletedProcess[str]) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("gripsight: error: ")
    return lines[0]


@pytest.fixture
def sequence(tmp_path: Path) -> Path:
    rng = np.random.default_rng(8)
    folder = tmp_path / "seq"
    with SequenceWriter(folder, fps=30.0) as writer:
        for i in range(3):
            writer.write(Frame(rng.integers(0, 256, (6, 8, 3), dtype=np.uint8), None, i / 30, i))
    return folder


def test_depth_scale_zero_is_a_usage_error(sequence: Path, tmp_path: Path) -> None:
    result = gripsight("convert", sequence, tmp_path / "out", "--depth-scale", "0")
    assert result.returncode == 2
    assert "--depth-scale: expected a positive number" in one_line(result)
    assert not (tmp_path / "out").exists()


def test_implausible_depth_scale_says_the_range(sequence: Path, tmp_path: Path) -> None:
    result = gripsight("convert", sequence, tmp_path / "out", "--depth-scale", "1e-9")
    assert result.returncode == 2
    line = one_line(result)
    assert "--depth-scale: 1e-09 m per unit is implausible; expected 1e-05 to 0.01" in line


def test_negative_pair_tolerance_is_a_usage_error(sequence: Path, tmp_path: Path) -> None:
    result = gripsight("convert", sequence, tmp_path / "out", "--pair-tolerance-s", "-1")
    assert result.returncode == 2
    assert "--pair-tolerance-s: expected a positive number of seconds, got -1" in one_line(result)


def test_bag_option_on_a_sequence_folder_names_the_option(sequence: Path) -> None:
    result = gripsight("info", sequence, "--rgb-topic", "X")
    assert result.returncode == 2
    assert one_line(result) == (
        f"gripsight: error: --rgb-topic: apply to ROS bags only; {sequence} is not one"
    )


def test_equal_gripper_positions_are_a_usage_error(sequence: Path) -> None:
    result = gripsight("info", sequence, "--gripper-open", "0.04", "--gripper-closed", "0.04")
    assert result.returncode == 2
    assert "--gripper-open and --gripper-closed: expected two positions" in one_line(result)


# --------------------------------------------------------------------------- lost work


def test_corrupt_bag_message_mid_way_leaves_no_sequence(tmp_path: Path) -> None:
    require("rosbags")
    from tests.sources.test_rosbag import (
        COLOUR_TOPIC,
        IMAGE,
        PERIOD_NS,
        START_NS,
        Record,
        colours,
        image,
        write_bag,
    )

    records = []
    for i, rgb in enumerate(colours(6)):
        stamp = START_NS + i * PERIOD_NS
        pixels = rgb if i != 3 else rgb[:2]  # frame 3: 2 rows where the header says 6
        build = image(stamp, pixels, "rgb8")

        def tall(store: object, build: object = build, short: bool = i == 3) -> object:
            msg = build(store)  # type: ignore[operator]
            if short:
                msg.height = 6
            return msg

        records.append(Record(COLOUR_TOPIC, IMAGE, stamp, tall))
    bag = write_bag(tmp_path, "mcap", records)
    out = tmp_path / "converted"
    result = gripsight("convert", bag, out, "--quiet")
    assert result.returncode == 1
    line = one_line(result)
    assert "message 3" in line and "needs 144 bytes, got 48" in line
    assert "the 3 frame(s) written before it are in " in line
    assert f"{out} was not written" in line
    assert not out.exists()
    (partial,) = [p for p in tmp_path.iterdir() if p.name.startswith("converted.partial-")]
    assert str(partial) in line
    assert len(list((partial / "rgb").iterdir())) == 3
    assert not (partial / "sequence.json").exists()


def test_truncated_video_keeps_the_old_sequence(sequence: Path, tmp_path: Path) -> None:
    video = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (32, 24))
    rng = np.random.default_rng(2)
    for _ in range(20):
        writer.write(rng.integers(0, 256, (24, 32, 3), dtype=np.uint8))
    writer.release()
    data = video.read_bytes()
    video.write_bytes(data[: len(data) // 2])
    before = json.loads((sequence / "sequence.json").read_text())
    result = gripsight("convert", video, sequence, "--overwrite", "--quiet")
    assert result.returncode == 1
    # FFmpeg itself may log the damage to stderr too; gripsight says it in one line
    (line,) = [text for text in result.stderr.splitlines() if text.startswith("gripsight:")]
    assert "truncated or corrupt" in line and "unfinished (no sequence.json)" in line
    assert json.loads((sequence / "sequence.json").read_text()) == before
    assert SequenceSource(sequence).info.frames == 3
