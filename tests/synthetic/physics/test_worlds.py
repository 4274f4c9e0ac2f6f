"""The randomised worlds A and B: disjoint looks, honest transparent objects, per-trial
calibration, and the preset world left as it was."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tests.optional import require

require("pybullet")

from gripsight.cli.main import main  # noqa: E402
from gripsight.config import load_config  # noqa: E402
from gripsight.errors import InputError  # noqa: E402
from gripsight.frames import GripperState  # noqa: E402
from gripsight.slip.background import FingerModel  # noqa: E402
from gripsight.sources.sequence import SequenceSource  # noqa: E402
from gripsight.synthetic.physics.generate import (  # noqa: E402
    SimulationParams,
    simulate_dataset,
    simulate_trial,
)
from gripsight.synthetic.physics.scenario import draw_trial  # noqa: E402
from gripsight.synthetic.physics.textures import SURFACE_FAMILIES, surface_texture  # noqa: E402
from gripsight.synthetic.physics.world import (  # noqa: E402
    GraspWorld,
    finger_calibration,
    intrinsics_for,
)
from gripsight.synthetic.physics.worlds import WORLDS, draw_look  # noqa: E402

TINY = {"width": 96, "height": 72, "duration_s": 2.0}
#: Trial 11 of seed 1 is transparent in world A (drawn from its look seed).
TRANSPARENT_INDEX = 11


def _looks(world: str, count: int = 40) -> list:
    return [draw_look(draw_trial(1, i, duration_s=2.0), world) for i in range(count)]


def test_the_preset_world_draws_no_look() -> None:
    assert draw_look(draw_trial(1, 0), "preset") is None
    with pytest.raises(InputError, match="world: expected one of"):
        draw_look(draw_trial(1, 0), "C")
    with pytest.raises(InputError, match="world: expected one of"):
        SimulationParams(world="C")


def test_a_look_is_the_same_for_the_same_trial_and_leaves_the_physics_alone() -> None:
    spec = draw_trial(4, 2, duration_s=2.0)
    assert draw_look(spec, "A") == draw_look(spec, "A")
    assert draw_look(spec, "A") != draw_look(spec, "B")
    # The trial itself (its physics) is drawn as before, whatever the world.
    assert draw_trial(4, 2, duration_s=2.0) == spec


def test_worlds_a_and_b_draw_disjoint_looks() -> None:
    a, b = _looks("A"), _looks("B")
    for name in ("table_family", "wall_family"):
        families_a = {getattr(look.room, name) for look in a}
        families_b = {getattr(look.room, name) for look in b}
        assert families_a and families_b and not families_a & families_b
    textures_a = {look.object_texture for look in a} - {None}
    textures_b = {look.object_texture for look in b} - {None}
    assert textures_a and textures_b and not textures_a & textures_b
    assert {look.depth_model for look in a} == {"D435-like"}
    assert {look.depth_model for look in b} == {"D405-like"}
    assert all(look.depth.min_range_m >= 0.105 for look in a)
    assert all(look.depth.min_range_m == pytest.approx(0.07) for look in b)
    # Fingers: saturated colours in A, greys in B.
    for looks, (low, high) in ((a, WORLDS["A"].finger_saturation), (b, (0.0, 0.121))):
        rgb = np.array([look.fingers.rgba[:3] for look in looks])
        saturation = (rgb.max(axis=1) - rgb.min(axis=1)) / np.maximum(rgb.max(axis=1), 1e-9)
        assert np.all(saturation >= low - 1e-6) and np.all(saturation <= high + 1e-6)
    for looks, world in ((a, "A"), (b, "B")):
        fovs = [look.mount.vertical_fov_deg for look in looks]
        low, high = WORLDS[world].vertical_fov_deg
        assert low <= min(fovs) and max(fovs) <= high
        # Both brightening and dimming happen, in a good share of the trials.
        changes = np.array([look.light_change for look in looks])
        assert (changes > 0).sum() >= 4 and (changes < 0).sum() >= 4
        assert any(look.transparent is not None for look in looks)


@pytest.mark.parametrize("family", SURFACE_FAMILIES)
def test_surface_textures_have_their_colour_and_some_structure(family: str) -> None:
    colour = (0.6, 0.4, 0.2)
    image = surface_texture(family, np.random.default_rng(3), colour, 64)
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    again = surface_texture(family, np.random.default_rng(3), colour, 64)
    assert np.array_equal(image, again)
    mean = image.reshape(-1, 3).mean(axis=0) / 255
    assert mean[0] > mean[1] > mean[2]  # the colour's order of channels
    assert image[..., 0].std() > 1.0
    with pytest.raises(InputError, match="family"):
        surface_texture("lava", np.random.default_rng(3), colour, 64)


@pytest.mark.parametrize(("world", "index"), [("A", 0), ("B", 0), ("B", 5)])
def test_the_trials_finger_calibration_matches_its_rendered_fingers(world: str, index: int) -> None:
    spec = draw_trial(3, index, kind="stable", duration_s=2.0)
    look = draw_look(spec, world)
    assert look is not None
    intrinsics = intrinsics_for(320, 240, look.mount.vertical_fov_deg)
    left, right = finger_calibration(intrinsics, look=look)
    model = FingerModel.from_params(
        load_config(
            None,
            [
                f"slip.fingers.left_closure_to_x_px={[list(p) for p in left]}",
                f"slip.fingers.right_closure_to_x_px={[list(p) for p in right]}",
            ],
        ).slip.fingers
    )
    with GraspWorld(spec, look) as world_:
        world_.step_to(1.0)
        state = world_.state()
        rendered = world_.render(world_.wrist_view(intrinsics, state.palm2world), masks=True)
    x_left, x_right = model.positions_px(GripperState(*state.closures))
    assert rendered.gripper_mask is not None and rendered.object_mask is not None
    assert rendered.gripper_mask.any(axis=1)[intrinsics.height // 2 :].any()  # fingers in view
    rows = np.nonzero(rendered.object_mask.any(axis=1) & rendered.gripper_mask.any(axis=1))[0]
    assert rows.size > 5
    xs = np.nonzero(rendered.object_mask[rows[-1]])[0]
    assert xs.min() == pytest.approx(x_left, abs=6)
    assert xs.max() == pytest.approx(x_right, abs=6)


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(path.relative_to(folder)): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(folder.rglob("*"))
        if path.is_file() and path.name != "trials.csv"  # its last column is wall time
    }


@pytest.fixture(scope="module")
def datasets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Trial 0 of seed 1 in worlds A (twice) and B, and in the preset world."""
    out = tmp_path_factory.mktemp("worlds")
    for name, world in (("A", "A"), ("A2", "A"), ("B", "B"), ("preset", "preset")):
        simulate_dataset(out / name, 1, seed=1, params=SimulationParams(**TINY, world=world))
    return {name: out / name for name in ("A", "A2", "B", "preset")}


def test_world_a_is_deterministic(datasets: dict[str, Path]) -> None:
    assert _digest(datasets["A"]) == _digest(datasets["A2"])
    assert _digest(datasets["A"]) != _digest(datasets["B"])


def test_trial_zero_of_a_and_b_records_different_looks(datasets: dict[str, Path]) -> None:
    docs = {
        name: json.loads((datasets[name] / "wrist/trial-0000/simulation.json").read_text())
        for name in ("A", "B")
    }
    a, b = docs["A"]["world"], docs["B"]["world"]
    assert (a["world"], b["world"]) == ("A", "B")
    assert docs["A"]["simulation"]["world"] == "A"
    assert a["room"]["table_family"] in WORLDS["A"].table_families
    assert b["room"]["table_family"] in WORLDS["B"].table_families
    assert (a["depth_model"], b["depth_model"]) == ("D435-like", "D405-like")
    assert a["mount"] != b["mount"]
    # The physics is the same trial's in both worlds (up to rounding: the extra bodies
    # of a look change the order of the solver's sums), and so are its labels.
    assert docs["A"]["trial"] == docs["B"]["trial"]
    la, lb = docs["A"]["labels"], docs["B"]["labels"]
    for key in ("slip", "onset_frame", "held_at_end", "lift_frame"):
        assert la[key] == lb[key]
    assert la["max_displacement_m"] == pytest.approx(lb["max_displacement_m"], abs=1e-6)


@pytest.mark.parametrize("name", ["A", "B"])
def test_trials_csv_and_sequence_json_describe_the_worlds_object(
    datasets: dict[str, Path], name: str
) -> None:
    import csv

    look = draw_look(draw_trial(1, 0, duration_s=2.0), name)
    assert look is not None
    (row,) = csv.DictReader((datasets[name] / "trials.csv").open())
    assert row["object"] == look.object_name(draw_trial(1, 0, duration_s=2.0))
    assert row["textured"] == str(int(look.object_texture is not None))
    info = SequenceSource(datasets[name] / "wrist/trial-0000").info.object
    assert info.name == row["object"]
    assert info.transparent is (look.transparent is not None)


@pytest.mark.parametrize("name", ["A", "B"])
def test_intrinsics_match_the_trials_field_of_view(datasets: dict[str, Path], name: str) -> None:
    folder = datasets[name] / "wrist/trial-0000"
    doc = json.loads((folder / "simulation.json").read_text())
    fov = doc["world"]["mount"]["vertical_fov_deg"]
    intrinsics = SequenceSource(folder).info.intrinsics
    assert intrinsics is not None
    assert intrinsics.fy == pytest.approx((72 / 2) / math.tan(math.radians(fov) / 2))
    assert intrinsics == intrinsics_for(96, 72, fov)


@pytest.mark.parametrize("name", ["A", "B"])
def test_each_trial_has_its_own_finger_calibration(datasets: dict[str, Path], name: str) -> None:
    root = datasets[name]
    assert not (root / "gripper.toml").exists()  # no dataset-wide one: it would be wrong
    folder = root / "wrist/trial-0000"
    fingers = load_config(folder / "gripper.toml", []).slip.fingers
    doc = json.loads((folder / "simulation.json").read_text())
    expected = doc["world"]["wrist_finger_calibration"]
    for got, want in (
        (fingers.left_closure_to_x_px, expected["left"]),
        (fingers.right_closure_to_x_px, expected["right"]),
    ):
        assert np.allclose(np.array(got, dtype=float), np.array(want, dtype=float), atol=0.006)


def test_the_preset_world_writes_what_it_always_did(datasets: dict[str, Path]) -> None:
    root = datasets["preset"]
    assert (root / "gripper.toml").is_file()
    folder = root / "wrist/trial-0000"
    assert not (folder / "gripper.toml").exists()
    doc = json.loads((folder / "simulation.json").read_text())
    assert "world" not in doc and "world" not in doc["simulation"]
    assert SequenceSource(folder).info.intrinsics == intrinsics_for(96, 72, 42.0)


def test_a_transparent_object_shows_what_is_behind_it(tmp_path: Path) -> None:
    params = SimulationParams(width=160, height=120, duration_s=2.0, world="A")
    spec = draw_trial(1, TRANSPARENT_INDEX, kind="stable", duration_s=2.0)
    look = draw_look(spec, "A")
    assert look is not None and look.transparent is not None
    result = simulate_trial(spec, tmp_path, params)
    source = SequenceSource(result.sequences[0])
    assert source.info.object.transparent is True and source.info.object.textured is False
    frame = 30
    written = list(source)[frame]
    intrinsics = source.info.intrinsics
    assert intrinsics is not None
    with GraspWorld(spec, look) as world:
        world.step_to(frame / spec.fps)
        view = world.wrist_view(intrinsics, world.state().palm2world)
        light = look.light_at(frame / spec.fps)
        seen = world.render(view, light=light, masks=True)
        behind = world.render(view, light=light, without_object=True)
    mask = seen.object_mask
    assert mask is not None and mask.sum() > 200
    depth = written.depth
    assert depth is not None
    inside = depth[mask]
    missing = ~np.isfinite(inside)
    assert missing.mean() > 0.5
    # Where it reads, it mostly reads what is behind the object, not its surface.
    read = ~missing
    to_behind = np.abs(inside[read] - behind.depth_m[mask][read])
    to_surface = np.abs(inside[read] - seen.depth_m[mask][read])
    assert (missing.sum() + (to_behind < to_surface).sum()) / mask.sum() > 0.85
    # Its colour is mostly what is behind it.
    colour = written.colour.astype(float)[mask]
    assert np.abs(colour - behind.colour[mask]).mean() < np.abs(colour - seen.colour[mask]).mean()


def test_the_command_rejects_an_unknown_world_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", str(tmp_path / "x"), "--world", "C", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == "gripsight: error: --world: expected one of preset, A, B, got 'C'\n"
    assert not (tmp_path / "x").exists()


def test_the_head_camera_moves_and_its_calibration_masks_still_fit(tmp_path: Path) -> None:
    from gripsight.sources.calibration import calibrate_folder

    # World A: saturated grippers that colour calibration can tell from the room (B's
    # grey ones against grey rooms are meant to be hard).
    params = SimulationParams(width=160, height=120, duration_s=2.0, cameras=("head",), world="A")
    spec = draw_trial(1, 0, kind="stable", duration_s=2.0)
    looks = [draw_look(draw_trial(1, i, duration_s=2.0), "A") for i in range(2)]
    assert looks[0] is not None and looks[1] is not None
    assert looks[0].head != looks[1].head
    result = simulate_trial(spec, tmp_path, params)
    folder = result.sequences[0]
    doc = json.loads((folder / "simulation.json").read_text())
    fov = doc["world"]["head"]["vertical_fov_deg"]
    assert SequenceSource(folder).info.intrinsics == intrinsics_for(160, 120, fov)
    assert doc["world"]["head_intrinsics"] == json.loads(
        json.dumps(intrinsics_for(160, 120, fov).__dict__)
    )
    # The first calibration mask is the gripper as the moved head camera saw it.
    import cv2

    written = cv2.imread(str(folder / "calibration/000_mask.png"), cv2.IMREAD_GRAYSCALE) > 0
    with GraspWorld(spec, looks[0]) as world:
        world.step_to(0.0)
        intrinsics = SequenceSource(folder).info.intrinsics
        assert intrinsics is not None
        rendered = world.render(world.head_view(intrinsics), masks=True)
    assert rendered.gripper_mask is not None and rendered.gripper_mask.sum() > 100
    assert np.array_equal(written, rendered.gripper_mask)
    # Colour calibration finds the gripper inside its masks (A's warm tables, like the
    # gripper, are what make its false alarms).
    _, report, _ = calibrate_folder(folder / "calibration")
    assert report.true_positive_rate > 0.95


def test_the_command_to_finish_an_unfinished_dataset_keeps_its_world() -> None:
    from gripsight.cli.simulate import _command
    from gripsight.synthetic.physics.generate import dataset_settings

    for world, expected in (("B", " --world B"), ("preset", "")):
        params = SimulationParams(**TINY, world=world)
        settings = dataset_settings(3, seed=1, params=params, kind=None)
        line = _command(Path("sim"), settings)
        assert line.endswith("--fps 30" + expected)
    preset = dataset_settings(3, seed=1, params=SimulationParams(**TINY), kind=None)
    assert "world" not in preset["simulation"]  # type: ignore[operator]
