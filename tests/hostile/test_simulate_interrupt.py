"""``gripsight simulate --workers 2`` stopped with Ctrl-C, then run again.

Run as a user runs it: a real process in its own session, SIGINT sent to the whole
process group (what a terminal's Ctrl-C does) once the first trial is in place.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.optional import require

require("pybullet")

from gripsight.synthetic.physics.generate import (  # noqa: E402
    INCOMPLETE_FILE,
    SimulationParams,
    simulate_trial,
)
from gripsight.synthetic.physics.scenario import draw_trial  # noqa: E402

TRIALS = 8
ARGS = ["--trials", str(TRIALS), "--seed", "5", "--size", "64x48", "--duration-s", "2"]
PARAMS = SimulationParams(width=64, height=48, duration_s=2.0)
#: The files compared byte for byte with an uninterrupted run's.
COMPARED = ("sequence.json", "rgb/000040.png", "depth/000040.png", "labels.csv",
            "gripper.csv", "object_pose.csv")  # fmt: skip
NAMES = [f"trial-{i:04d}" for i in range(TRIALS)]


def _command(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "gripsight", "simulate", str(out), *ARGS, *extra, "--quiet"]


def _marker_lists_a_finished_trial(out: Path) -> bool:
    """The state to wait on: the run has recorded a finished trial in its marker (a trial
    folder appears under its final name a moment before the run records it)."""
    try:
        return bool(json.loads((out / INCOMPLETE_FILE).read_text())["finished"])
    except (FileNotFoundError, json.JSONDecodeError, KeyError):
        return False


def _interrupt_after_first_trial(out: Path) -> subprocess.CompletedProcess[str]:
    process = subprocess.Popen(
        _command(out, "--workers", "2"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    try:
        for _ in range(2400):  # up to 120 s: the first trial takes a few seconds
            if _marker_lists_a_finished_trial(out):
                break
            try:
                process.wait(timeout=0.05)
            except subprocess.TimeoutExpired:
                continue
            pytest.fail(f"the run ended before it was interrupted: {process.returncode}")
        else:
            pytest.fail("no trial was written within 120 s")
        os.killpg(process.pid, signal.SIGINT)
        stdout, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


def test_ctrl_c_leaves_an_unfinished_dataset_that_the_same_command_finishes(
    tmp_path: Path,
) -> None:
    out = tmp_path / "sim"
    stopped = _interrupt_after_first_trial(out)
    assert stopped.returncode == 130
    lines = stopped.stderr.splitlines()
    assert lines[0] == "gripsight: interrupted"
    assert any(f"{out / INCOMPLETE_FILE} lists the missing ones" in line for line in lines)
    assert f"gripsight: note: to finish it, run again: gripsight simulate {out} --trials 8 " \
        "--seed 5 --size 64x48 --camera wrist --duration-s 2 --fps 30" in lines
    assert "Traceback" not in stopped.stderr

    # Nothing says "complete": no trials.csv, and every folder under a final name is whole.
    assert not (out / "trials.csv").exists()
    finals = sorted(p.name for p in (out / "wrist").iterdir() if ".partial-" not in p.name)
    assert finals and all((out / "wrist" / name / "sequence.json").is_file() for name in finals)
    assert all((out / "wrist" / name / "simulation.json").is_file() for name in finals)
    marker = json.loads((out / INCOMPLETE_FILE).read_text())
    assert marker["stopped"] == "interrupted"
    finished = [row["trial"] for row in marker["finished"]]
    assert set(finished) <= set(finals) and finished
    assert marker["missing"] and sorted(finished + marker["missing"]) == NAMES

    # Other settings are refused in one line that says how to finish it.
    other = subprocess.run(
        [sys.executable, "-m", "gripsight", "simulate", str(out), "--trials", "3", "--quiet"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert other.returncode == 2
    assert other.stderr == (
        f"gripsight: error: {out}: an unfinished dataset of other settings; finish it with "
        f"`gripsight simulate {out} --trials 8 --seed 5 --size 64x48 --camera wrist "
        "--duration-s 2 --fps 30`, or pass --overwrite to start again\n"
    )

    # The same command finishes it, keeping what was finished.
    kept = {name: (out / "wrist" / name / "rgb/000040.png").stat().st_mtime_ns
            for name in finished}  # fmt: skip
    resumed = subprocess.run(_command(out), capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert not (out / INCOMPLETE_FILE).exists()
    assert sorted(p.name for p in (out / "wrist").iterdir()) == NAMES
    rows = (out / "trials.csv").read_text().splitlines()
    assert [row.split(",")[0] for row in rows[1:]] == NAMES
    for name, mtime_ns in kept.items():
        assert (out / "wrist" / name / "rgb/000040.png").stat().st_mtime_ns == mtime_ns

    # The same files as an uninterrupted run: one trial from before Ctrl-C, one after.
    for index in (NAMES.index(finished[0]), NAMES.index(marker["missing"][-1])):
        spec = draw_trial(5, index, duration_s=PARAMS.duration_s, fps=PARAMS.fps)
        reference = simulate_trial(spec, tmp_path / "reference", PARAMS).sequences[0]
        for name in COMPARED:
            written = out / "wrist" / spec.name / name
            assert written.read_bytes() == (reference / name).read_bytes(), written
