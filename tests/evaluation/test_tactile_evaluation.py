"""S1's evaluation: tracked signals against a robot trajectory, and the commands around it."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from gripsight.config import TactileParams
from gripsight.evaluation.slip import Skipped
from gripsight.evaluation.tactile import TactileRun, run_tactile_task
from gripsight.evaluation.trajectory import Trajectory, write_trajectory
from gripsight.sinks.sequence import SequenceWriter
from gripsight.synthetic.tactile import (
    SyntheticTactileSource,
    TactileScene,
    robot_trajectory,
)

GELSIGHT = Path(__file__).resolve().parents[3] / "shared" / "data" / "tactile" / "gelsight"


def gripsight(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gripsight", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=600,
    )


def write_scene(folder: Path, scene: TactileScene) -> Path:
    source = SyntheticTactileSource(scene)
    with SequenceWriter(folder, fps=scene.fps, camera="eye-in-hand") as writer:
        for frame in source:
            writer.write(frame)
    stamps, positions, quaternions = robot_trajectory(scene, rate_hz=10.0)
    write_trajectory(folder / "trajectory.csv", Trajectory(stamps, positions, quaternions))
    return folder


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("tactile")
    common = dict(frames=150, fps=10.0, noise_std=1.0, marker="bright")
    write_scene(
        root / "rotation",
        TactileScene(
            **common,
            rotation_amplitude_deg=10.0,
            rotation_period_s=6.0,
            press_amplitude_m=0.0,
            seed=1,
        ),
    )
    write_scene(
        root / "press",
        TactileScene(
            **common,
            rotation_amplitude_deg=0.0,
            press_amplitude_m=0.003,
            press_period_s=8.0,
            hysteresis_s=2.0,
            seed=2,
        ),
    )
    return root


def test_rotation_tracked_against_the_robot(dataset: Path) -> None:
    run = run_tactile_task(dataset / "rotation", "rotation", TactileParams())
    assert isinstance(run, TactileRun)
    lk, blob = run.correlations["lk_dx_px:ry_deg"], run.correlations["blob_dx_px:ry_deg"]
    assert lk.rho > 0.95 and blob.rho > 0.95
    assert abs(lk.best_lag_s) <= 0.1


def test_brightness_lag_is_found(dataset: Path) -> None:
    run = run_tactile_task(dataset / "press", "press", TactileParams())
    assert isinstance(run, TactileRun)
    brightness = run.correlations["brightness:tz_m"]
    # the scene's skin brightens 2.0 s after the press (S1 §3's hysteresis)
    assert brightness.best_lag_s == pytest.approx(2.0, abs=0.15)
    assert brightness.rho_at_best_lag > 0.95 > brightness.rho


def test_sequence_without_trajectory_or_with_a_bad_one_is_skipped(
    dataset: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "bad"
    shutil.copytree(dataset / "rotation", folder)
    (folder / "trajectory.csv").unlink()
    skipped = run_tactile_task(folder, "bad", TactileParams())
    assert isinstance(skipped, Skipped) and "trajectory.csv" in skipped.reason
    lines = (dataset / "rotation" / "trajectory.csv").read_text().splitlines()
    (folder / "trajectory.csv").write_text("\n".join([lines[0], lines[2], lines[1], *lines[3:]]))
    skipped = run_tactile_task(folder, "bad", TactileParams())
    assert isinstance(skipped, Skipped) and "unsorted or repeated time" in skipped.reason


def test_unknown_pair_is_refused(dataset: Path) -> None:
    params = TactileParams()
    params = replace(params, evaluation=replace(params.evaluation, pairs=("lk_dx_px:pitch",)))
    skipped = run_tactile_task(dataset / "rotation", "rotation", params)
    assert isinstance(skipped, Skipped) and "expected a truth among" in skipped.reason


def test_evaluate_task_tactile_command(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "t.json"
    result = gripsight(
        "evaluate", dataset, "--task", "tactile", "--workers", "1", "--quiet", "--json", out,
        "--report", tmp_path / "report",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    pictures = sorted((tmp_path / "report" / "sequences").glob("*.png"))
    assert [p.name for p in pictures] == ["000-press.png", "001-rotation.png"]
    assert all(p.stat().st_size > 10_000 for p in pictures)
    assert "brightness:tz_m" in (tmp_path / "report" / "index.html").read_text()
    summary = json.loads(out.read_text())
    assert summary["task"] == "tactile" and summary["sequences"] == 2
    assert summary["pairs"]["blob_dx_px:ry_deg"]["rho"] > 0.95
    assert "brightness:tz_m" in result.stdout


def test_evaluate_task_tactile_with_nothing_to_score(tmp_path: Path, dataset: Path) -> None:
    shutil.copytree(dataset / "rotation", tmp_path / "only")
    (tmp_path / "only" / "trajectory.csv").write_text("time,x,y\n0,1,2\n")
    result = gripsight("evaluate", tmp_path, "--task", "tactile", "--workers", "1", "--quiet")
    assert result.returncode == 1
    assert "nothing could be evaluated" in result.stderr and "missing" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_tactile_command_writes_the_methods_columns(dataset: Path, tmp_path: Path) -> None:
    result = gripsight(
        "tactile",
        dataset / "rotation",
        "--out",
        tmp_path / "all.csv",
        "--points",
        tmp_path / "p.csv",
        "--video",
        tmp_path / "t.mp4",
        "--quiet",
    )
    assert result.returncode == 0, result.stderr
    header, *rows = (tmp_path / "all.csv").read_text().splitlines()
    assert header == (
        "frame,stamp_s,lk_dx_px,lk_dy_px,lk_median_dx_px,lk_median_dy_px,"
        "lk_points,lk_fit_dx_px,lk_fit_dy_px,lk_rotation_deg,lk_scale,"
        "blob_dx_px,blob_dy_px,blob_points,blob_fit_dx_px,blob_fit_dy_px,"
        "blob_rotation_deg,blob_scale,brightness"
    )
    assert len(rows) == 150
    assert (tmp_path / "t.mp4").stat().st_size > 1000
    assert (tmp_path / "p.csv").read_text().startswith("frame,stamp_s,id,ref_x_px")
    result = gripsight(
        "tactile",
        dataset / "rotation",
        "--method",
        "blob",
        "--out",
        tmp_path / "blob.csv",
        "--quiet",
    )
    assert (tmp_path / "blob.csv").read_text().splitlines()[0] == (
        "frame,stamp_s,dx_px,dy_px,points,fit_dx_px,fit_dy_px,rotation_deg,scale"
    )
    bad = gripsight("tactile", dataset / "rotation", "--reference-frame", "999")
    assert bad.returncode == 2 and "--reference-frame" in bad.stderr


@pytest.mark.skipif(not GELSIGHT.is_dir(), reason="shared/data/tactile/gelsight not present")
def test_evaluate_slip_with_the_tactile_detector_on_real_clips(tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    result = gripsight(
        "evaluate",
        GELSIGHT / "glass_box",
        "--detector",
        "tactile",
        "--workers",
        "1",
        "--quiet",
        "--json",
        out,
        "--optimize",
        "accuracy",
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads(out.read_text())
    assert summary["detector"] == "tactile" and summary["sequences"] == 4
    assert summary["threshold_px"] == TactileParams().slip.threshold_px
    assert all(s["max_magnitude_px"] is not None for s in summary["per_sequence"])
    assert "--set tactile.slip.threshold_px=" in result.stdout
    wrong = gripsight(
        "evaluate", GELSIGHT / "glass_box", "--task", "grasp", "--detector", "tactile"
    )
    assert wrong.returncode == 2
