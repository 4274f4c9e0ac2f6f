"""`gripsight info` and `gripsight convert` on the source kinds that need no SDK."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gripsight.sources import SequenceSource, VideoSource, open_source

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
    assert result.returncode == 1 and "apply to ROS bags only" in result.stderr
    both = gripsight("info", tmp_path / "sample", "--realsense")
    assert both.returncode == 2 and "give no SOURCE" in both.stderr
    neither = gripsight("info")
    assert neither.returncode == 2 and "expected SOURCE" in neither.stderr
