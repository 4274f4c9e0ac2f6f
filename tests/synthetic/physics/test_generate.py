"""Simulated trials through PyBullet, written and read back through the sequence source."""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from tests.optional import require

require("pybullet")

from gripsight.cli.main import main  # noqa: E402
from gripsight.config import load_config  # noqa: E402
from gripsight.errors import InputError  # noqa: E402
from gripsight.slip.background import FingerModel  # noqa: E402
from gripsight.sources.calibration import calibrate_folder  # noqa: E402
from gripsight.sources.sequence import SequenceSource  # noqa: E402
from gripsight.synthetic.physics.generate import (  # noqa: E402
    SimulationParams,
    simulate_dataset,
    simulate_trial,
)
from gripsight.synthetic.physics.scenario import draw_trial  # noqa: E402
from gripsight.synthetic.physics.world import (  # noqa: E402
    GraspWorld,
    finger_calibration,
    intrinsics_for,
)

SMALL = SimulationParams(width=160, height=120, duration_s=2.0, cameras=("wrist", "head"))


def _trial(kind: str, index: int = 0, seed: int = 3):
    return draw_trial(seed, index, kind=kind, duration_s=SMALL.duration_s, fps=SMALL.fps)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """One stable and one dropped trial, both cameras, written once for the module."""
    out = tmp_path_factory.mktemp("sim")
    results = {kind: simulate_trial(_trial(kind), out / kind, SMALL) for kind in ("stable", "drop")}
    return {"out": out, "results": results}


def _pose_rows(folder: Path) -> np.ndarray:
    with (folder / "object_pose.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    # Every cell is a plain number, the stamps those of gripper.csv.
    stamps = [float(r["stamp_s"]) for r in rows]
    with (folder / "gripper.csv").open() as handle:
        assert stamps == [float(r["stamp_s"]) for r in csv.DictReader(handle)]
    return np.array([[float(r[k]) for k in ("x_m", "y_m", "z_m")] for r in rows])


def test_a_trial_reads_back_through_the_sequence_source(written: dict[str, object]) -> None:
    result = written["results"]["stable"]  # type: ignore[index]
    for folder, placement in zip(result.sequences, ("eye-in-hand", "external"), strict=True):
        source = SequenceSource(folder)
        info = source.info
        assert info.frames == 60 and info.fps == 30.0
        assert info.camera == placement
        assert (info.width, info.height) == (160, 120)
        assert info.intrinsics == SMALL.intrinsics
        assert info.label.slip is False and info.label.held_at_end is True
        frames = list(source)
        assert len(frames) == 60
        closures = np.array([f.gripper.left_closure for f in frames])
        # The fingers start open and close on the object within the closing time.
        assert closures[0] < 0.05 and 0.3 < closures[-1] < 0.9
        assert all(f.labels == {"slipping": 0, "held": int(f.labels["held"])} for f in frames)
        assert frames[-1].labels["held"] == 1
        depth = frames[-1].depth
        assert depth is not None and np.isnan(depth).any()
        valid = depth[np.isfinite(depth)]
        assert valid.min() >= SMALL.depth.min_range_m and valid.max() <= SMALL.depth.max_range_m
    head = result.sequences[1]
    assert sorted(p.name for p in (head / "calibration").iterdir()) == [
        "000.png",
        "000_mask.png",
        "001.png",
        "001_mask.png",
        "002.png",
        "002_mask.png",
    ]
    assert not (result.sequences[0] / "calibration").exists()


def test_labels_agree_with_the_physics(written: dict[str, object]) -> None:
    results = written["results"]  # type: ignore[assignment]
    stable, drop = results["stable"], results["drop"]  # type: ignore[index]
    # The stable grasp: the object stays put in the palm.
    positions = _pose_rows(stable.sequences[0])
    lift = int(np.ceil(stable.spec.lift_start_s * 30))
    moved = np.linalg.norm(positions - positions[lift], axis=1)
    assert moved[lift:].max() < 0.002
    assert stable.max_displacement_m == pytest.approx(moved[lift:].max(), abs=1e-6)
    # The drop: it falls out of the palm, the onset is the first frame past 2 mm, and
    # the fingers no longer touch it at the end.
    positions = _pose_rows(drop.sequences[0])
    lift = int(np.ceil(drop.spec.lift_start_s * 30))
    moved = np.linalg.norm(positions - positions[lift], axis=1)
    onset = int(np.argmax(moved[lift:] > 0.002)) + lift
    assert drop.slip and drop.onset_frame == onset
    assert moved[-1] > 0.05
    source = SequenceSource(drop.sequences[0])
    assert source.info.label.slip is True and source.info.label.onset_frame == onset
    assert source.info.label.held_at_end is False
    frames = list(source)
    assert frames[onset].labels["slipping"] == 1
    assert all(f.labels["slipping"] == 0 for f in frames[:onset])
    assert frames[-1].labels["held"] == 0
    # The object in the palm fell along the palm's -z: down.
    assert positions[-1, 2] < positions[lift, 2] - 0.05


def test_stable_and_slipping_trials_differ_in_their_labels(written: dict[str, object]) -> None:
    results = written["results"]  # type: ignore[assignment]
    out = written["out"]
    stable, drop = results["stable"], results["drop"]  # type: ignore[index]
    assert (stable.slip, stable.held_at_end) == (False, True)
    assert (drop.slip, drop.held_at_end) == (True, False)
    assert stable.onset_frame is None and drop.onset_frame is not None
    doc = json.loads((drop.sequences[0] / "simulation.json").read_text())
    assert doc["trial"]["kind"] == "drop" and doc["labels"]["slip"] is True
    assert doc["camera"] == "wrist"
    assert Path(out).is_dir()


def test_the_head_cameras_calibration_masks_show_the_gripper(written: dict[str, object]) -> None:
    result = written["results"]["stable"]  # type: ignore[index]
    _, report, _ = calibrate_folder(result.sequences[1] / "calibration")
    assert report.iou > 0.9


def test_the_finger_calibration_matches_the_rendered_fingers() -> None:
    intrinsics = intrinsics_for(320, 240, 42.0)
    left, right = finger_calibration(intrinsics)
    model = FingerModel.from_params(
        load_config(
            None,
            [
                f"slip.fingers.left_closure_to_x_px={[list(p) for p in left]}",
                f"slip.fingers.right_closure_to_x_px={[list(p) for p in right]}",
            ],
        ).slip.fingers
    )
    spec = _trial("stable")
    with GraspWorld(spec) as world:
        world.step_to(1.0)
        state = world.state()
        rendered = world.render(world.wrist_view(intrinsics, state.palm2world), masks=True)
    from gripsight.frames import GripperState

    x_left, x_right = model.positions_px(GripperState(*state.closures))
    assert rendered.gripper_mask is not None and rendered.object_mask is not None
    # Where the object meets each finger, in the rows that show both.
    rows = np.nonzero(rendered.object_mask.any(axis=1) & rendered.gripper_mask.any(axis=1))[0]
    assert rows.size > 5
    row = rendered.object_mask[rows[-1]]
    xs = np.nonzero(row)[0]
    assert xs.min() == pytest.approx(x_left, abs=6)
    assert xs.max() == pytest.approx(x_right, abs=6)


def test_the_same_seed_writes_the_same_files(tmp_path: Path) -> None:
    params = SimulationParams(width=96, height=72, duration_s=2.0)
    spec = _trial("slow-slip", index=1)
    a = simulate_trial(spec, tmp_path / "a", params)
    b = simulate_trial(spec, tmp_path / "b", params)
    other = simulate_trial(_trial("slow-slip", index=1, seed=4), tmp_path / "c", params)

    def digest(folder: Path) -> str:
        h = hashlib.sha256()
        for path in sorted(folder.rglob("*")):
            if path.is_file() and path.name != "simulation.json":
                h.update(path.read_bytes())
        return h.hexdigest()

    assert digest(a.sequences[0]) == digest(b.sequences[0])
    assert digest(a.sequences[0]) != digest(other.sequences[0])


def test_two_workers_write_what_one_does(tmp_path: Path) -> None:
    params = SimulationParams(width=96, height=72, duration_s=2.0)
    one = simulate_dataset(tmp_path / "one", 3, seed=9, params=params, workers=1)
    two = simulate_dataset(tmp_path / "two", 3, seed=9, params=params, workers=2)
    assert [r.name for r in two] == ["trial-0000", "trial-0001", "trial-0002"]
    assert [(r.kind, r.slip, r.onset_frame) for r in one] == [
        (r.kind, r.slip, r.onset_frame) for r in two
    ]
    for name in ("trial-0000", "trial-0002"):
        png = "rgb/000040.png"
        assert (tmp_path / "one/wrist" / name / png).read_bytes() == (
            tmp_path / "two/wrist" / name / png
        ).read_bytes()
    rows = list(csv.DictReader((tmp_path / "two/trials.csv").open()))
    assert [r["trial"] for r in rows] == ["trial-0000", "trial-0001", "trial-0002"]
    assert [r["slip"] for r in rows] == [str(int(r.slip)) for r in one]
    config = load_config(tmp_path / "two/gripper.toml", [])
    assert len(config.slip.fingers.left_closure_to_x_px) == 6


def test_progress_is_reported_per_frame_and_per_trial(tmp_path: Path) -> None:
    frames: list[int] = []
    trials: list[str] = []
    simulate_dataset(
        tmp_path,
        2,
        params=SimulationParams(width=64, height=48, duration_s=2.0),
        on_frame=frames.append,
        on_trial=lambda r: trials.append(r.name),
    )
    assert frames == list(range(60)) * 2
    assert trials == ["trial-0000", "trial-0001"]


def test_a_folder_with_files_is_refused(tmp_path: Path) -> None:
    (tmp_path / "note.txt").write_text("mine")
    with pytest.raises(InputError, match="--overwrite"):
        simulate_dataset(tmp_path, 1, params=SimulationParams(width=96, height=72))


def test_params_are_checked() -> None:
    with pytest.raises(InputError, match="cameras"):
        SimulationParams(cameras=("top",))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="size"):
        SimulationParams(width=10)
    with pytest.raises(InputError, match="spec: expected"):
        simulate_trial(draw_trial(0, 0, duration_s=2.5), "unused", SimulationParams())


def test_the_command_writes_a_dataset_and_says_what_it_holds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sim"
    code = main(
        [
            "simulate",
            str(out),
            "--trials",
            "2",
            "--seed",
            "2",
            "--size",
            "96x72",
            "--duration-s",
            "2",
            "--camera",
            "head",
            "--quiet",
        ]
    )
    printed = capsys.readouterr().out
    assert code == 0
    rows = list(csv.DictReader((out / "trials.csv").open()))
    slips = sum(int(r["slip"]) for r in rows)
    assert f"labels            {slips} slip, {2 - slips} no slip" in printed
    assert "gripsight evaluate" in printed and "--task grasp" in printed
    assert sorted(p.name for p in (out / "head").iterdir()) == ["trial-0000", "trial-0001"]
    # Not into a folder with files without --overwrite: a usage mistake, in one line.
    assert main(["simulate", str(out), "--trials", "1", "--quiet"]) == 2
    assert capsys.readouterr().err == (
        f"gripsight: error: {out}: expected an empty or missing folder, got one with files "
        "(pass --overwrite to write into it)\n"
    )
    assert main(["simulate", str(tmp_path / "x"), "--size", "big"]) == 2


TINY = SimulationParams(width=64, height=48, duration_s=2.0, cameras=("wrist", "head"))


def test_a_trial_that_fails_half_way_leaves_no_folder_under_its_name(tmp_path: Path) -> None:
    from gripsight.errors import SourceError
    from gripsight.synthetic.physics.generate import INCOMPLETE_FILE

    calls = [0]

    def fail_in_the_second_trial(frame: int) -> None:
        calls[0] += 1
        if calls[0] == 60 + 10:  # after frame 9 of trial-0001: 10 frames written
            raise SourceError("a device that fills up")

    with pytest.raises(SourceError, match="a device that fills up") as caught:
        simulate_dataset(tmp_path, 3, seed=1, params=TINY, on_frame=fail_in_the_second_trial)
    notes = caught.value.__notes__
    for camera in ("wrist", "head"):
        assert not (tmp_path / camera / "trial-0001").exists()
        (partial,) = (tmp_path / camera).glob("trial-0001.partial-*")
        assert not (partial / "sequence.json").exists()
        assert any(str(partial) in note and "10 frame(s)" in note for note in notes)
        assert (tmp_path / camera / "trial-0000" / "sequence.json").is_file()
    assert not (tmp_path / "trials.csv").exists()
    marker = json.loads((tmp_path / INCOMPLETE_FILE).read_text())
    assert [row["trial"] for row in marker["finished"]] == ["trial-0000"]
    assert marker["missing"] == ["trial-0001", "trial-0002"]
    assert marker["stopped"] == "a device that fills up"

    trials: list[str] = []
    results = simulate_dataset(
        tmp_path, 3, seed=1, params=TINY, resume=True, on_trial=lambda r: trials.append(r.name)
    )
    assert trials == ["trial-0000", "trial-0001", "trial-0002"]
    assert [r.name for r in results] == trials
    assert not (tmp_path / INCOMPLETE_FILE).exists()
    for camera in ("wrist", "head"):
        assert sorted(p.name for p in (tmp_path / camera).iterdir()) == trials
        assert SequenceSource(tmp_path / camera / "trial-0001").info.frames == 60
    rows = list(csv.DictReader((tmp_path / "trials.csv").open()))
    assert [r["trial"] for r in rows] == trials
    assert rows[0]["seconds"] == marker["finished"][0]["seconds"]


def test_an_interrupt_mid_trial_removes_its_frames(tmp_path: Path) -> None:
    from gripsight.synthetic.physics.generate import INCOMPLETE_FILE

    def interrupt(frame: int) -> None:
        if frame == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        simulate_dataset(tmp_path, 2, params=TINY, on_frame=interrupt)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        INCOMPLETE_FILE, "gripper.toml", "head", "wrist"
    ]  # fmt: skip
    assert not any((tmp_path / "wrist").iterdir()) and not any((tmp_path / "head").iterdir())
    marker = json.loads((tmp_path / INCOMPLETE_FILE).read_text())
    assert marker["finished"] == [] and marker["stopped"] == "interrupted"
    assert marker["missing"] == ["trial-0000", "trial-0001"]
    # Without resume (and without overwrite) the folder is refused, as any with files.
    with pytest.raises(InputError, match="--overwrite"):
        simulate_dataset(tmp_path, 2, params=TINY)
    with pytest.raises(InputError, match="other settings"):
        simulate_dataset(tmp_path, 2, seed=1, params=TINY, resume=True)
