"""The command line, run as a user runs it: a real process, its output and exit status."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


def gripsight(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gripsight", *map(str, args)],
        capture_output=True, text=True, cwd=cwd, timeout=600,
    )


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess[str], Path]:
    out = tmp_path_factory.mktemp("demo")
    # A sequence saved before, with a frame the new one does not have: --overwrite
    # replaces it.
    (out / "sample" / "rgb").mkdir(parents=True)
    (out / "sample" / "rgb" / "000999.png").write_bytes(b"an old frame")
    (out / "sample" / "sequence.json").write_text('{"format": "gripsight-sequence/1"}')
    result = gripsight("demo", "--events", out / "e.jsonl", "--csv", out / "e.csv",
                       "--video", out / "demo.mp4", "--save", out / "sample", "--overwrite")
    return result, out


def test_demo_finds_the_slip_of_its_sample(demo: tuple[subprocess.CompletedProcess[str], Path]
                                           ) -> None:
    result, out = demo
    assert result.returncode == 0, result.stderr
    lines = {line[:18].strip(): line[18:].strip() for line in result.stdout.splitlines()}
    onset = int(lines["slip starts at"].split()[1])
    first = int(lines["first slip frame"].split()[0])
    assert 0 <= first - onset <= 3
    events = [json.loads(line) for line in (out / "e.jsonl").read_text().splitlines()]
    assert len(events) == 150
    # No slip during the lift off the table, before the onset.
    assert not any(e["slip"] for e in events[:onset])
    # 0.75 mm a frame: past 2 mm on two frames in a row by the third frame.
    assert events[onset + 3]["slip"]
    assert 60 < events[onset + 3]["direction_deg"] < 120  # it slips down
    assert (out / "e.csv").read_text().count("\n") == 151


def test_demo_video_is_h264_with_every_frame(demo: tuple[subprocess.CompletedProcess[str], Path]
                                            ) -> None:
    import av
    import cv2

    _, out = demo
    with av.open(str(out / "demo.mp4")) as video:
        stream = video.streams.video[0]
        assert stream.codec_context.name == "h264"  # what browsers play
        assert (stream.width, stream.height) == (1280, 480)  # frame beside its flow panel
        assert sum(1 for _ in video.decode(stream)) == 150
    cap = cv2.VideoCapture(str(out / "demo.mp4"))  # OpenCV reads it too
    ok, image = cap.read()
    assert ok and image.shape == (480, 1280, 3)
    assert not (out / "demo.mp4.partial").exists()


def test_saved_sample_replays_the_demo_exactly(demo: tuple[subprocess.CompletedProcess[str], Path]
                                              ) -> None:
    result, out = demo
    events = [json.loads(line) for line in (out / "e.jsonl").read_text().splitlines()]
    sample = out / "sample"
    config = sample / "gripsight.toml"
    command = f"gripsight slip {sample} --config {config}"
    assert f"(the same result: {command})" in result.stdout
    assert not (sample / "rgb" / "000999.png").exists()  # the old sequence was replaced
    # The demo's configuration (its finger calibration included) saved beside the
    # frames: the replay finds the same slip on every frame.
    replay = gripsight("slip", sample, "--config", config, "--events", out / "replay.jsonl")
    assert replay.returncode == 0, replay.stderr
    again = [json.loads(line) for line in (out / "replay.jsonl").read_text().splitlines()]
    assert [e["slip"] for e in again] == [e["slip"] for e in events]
    demo_lines = {line[:18].strip(): line[18:].strip() for line in result.stdout.splitlines()}
    lines = {line[:18].strip(): line[18:].strip() for line in replay.stdout.splitlines()}
    assert lines["frames"] == "150"
    assert lines["slip frames"] == demo_lines["slip frames"]
    assert lines["first slip frame"] == demo_lines["first slip frame"]


def test_demo_refuses_to_save_into_a_folder_with_files(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    result = gripsight("demo", "--save", tmp_path)
    assert result.returncode == 2
    assert result.stderr == (
        f"gripsight: error: --save {tmp_path}: the folder is not empty; give a new or empty "
        "folder, or --overwrite to replace a sequence saved there\n"
    )
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_help_answers(tmp_path: Path) -> None:
    for args in (["--help"], ["slip", "--help"], ["demo", "--help"], ["config", "show", "--help"]):
        result = gripsight(*args)
        assert result.returncode == 0
        assert "usage: gripsight" in result.stdout
    assert "--set" in gripsight("slip", "--help").stdout


def test_config_show_reads_back(tmp_path: Path) -> None:
    shown = gripsight("config", "show", "--set", "slip.threshold_px=1.75")
    assert shown.returncode == 0
    path = tmp_path / "c.toml"
    path.write_text(shown.stdout)
    again = gripsight("config", "show", "--config", path)
    assert again.stdout == shown.stdout
    assert "threshold_px = 1.75" in again.stdout


def test_paper_flag_shows_the_published_pipeline() -> None:
    import tomllib

    default = tomllib.loads(gripsight("config", "show").stdout)["slip"]
    paper = tomllib.loads(gripsight("config", "show", "--paper").stdout)["slip"]
    assert default["flow"]["crop_to_mask"] is True
    assert paper["flow"]["crop_to_mask"] is False
    assert paper["flow"]["method"] == "farneback" and paper["flow"]["scale"] == 1.0
    assert paper["early_stop"] is False
    assert paper["background"]["missing_depth"] == "invalid"
    # Values S0 gives are the same in both.
    assert paper["layers"] == default["layers"] and paper["majority"] == default["majority"]


@pytest.mark.parametrize(
    "args, code, needle",
    [
        (["slip", "does/not/exist"], 1, "does/not/exist: no such file or folder"),
        (["config", "show", "--set", "slip.threshold_px=abc"], 2, "slip.threshold_px"),
        (["config", "show", "--config", "nope.toml"], 2, "nope.toml"),
        (["slip"], 2, "SOURCE"),
        ([], 2, "usage"),
    ],
)
def test_errors_are_one_line_with_exit_status(
    args: list[str], code: int, needle: str, tmp_path: Path
) -> None:
    result = gripsight(*args, cwd=tmp_path)
    assert result.returncode == code
    assert needle in result.stderr
    if code == 1 or "--set" in args or "--config" in args:
        assert len(result.stderr.strip().splitlines()) == 1
        assert "Traceback" not in result.stderr


def test_unreadable_data_exits_1_and_debug_shows_traceback(tmp_path: Path) -> None:
    seq = tmp_path / "seq"
    (seq / "rgb").mkdir(parents=True)
    (seq / "sequence.json").write_text('{"format": "gripsight-sequence/1", "fps": 30}')
    (seq / "rgb" / "000000.png").write_bytes(b"not a png at all")
    result = gripsight("slip", seq)
    assert result.returncode == 1
    assert "000000.png" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    for args in (["--debug", "slip", seq], ["slip", seq, "--debug"]):
        debug = gripsight(*args)
        assert debug.returncode == 1 and "Traceback" in debug.stderr
