"""Outputs that cannot be written, and runs that stop half way.

Run as a user runs them: a real process, a full device (``/dev/full``), a folder where a
file is wanted, a recording with a corrupt frame in the middle.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import av
import pytest

from gripsight.events import SlipEvent
from gripsight.runner import run_slip
from gripsight.sinks.sequence import SequenceWriter, write_calibration_images
from gripsight.sources.sequence import SequenceSource
from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene
from gripsight.synthetic.head import (
    HeadScene,
    SyntheticHeadSource,
    render_calibration_images,
)
from gripsight.synthetic.tactile import SyntheticTactileSource, TactileScene

FRAMES = 10
SCENE = dataclasses.replace(
    demo_scene(), width=160, height=120, frames=FRAMES, grasp_close_frame=2,
    lift_start_frame=3, slip_onset_frame=5, slip_frames=4,
)  # fmt: skip


def gripsight(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gripsight", *map(str, args), "--quiet"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.fixture(scope="module")
def grasp_sequence(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("grasp") / "seq"
    source = SyntheticGraspSource(SCENE)
    with SequenceWriter(folder, fps=source.info.fps, intrinsics=source.info.intrinsics) as w:
        for frame in source:
            w.write(frame)
    return folder


@pytest.fixture(scope="module")
def head_sequence(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A camera on the robot's head, with the gripper's calibration images."""
    folder = tmp_path_factory.mktemp("head") / "seq"
    source = SyntheticHeadSource(HeadScene(width=160, height=120, frames=4, seed=3))
    with SequenceWriter(folder, fps=source.info.fps, camera=source.info.camera) as w:
        for frame in source:
            w.write(frame)
    write_calibration_images(folder, render_calibration_images(seed=3))
    return folder


@pytest.fixture(scope="module")
def tactile_sequence(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("tactile") / "seq"
    source = SyntheticTactileSource(TactileScene(frames=4, size_px=(120, 160), pitch_px=16))
    with SequenceWriter(folder, fps=source.info.fps) as w:
        for frame in source:
            w.write(frame)
    return folder


def _one_line(result: subprocess.CompletedProcess[str]) -> str:
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    return lines[0]


@pytest.mark.parametrize("option", ["--events", "--csv"])
@pytest.mark.parametrize("command", ["slip", "grasp", "watch", "tactile"])
def test_a_full_device_is_one_line_naming_it(
    command: str, option: str, grasp_sequence: Path, head_sequence: Path,
    tactile_sequence: Path,
) -> None:
    if command == "tactile" and option == "--csv":
        option = "--out"  # tactile's table
    sequence = {"slip": grasp_sequence, "tactile": tactile_sequence}.get(command, head_sequence)
    result = gripsight(command, sequence, option, "/dev/full")
    assert result.returncode == 1
    assert _one_line(result) == "gripsight: error: /dev/full: cannot write: No space left on device"


def test_a_folder_or_a_missing_folder_is_refused_before_any_work(tmp_path: Path) -> None:
    # The source does not exist: the output check comes first, and nothing is written.
    missing_source = tmp_path / "no-such-recording"
    cases = [
        (["--events", tmp_path], f"--events {tmp_path}: is a folder, expected a file name"),
        (["--csv", tmp_path / "nope" / "e.csv"],
         f"--csv {tmp_path / 'nope' / 'e.csv'}: cannot write there: folder "
         f"{tmp_path / 'nope'} does not exist"),
        (["--video", tmp_path], f"--video {tmp_path}: is a folder, expected a file name"),
        (["--rerun", tmp_path / "nope" / "r.rrd"],
         f"--rerun {tmp_path / 'nope' / 'r.rrd'}: cannot write there: folder "
         f"{tmp_path / 'nope'} does not exist"),
    ]  # fmt: skip
    for extra, message in cases:
        result = gripsight("slip", missing_source, "--csv", tmp_path / "ok.csv", *extra)
        assert result.returncode == 2, result.stderr
        assert _one_line(result) == f"gripsight: error: {message}"
        assert list(tmp_path.iterdir()) == []
    result = gripsight("demo", "--events", tmp_path)
    assert result.returncode == 2 and "is a folder" in _one_line(result)


def test_a_run_that_fails_half_way_leaves_partial_files_and_says_so(
    grasp_sequence: Path, tmp_path: Path
) -> None:
    broken = tmp_path / "broken"
    broken.mkdir()
    for entry in grasp_sequence.iterdir():
        (broken / entry.name).symlink_to(entry)
    (broken / "rgb").unlink()
    (broken / "rgb").mkdir()
    for png in sorted((grasp_sequence / "rgb").iterdir()):
        (broken / "rgb" / png.name).write_bytes(png.read_bytes())
    (broken / "rgb" / "000006.png").write_bytes(b"not a png")
    events, video = tmp_path / "e.jsonl", tmp_path / "v.mp4"
    result = gripsight("slip", broken, "--events", events, "--video", video)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert "Traceback" not in result.stderr
    assert lines[0].startswith("gripsight: error: ") and "000006.png" in lines[0]
    # Frames 0-5 were judged before the broken one; nothing under the final names.
    assert sorted(lines[1:]) == sorted(
        f"gripsight: note: {path}.partial: incomplete, 6 frames written before the run "
        f"stopped ({path} not written)"
        for path in (events, video)
    )
    assert not events.exists() and not video.exists()
    rows = [json.loads(line) for line in Path(f"{events}.partial").read_text().splitlines()]
    assert [r["frame"] for r in rows] == list(range(6))
    with av.open(f"{video}.partial", format="mp4") as kept:  # a playable video of 6 frames
        assert sum(1 for _ in kept.decode(video=0)) == 6


def test_ctrl_c_keeps_what_was_written_and_notes_how_far(
    grasp_sequence: Path, tmp_path: Path
) -> None:
    events, table = tmp_path / "e.jsonl", tmp_path / "e.csv"
    (tmp_path / "e.csv").write_text("an earlier run\n")

    def interrupt(event: SlipEvent) -> None:
        if event.frame == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as stopped:
        run_slip(SequenceSource(grasp_sequence), events_path=events, csv_path=table,
                 on_event=interrupt)  # fmt: skip
    assert not events.exists()
    assert table.read_text() == "an earlier run\n"  # left as it was
    assert sorted(stopped.value.__notes__) == sorted(
        f"{path}.partial: incomplete, 4 frames written before the run stopped "
        f"({path} not written)"
        for path in (events, table)
    )
    lines = Path(f"{events}.partial").read_text().splitlines()
    assert [json.loads(line)["frame"] for line in lines] == [0, 1, 2, 3]
    assert Path(f"{table}.partial").read_text().count("\n") == 5  # header and 4 rows


def test_a_complete_run_leaves_no_partial_files(grasp_sequence: Path, tmp_path: Path) -> None:
    events = tmp_path / "e.jsonl"
    events.write_text("an earlier run\n")
    result = gripsight("slip", grasp_sequence, "--events", events, "--csv", tmp_path / "e.csv")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.csv", "e.jsonl"]
    assert len(events.read_text().splitlines()) == FRAMES
