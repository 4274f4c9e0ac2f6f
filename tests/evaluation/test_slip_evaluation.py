from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gripsight.config import Config, SlipParams
from gripsight.errors import SourceError
from gripsight.evaluation.execute import find_sequences, run_dataset
from gripsight.evaluation.metrics import Confusion, objective_value
from gripsight.evaluation.slip import (
    SequenceRun,
    Skipped,
    candidate_thresholds,
    confusions,
    grasp_start_frame,
    optimize_threshold,
    predict,
    summarise,
)

from .conftest import CASES

GELSIGHT = Path(__file__).resolve().parents[3] / "shared" / "data" / "tactile" / "gelsight"


def fake_run(name: str, label: bool, scores: list[float], *, textured: bool | None = True,
             start: int = 0, onset: int | None = None) -> SequenceRun:
    return SequenceRun(name, name, label, onset, textured, 30.0, start, tuple(scores), 0.0)


def test_grasp_start_from_closure() -> None:
    # The first frame from which the closure stays within 2 % of its rise for 3 readings.
    assert grasp_start_frame([0.2, 0.3, 0.6, 0.79, 0.8, 0.8, 0.8, 0.8]) == 3
    assert grasp_start_frame([0.2, 0.2, 0.2, 0.5, 0.8, 0.8, 0.8, 0.8]) == 4  # open is no plateau
    assert grasp_start_frame([0.5] * 4) == 0
    assert grasp_start_frame([]) == 0
    assert grasp_start_frame([None, None]) == 0
    # Readings, not frames, fill the window.
    assert grasp_start_frame([0.2, 0.5, None, 0.8, None, 0.8, 0.8, 0.8]) == 3


def test_grasp_start_is_the_first_plateau_not_a_later_closure() -> None:
    # Closed on the object at 0.6; after the lift the object drops and the fingers close
    # on nothing to 1.0. The 95 % rule would give frame 12, past the drop.
    drop = [0.0, 0.2, 0.4, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.7, 0.85, 0.98, 1.0, 1.0]
    assert grasp_start_frame(drop) == 3
    # A little sensor noise on the plateau (within 2 % of the 0.6 rise) still counts.
    noisy = [0.0, 0.3, 0.6, 0.605, 0.598, 0.603, 0.601, 0.8, 1.0, 1.0, 1.0, 1.0]
    assert grasp_start_frame(noisy) == 2


def test_grasp_start_without_a_plateau_falls_back_to_95_percent_of_the_rise() -> None:
    # Never settles (fewer than 3 still readings after any risen frame): the first frame
    # at 95 % of the whole rise, 0.2 + 0.95 * 0.6 = 0.77.
    assert grasp_start_frame([0.2, 0.3, 0.6, 0.79, 0.8, 0.8]) == 3
    assert grasp_start_frame([None, 0.1, 0.9]) == 2
    assert grasp_start_frame([0.1 * i for i in range(11)]) == 10


def test_frames_before_the_grasp_do_not_count() -> None:
    run = fake_run("a", False, [5.0, 5.0, 0.1, 0.2, math.nan], start=2)
    assert predict(run, 1.0) == (False, None)
    assert predict(run, 0.15) == (True, 3)
    assert run.max_magnitude_px == pytest.approx(0.2)


def test_threshold_search_matches_brute_force() -> None:
    rng = np.random.default_rng(21)
    runs = []
    for i in range(60):
        label = bool(rng.random() < 0.45)
        scores = rng.gamma(2.0, 0.8 if label else 0.5, size=30)
        scores[rng.random(30) < 0.1] = math.nan
        runs.append(fake_run(f"s{i:02d}", label, list(scores), textured=bool(i % 3)))
    # Brute force on a fine grid: which sequences fire at each threshold, from the raw
    # scores; each distinct pattern of predictions is then scored once.
    grid = np.linspace(0.0, 12.0, 24001)
    scores = np.array([r.scores_px for r in runs])
    with np.errstate(invalid="ignore"):
        fired = (scores[None, :, :] > grid[:, None, None]).any(axis=2)
    labels = [bool(r.label_slip) for r in runs]
    patterns = np.unique(fired, axis=0)
    for objective in ("accuracy", "recall2"):
        threshold, value = optimize_threshold(runs, objective)  # type: ignore[arg-type]
        brute = max(
            objective_value(Confusion.from_pairs(zip(labels, map(bool, p), strict=True)),
                            objective)  # type: ignore[arg-type]
            for p in patterns
        )
        assert value == pytest.approx(brute)
        assert objective_value(confusions(runs, threshold)["overall"], objective) == value  # type: ignore[arg-type]


def test_candidates_separate_every_maximum() -> None:
    runs = [fake_run("a", True, [1.0]), fake_run("b", False, [2.0]), fake_run("c", True, [2.0])]
    assert candidate_thresholds(runs) == pytest.approx([0.5, 1.5, 2.0 * 1.01 + 1e-6])


def test_summary_has_the_stable_names() -> None:
    runs = [
        fake_run("x/slip", True, [0.1, 0.2, 3.0, 3.0], onset=2),
        fake_run("x/early", True, [0.1, 2.0, 0.1, 0.1, 2.5], onset=3),
        fake_run("y/still", False, [0.1, 0.1, 0.1], textured=False),
        fake_run("y/alarm", False, [0.1, 1.5], textured=None),
    ]
    config = Config(slip=SlipParams(threshold_px=1.0, method="layers"))
    summary = summarise(runs, [Skipped("z", "broken")], config, seconds=2.5)
    assert list(summary) == [
        "task", "detector", "sequences", "skipped", "threshold_px", "threshold_key", "overall",
        "textured",
        "untextured",
        "delay_frames", "delay_s", "false_alarms_before_onset", "per_sequence", "config",
        "seconds", "frames",
    ]
    assert summary["task"] == "slip" and summary["sequences"] == 4
    assert summary["detector"] == "s0"
    assert summary["skipped"] == [{"sequence": "z", "reason": "broken"}]
    assert summary["overall"] == Confusion(tp=2, fp=1, tn=1, fn=0).to_dict()
    assert summary["textured"]["tp"] == 2 and summary["untextured"]["tn"] == 1
    # delays: x/slip fires at its onset (0 frames), x/early at onset + 1.
    assert summary["delay_frames"] == {"median": 0.5, "p90": pytest.approx(0.9)}
    assert summary["delay_s"]["median"] == pytest.approx(0.5 / 30)
    assert summary["false_alarms_before_onset"] == {"sequences": 1, "frames": 1}
    row = summary["per_sequence"][0]
    assert set(row) == {"sequence", "label", "predicted", "first_slip_frame", "max_magnitude_px"}
    assert summary["frames"] == 4 + 5 + 3 + 2
    assert summary["config"]["slip"]["threshold_px"] == 1.0
    json.dumps(summary)


def test_dataset_runs_the_same_in_one_or_two_processes(dataset: Path) -> None:
    sequences = find_sequences(dataset)
    assert [name for _, name in sequences] == sorted(CASES)
    layers = SlipParams(method="layers")  # thresholds below are S0's, in pixels
    one = run_dataset(sequences, layers, workers=1)
    two = run_dataset(sequences, layers, workers=2)
    assert [r.sequence for r in one.runs] == sorted(CASES)
    for a, b in zip(one.runs, two.runs, strict=True):
        assert np.array_equal(a.scores_px, b.scores_px, equal_nan=True), a.sequence
    by_name = {r.sequence: r for r in one.runs}
    # The textured slip is found; the textured still box is not.
    assert predict(by_name["textured/slip"], 1.0)[0]
    assert not predict(by_name["textured/still"], 1.0)[0]
    assert by_name["textured/slip"].grasp_start_frame == 4


def test_evaluation_runs_every_layer_even_with_early_stop(dataset: Path) -> None:
    import dataclasses

    from gripsight.evaluation.slip import run_sequence

    path, name = next((p, n) for p, n in find_sequences(dataset) if n == "textured/slip")
    every = run_sequence(path, name, SlipParams())
    early = run_sequence(path, name, dataclasses.replace(SlipParams(), early_stop=True))
    assert isinstance(every, SequenceRun) and isinstance(early, SequenceRun)
    # Scores are the largest magnitude over all layers either way, so any threshold
    # scored afterwards is exact.
    assert np.array_equal(every.scores_px, early.scores_px, equal_nan=True)
    assert predict(every, 1.0)[0]


def test_no_sequence_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="no sequence found"):
        find_sequences(tmp_path)
    with pytest.raises(SourceError, match="no such folder"):
        find_sequences(tmp_path / "missing")


def gripsight(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gripsight", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def test_cli_json_and_a_corrupt_sequence_is_skipped(dataset: Path, tmp_path: Path) -> None:
    copy = tmp_path / "data"
    shutil.copytree(dataset, copy)
    broken = copy / "plain" / "still" / "rgb" / "000005.png"
    broken.write_bytes(b"\x89PNG garbage")
    out = tmp_path / "e.json"
    result = gripsight("evaluate", copy, "--workers", "2", "--json", out, "--optimize", "recall2")
    assert result.returncode == 0, result.stderr
    summary = json.loads(out.read_text())
    assert summary["sequences"] == len(CASES) - 1
    assert summary["skipped"][0]["sequence"] == "plain/still"
    assert "000005.png" in summary["skipped"][0]["reason"]
    assert "skipped        plain/still" in result.stdout
    assert summary["optimized"]["objective"] == "recall2"
    assert summary["optimized"]["overall"]["recall"] >= summary["overall"]["recall"]
    key = summary["threshold_key"]
    assert key == "slip.reference.threshold_mm"
    assert f"{key} = {summary['optimized']['threshold_px']:.4g}" in result.stdout


def test_cli_exits_1_when_nothing_can_be_evaluated(tmp_path: Path) -> None:
    seq = tmp_path / "d" / "a"
    seq.mkdir(parents=True)
    (seq / "sequence.json").write_text("{not json")
    result = gripsight("evaluate", tmp_path / "d")
    assert result.returncode == 1
    assert "nothing could be evaluated" in result.stderr
    assert "sequence.json" in result.stderr


@pytest.mark.skipif(not GELSIGHT.exists(), reason="shared/data not beside the checkout")
def test_real_tactile_videos_without_depth_are_evaluated(tmp_path: Path) -> None:
    # Two real GelSight clips (colour video only, no depth): evaluated on the whole image.
    picked = ["bag_straws/exp_num_2_camera_0", "glass_box/exp_num_1_camera_0"]
    for name in picked:
        shutil.copytree(GELSIGHT / name, tmp_path / "g" / name)
    out = tmp_path / "g.json"
    result = gripsight("evaluate", tmp_path / "g", "--workers", "2", "--json", out,
                       "--set", "slip.layers=[1]")
    assert result.returncode == 0, result.stderr
    summary = json.loads(out.read_text())
    assert summary["skipped"] == []
    assert [p["sequence"] for p in summary["per_sequence"]] == picked
    labels = {n: json.loads((GELSIGHT / n / "sequence.json").read_text())["label"]["slip"]
              for n in picked}
    assert [p["label"] for p in summary["per_sequence"]] == [labels[n] for n in picked]
    assert all(p["max_magnitude_px"] is not None for p in summary["per_sequence"])
    assert summary["frames"] > 400


def write_endless_sequence(folder: Path, base: Path, frames: int = 20_000) -> None:
    """A sequence of ``frames`` colour frames (links to ``base``'s first one): hundreds
    of times the work of a test sequence, so that it is still running when Ctrl-C comes."""
    (folder / "rgb").mkdir(parents=True)
    document = json.loads((base / "sequence.json").read_text())
    document["frames"] = frames
    (folder / "sequence.json").write_text(json.dumps(document))
    first = (base / "rgb" / "000000.png").resolve()
    for i in range(frames):
        os.symlink(first, folder / "rgb" / f"{i:06d}.png")


def start_evaluate(dataset: Path, out: Path, workers: str) -> subprocess.Popen[str]:
    """``gripsight evaluate DATASET --json OUT`` in a session of its own, so that a test's
    Ctrl-C (``os.killpg``) reaches every process of it, as a terminal's does."""
    return subprocess.Popen(
        [sys.executable, "-m", "gripsight", "evaluate", str(dataset), "--workers", workers,
         "--json", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )


def wait_for_json(path: Path, proc: subprocess.Popen[str], finished: int) -> dict[str, Any]:
    """The run's JSON once it says ``finished`` sequences are done (polled: the command
    writes the file when it starts and after every sequence, whole, by renaming)."""
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        if path.exists():
            summary: dict[str, Any] = json.loads(path.read_text())
            assert summary["interrupted"] is False
            if summary["sequences_finished"] >= finished:
                return summary
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"{path}: not {finished} sequences finished after 300 s")


@pytest.fixture(scope="module")
def endless(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("endless") / "sequence"
    write_endless_sequence(folder, dataset / "textured" / "slip")
    return folder


@pytest.mark.parametrize("workers", ["1", "2"])
def test_ctrl_c_stops_cleanly_and_keeps_what_finished(dataset: Path, endless: Path,
                                                      tmp_path: Path, workers: str) -> None:
    data = tmp_path / "data"
    data.mkdir()
    for i in range(4):
        os.symlink(dataset / "textured" / "slip", data / f"s{i}")
    os.symlink(endless, data / "z-endless")
    out = tmp_path / "partial.json"
    proc = start_evaluate(data, out, workers)
    partial = wait_for_json(out, proc, 4)  # the four short ones; the endless one runs
    assert partial["sequences_total"] == 5 and partial["sequences"] == 4
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert stderr == ""  # no traceback from this process or its workers
    assert "interrupted    4 of 5 sequences finished" in stdout
    summary = json.loads(out.read_text())
    assert summary["interrupted"] is True
    assert summary["sequences_finished"] == 4 and summary["sequences_total"] == 5
    assert [p["sequence"] for p in summary["per_sequence"]] == ["s0", "s1", "s2", "s3"]
    overall = summary["overall"]
    assert overall["tp"] + overall["fn"] == 4  # every finished one counted (all slip)
