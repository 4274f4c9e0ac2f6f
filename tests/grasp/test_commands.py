"""`gripsight grasp`, `grasp calibrate`, `watch` and `evaluate --task grasp`, run as a user
runs them, on sequences written with our own writer."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from gripsight.config import load_config
from gripsight.events import GraspEvent, WatchEvent
from gripsight.sinks.sequence import SequenceWriter, write_calibration_images
from gripsight.sources.sequence import SequenceSource
from gripsight.synthetic.head import (
    HeadScene,
    SyntheticHeadSource,
    render_calibration_images,
    render_head_view,
)

SCENES = {
    "held": HeadScene(frames=16, seed=11, grasp_frame=5),
    "dropped": HeadScene(frames=16, seed=12, grasp_frame=4, drop_frame=11),
    "empty": HeadScene(frames=16, seed=13, grasp_frame=None, missing_as_zero=True),
}


def gripsight(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gripsight", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three labelled head-camera sequences, each with its own calibration/ folder."""
    root = tmp_path_factory.mktemp("head")
    for name, scene in SCENES.items():
        source = SyntheticHeadSource(scene)
        info = source.info
        with SequenceWriter(root / name, fps=info.fps, intrinsics=info.intrinsics,
                            camera=info.camera, label=info.label, object=info.object) as w:
            for frame in source:
                w.write(frame)
        write_calibration_images(root / name, render_calibration_images(seed=scene.seed))
    return root


def labels(folder: Path) -> list[bool]:
    return [bool(f.labels["held"]) for f in SequenceSource(folder)]


def with_hysteresis(frames: list[bool], enter: int, leave: int) -> list[bool]:
    """What the monitor reports for per-frame verdicts ``frames``: held after ``enter``
    held frames in a row, not held after ``leave`` not-held frames in a row."""
    held, run, out = False, 0, []
    for value in frames:
        run = 0 if value == held else run + 1
        if run >= (leave if held else enter):
            held, run = value, 0
        out.append(held)
    return out


def test_grasp_command_writes_events_and_a_video(dataset: Path, tmp_path: Path) -> None:
    folder = dataset / "dropped"
    out = gripsight("grasp", folder, "--events", tmp_path / "e.jsonl",
                    "--csv", tmp_path / "e.csv", "--video", tmp_path / "g.mp4", "--quiet")
    assert out.returncode == 0, out.stderr
    assert f"{folder / 'calibration'} (5 images" in out.stdout
    events = [json.loads(line) for line in (tmp_path / "e.jsonl").read_text().splitlines()]
    assert [list(e) for e in events] == [list(GraspEvent.FIELDS)] * 16
    grasp = load_config().grasp
    expected = with_hysteresis(labels(folder), grasp.enter_frames, grasp.leave_frames)
    assert [e["held"] for e in events] == expected
    entered = expected.index(True)
    left = expected.index(False, entered)
    assert left - entered == 11 - 4 + grasp.leave_frames - grasp.enter_frames
    assert f"changes           {entered}: held, {left}: not held" in out.stdout
    header = (tmp_path / "e.csv").read_text().splitlines()[0]
    assert header == ",".join(GraspEvent.FIELDS)
    video = cv2.VideoCapture(str(tmp_path / "g.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 16
    ok, picture = video.read()
    assert ok and picture.shape == (480, 640, 3)


def test_calibrate_writes_a_range_the_monitor_uses(dataset: Path, tmp_path: Path) -> None:
    toml = tmp_path / "gripper.toml"
    out = gripsight("grasp", "calibrate", dataset / "held", "-o", toml)
    assert out.returncode == 0, out.stderr
    assert "IoU with the masks" in out.stdout
    lab = load_config(toml).grasp.gripper_lab
    assert lab.a_min < lab.a_max and lab.b_min < lab.b_max
    # A copy of the sequence without calibration/ needs the file.
    bare = tmp_path / "bare"
    shutil.copytree(dataset / "held", bare)
    shutil.rmtree(bare / "calibration")
    refused = gripsight("grasp", bare)
    assert refused.returncode == 2
    assert refused.stderr.count("\n") == 1 and "no gripper colour" in refused.stderr
    used = gripsight("grasp", bare, "--calibration", toml, "--events", tmp_path / "e.jsonl",
                     "--quiet")
    assert used.returncode == 0, used.stderr
    held = [json.loads(line)["held"] for line in (tmp_path / "e.jsonl").read_text().splitlines()]
    grasp = load_config().grasp
    assert held == with_hysteresis(labels(bare), grasp.enter_frames, grasp.leave_frames)


@pytest.mark.parametrize(("content", "message"), [
    (None, "no such calibration file"),
    ("[slip]\nthreshold_px = 1.0\n", "no [grasp.gripper_lab] table"),
    ("[grasp.gripper_lab]\nl_min = 300\n", "grasp.gripper_lab.l_min"),
    ("[grasp.gripper_lab\n", "not valid TOML"),
])
def test_bad_calibration_files_are_one_line_errors(
    dataset: Path, tmp_path: Path, content: str | None, message: str
) -> None:
    path = tmp_path / "gripper.toml"
    if content is not None:
        path.write_text(content)
    out = gripsight("grasp", dataset / "held", "--calibration", path)
    assert out.returncode == 2
    assert message in out.stderr and out.stderr.count("\n") == 1


def test_calibrate_errors_name_the_folder(tmp_path: Path) -> None:
    empty = tmp_path / "nothing"
    empty.mkdir()
    out = gripsight("grasp", "calibrate", empty, "-o", tmp_path / "g.toml")
    assert out.returncode == 1 and str(empty) in out.stderr
    assert not (tmp_path / "g.toml").exists()
    usage = gripsight("grasp", "calibrate", empty)
    assert usage.returncode == 2 and "-o" in usage.stderr


def test_watch_follows_the_grasp_and_the_drop(dataset: Path, tmp_path: Path) -> None:
    out = gripsight("watch", dataset / "dropped", "--events", tmp_path / "w.jsonl", "--quiet")
    assert out.returncode == 0, out.stderr
    events = [json.loads(line) for line in (tmp_path / "w.jsonl").read_text().splitlines()]
    assert [list(e) for e in events] == [list(WatchEvent.FIELDS)] * 16
    states = [e["state"] for e in events]
    # The monitor's hysteresis delays the grasp by enter_frames - 1 frames and the loss
    # by leave_frames - 1.
    enter, leave = (lambda g: (g.enter_frames - 1, g.leave_frames - 1))(load_config().grasp)
    grasped, lost = 4 + enter, 11 + leave
    # While held, S0's stabilised flow on this stable hold runs at 1.4-1.9 px against its
    # 2.25 px threshold (docs/grasp.md: the head camera's slip cue is not built), so a
    # frame may read "slipping"; the grasp's timeline is the monitor's.
    assert [e["held"] for e in events] == [False] * grasped + [True] * (lost - grasped) + [
        False
    ] * (16 - lost)
    assert states[:grasped] == ["empty"] * grasped and states[lost:] == ["lost"] * (16 - lost)
    assert set(states[grasped:lost]) <= {"holding", "slipping"} and states[grasped] == "holding"
    assert f"changes           0: empty, {grasped}: holding" in out.stdout
    assert f"{lost}: lost" in out.stdout
    # While held, the slip detector judged the object between the fingers.
    assert all(e["magnitude_px"] is not None for e in events[5:11])


def test_evaluate_grasp_scores_every_labelled_frame(dataset: Path, tmp_path: Path) -> None:
    out = gripsight("evaluate", dataset, "--task", "grasp", "--json", tmp_path / "r.json",
                    "--workers", "1", "--quiet")
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "r.json").read_text())
    assert summary["task"] == "grasp"
    assert summary["sequences"] == 3 and summary["labelled_frames"] == 48
    overall = summary["overall"]
    truth = [held for name in SCENES for held in labels(dataset / name)]
    assert overall["tp"] + overall["fn"] == sum(truth)
    # Every frame right but those the hysteresis delays: held at frame 5 (held) and 4
    # (dropped), lost at 11 (dropped).
    grasp = load_config().grasp
    delayed = 2 * (grasp.enter_frames - 1) + (grasp.leave_frames - 1)
    assert overall["accuracy"] >= 1 - delayed / 48
    assert summary["ms_per_frame"] > 0
    assert {row["calibration"] for row in summary["per_sequence"]} == {"calibration/"}
    assert {"accuracy", "precision", "recall", "f1"} <= set(overall)


def test_evaluate_grasp_skips_a_sequence_without_colour(dataset: Path, tmp_path: Path) -> None:
    data = tmp_path / "data"
    shutil.copytree(dataset, data)
    shutil.rmtree(data / "empty" / "calibration")
    out = gripsight("evaluate", data, "--task", "grasp", "--workers", "1", "--quiet")
    assert out.returncode == 0, out.stderr
    assert "skipped        empty: no gripper colour" in out.stdout
    # With one calibration file for all, every sequence is scored.
    toml = tmp_path / "g.toml"
    assert gripsight("grasp", "calibrate", dataset / "held", "-o", toml).returncode == 0
    out = gripsight("evaluate", data, "--task", "grasp", "--calibration", toml,
                    "--workers", "1", "--quiet")
    assert out.returncode == 0 and "3 sequences evaluated, 0 skipped" in out.stdout


def test_slip_detector_judges_a_given_object_mask() -> None:
    from gripsight.errors import InputError
    from gripsight.frames import Frame
    from gripsight.slip.detector import SlipDetector

    rng = np.random.default_rng(5)
    texture = cv2.GaussianBlur(rng.integers(0, 255, (300, 400, 3), dtype=np.uint8), (5, 5), 1)
    mask = np.zeros((240, 320), bool)
    mask[60:180, 100:220] = True
    detector = SlipDetector()
    events = []
    for i in range(6):
        dy = 3 * max(0, i - 2)  # the object moves down from frame 3
        colour = np.ascontiguousarray(texture[40 - dy : 280 - dy, 40:360])
        frame = Frame(colour, None, i / 30, i)
        events.append(detector.update(frame, object_mask=mask))
    assert [e.slip for e in events[1:]] == [False, False, True, True, True]
    assert events[4].direction_deg == pytest.approx(90, abs=10)  # down the image
    with pytest.raises(InputError, match="object_mask"):
        detector.update(Frame(texture[:240, :320].copy(), None, 1.0, 9),
                        object_mask=np.ones((10, 10), bool))


def test_a_transparent_object_is_held_on_missing_depth_and_the_summary_says_so(
    tmp_path: Path,
) -> None:
    scene = SCENES["held"]
    source = SyntheticHeadSource(scene)
    info = source.info
    folder = tmp_path / "transparent"
    with SequenceWriter(folder, fps=info.fps, intrinsics=info.intrinsics, camera=info.camera,
                        label=info.label, object=info.object) as w:
        for frame in source:
            assert frame.depth is not None
            depth = frame.depth.copy()
            depth[render_head_view(scene, frame.index).object_mask] = 0.0  # no reading
            w.write(dataclasses.replace(frame, depth=depth))
    write_calibration_images(folder, render_calibration_images(seed=scene.seed))
    out = gripsight("grasp", folder, "--quiet")
    assert out.returncode == 0, out.stderr
    held = int(out.stdout.split("held frames")[1].split()[0])
    on_holes = int(out.stdout.split("on missing depth")[1].split()[0])
    assert held >= 16 - 5 - 1 and on_holes >= held  # held from the grasp on, on the holes
    off = gripsight("grasp", folder, "--quiet", "--set", "grasp.hole_min_width_m=0")
    assert off.returncode == 0, off.stderr
    assert "on missing depth" not in off.stdout
    assert int(off.stdout.split("held frames")[1].split()[0]) == 0
