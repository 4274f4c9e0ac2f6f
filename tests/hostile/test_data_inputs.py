"""Hostile inputs: configuration files and values, sequence folders, datasets and frame
sizes that change under a streaming detector.

Every problem is refused with one line ``gripsight: error: <input>: <problem>`` (exit 2
for configuration, 1 for data), or, inside a stream, reported as a frame that is not
valid, after which the stream recovers.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tracemalloc
import typing
from pathlib import Path
from typing import Annotated, Any

import cv2
import numpy as np
import pytest

from gripsight.config import (
    Config,
    MotionParams,
    Range,
    RegionParams,
    TactileParams,
    TactilePreprocessParams,
    VisionMotionParams,
    config_to_toml,
    load_config,
    preset_config,
)
from gripsight.errors import ConfigError, SourceError
from gripsight.evaluation.execute import find_sequences
from gripsight.frames import Frame
from gripsight.grasp.monitor import GraspMonitor
from gripsight.sinks.sequence import SequenceWriter
from gripsight.slip.detector import SlipDetector
from gripsight.sources.sequence import SequenceSource
from gripsight.synthetic.head import HeadScene, render_head_view
from gripsight.tactile.tracker import TactileTracker

FPS = 30.0
FRAMES = 3


def gripsight(*args: str | Path) -> subprocess.CompletedProcess[str]:
    # The timeout only guards the test run against a hang; nothing depends on time.
    return subprocess.run(
        [sys.executable, "-m", "gripsight", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
        stdin=subprocess.DEVNULL,
    )


def assert_one_line_error(
    result: subprocess.CompletedProcess[str], status: int, *needles: str
) -> str:
    assert result.returncode == status, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("gripsight: error: "), lines[0]
    assert "Traceback" not in result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def write_sequence(path: Path, *, frames: int = FRAMES, height: int = 24, width: int = 32) -> Path:
    rng = np.random.default_rng(11)
    with SequenceWriter(path, fps=FPS) as writer:
        for index in range(frames):
            colour = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
            writer.write(Frame(colour, None, index / FPS, index))
    return path


def edit_json(path: Path, **changes: Any) -> None:
    json_path = path / "sequence.json"
    document = json.loads(json_path.read_text())
    document.update(changes)
    json_path.write_text(json.dumps(document))


# --------------------------------------------------------------------------- configuration


def test_a_config_file_of_binary_bytes_is_refused_in_one_line(tmp_path: Path) -> None:
    config = tmp_path / "binary.toml"
    config.write_bytes(bytes(range(256)) * 4)
    line = assert_one_line_error(
        gripsight("config", "show", "--config", config), 2, "binary.toml", "UTF-8"
    )
    assert "undecodable" in line


def test_a_config_fifo_nobody_writes_to_is_refused_without_opening_it(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    assert_one_line_error(gripsight("config", "show", "--config", fifo), 2, "pipe.toml", "FIFO")


def test_a_config_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="expected a configuration file, got a folder"):
        load_config(tmp_path)


def test_a_config_nested_too_deeply_is_refused(tmp_path: Path) -> None:
    config = tmp_path / "deep.toml"
    config.write_text("v = " + "[" * 50_000 + "]" * 50_000 + "\n")
    with pytest.raises(ConfigError, match="deep.toml: not valid TOML: .* nested too deeply"):
        load_config(config)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("slip.threshold_px=inf", "slip.threshold_px: expected a finite number >= 0, got inf"),
        ("slip.threshold_px=nan", "slip.threshold_px: expected a finite number >= 0, got nan"),
        ("slip.threshold_px=-0.5", "slip.threshold_px: expected >= 0, got -0.5"),
        ("slip.flow.scale=0", "slip.flow.scale: expected in (0, 1], got 0.0"),
        ("slip.flow.crop_margin_px=-1",
         "slip.flow.crop_margin_px: expected an integer >= 0, got -1"),
        ("slip.layers=[1, 0]", "slip.layers[1]: expected an integer >= 1, got 0"),
        ("slip.filter.cutoff_hz=-inf", "slip.filter.cutoff_hz: expected a finite number > 0"),
        ("grasp.min_inside_fraction=1.5", "grasp.min_inside_fraction: expected in (0, 1]"),
        ("grasp.gripper_lab.a_max=256",
         "grasp.gripper_lab.a_max: expected an integer in [0, 255], got 256"),
        ("tactile.lk.quality_level=1", "tactile.lk.quality_level: expected in (0, 1), got 1.0"),
        ("tactile.reference_frame=-3", "tactile.reference_frame: expected an integer >= 0, got -3"),
        ("motion.vision.ransac_threshold_sigmas=nan",
         "motion.vision.ransac_threshold_sigmas: expected a finite number, got nan"),
    ],
)
def test_a_value_outside_its_range_is_refused_naming_key_and_range(
    override: str, message: str
) -> None:
    with pytest.raises(ConfigError) as raised:
        load_config(overrides=[override])
    assert str(raised.value).startswith(f"--set: {message}")


def test_inf_on_the_command_line_is_one_line_exit_2() -> None:
    assert_one_line_error(
        gripsight("slip", "--set", "slip.threshold_px=inf", "missing-source"),
        2,
        "--set: slip.threshold_px: expected a finite number >= 0, got inf",
    )


def test_a_config_file_with_inf_is_refused_naming_file_key_and_range(tmp_path: Path) -> None:
    config = tmp_path / "inf.toml"
    config.write_text("[slip]\nthreshold_px = inf\n")
    assert_one_line_error(
        gripsight("config", "show", "--config", config),
        2,
        "inf.toml: slip.threshold_px: expected a finite number >= 0, got inf",
    )


@pytest.mark.parametrize("preset", ["gripsight", "paper"])
def test_every_preset_lies_inside_its_own_ranges(tmp_path: Path, preset: str) -> None:
    config = tmp_path / "preset.toml"
    config.write_text(config_to_toml(preset_config(preset)))  # type: ignore[arg-type]
    assert load_config(config, preset=preset) == preset_config(preset)  # type: ignore[arg-type]


def _numeric_keys(cls: type, prefix: str) -> list[tuple[str, Any, type]]:
    """``(key, hint, declaring class)`` of every numeric field below ``cls``."""
    out: list[tuple[str, Any, type]] = []
    hints = typing.get_type_hints(cls, include_extras=True)
    for field in dataclasses.fields(cls):
        hint = hints[field.name]
        base = typing.get_args(hint)[0] if typing.get_origin(hint) is Annotated else hint
        if dataclasses.is_dataclass(base) and isinstance(base, type):
            out += _numeric_keys(base, f"{prefix}{field.name}.")
            continue
        item = typing.get_args(base)[0] if typing.get_origin(base) is tuple else None
        item_base = typing.get_args(item)[0] if typing.get_origin(item) is Annotated else item
        if item_base not in (int, float) and typing.get_origin(item_base) is not tuple:
            item = None
        if base in (int, float) or item is not None:
            out.append((f"{prefix}{field.name}", item if item is not None else hint, cls))
    return out


def test_every_numeric_key_declares_its_range() -> None:
    unranged = []
    for key, hint, cls in _numeric_keys(Config, ""):
        if cls in (MotionParams, VisionMotionParams) or typing.get_origin(hint) is tuple:
            continue  # motion's own checks; finger calibration pairs are (closure, x) rows
        extras = typing.get_args(hint)[1:] if typing.get_origin(hint) is Annotated else ()
        if not any(isinstance(extra, Range) for extra in extras):
            unranged.append(key)
    assert unranged == []


# --------------------------------------------------------------------------- sequence folders


def test_a_huge_frame_claim_costs_nothing_and_is_one_line(tmp_path: Path) -> None:
    sequence = write_sequence(tmp_path / "claims")
    edit_json(sequence, frames=10**8)
    tracemalloc.start()
    try:
        with pytest.raises(SourceError) as raised:
            SequenceSource(sequence)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # A list of the missing indices alone would take gigabytes.
    assert peak < 5_000_000
    assert str(raised.value).count("\n") == 0
    assert "missing 99999997 starting at 000003" in str(raised.value)
    assert_one_line_error(
        gripsight("info", sequence), 1, "rgb", "as sequence.json says", "missing 99999997"
    )


def test_a_small_frame_claim_mismatch_names_the_first_gap(tmp_path: Path) -> None:
    sequence = write_sequence(tmp_path / "gap", frames=4)
    (sequence / "rgb" / "000001.png").unlink()
    with pytest.raises(SourceError, match="missing 1 starting at 000001"):
        SequenceSource(sequence)


def write_gripper(sequence: Path, stamps: list[float]) -> None:
    rows = [f"{index},{stamp},0.1,0.1" for index, stamp in enumerate(stamps)]
    text = "frame,stamp_s,left_closure,right_closure\n" + "\n".join(rows) + "\n"
    (sequence / "gripper.csv").write_text(text)


@pytest.mark.parametrize(
    ("stamps", "line"),
    [([0.0, 0.2, 0.1], "line 4: stamp_s"), ([0.0, 0.1, 0.1], "line 4: stamp_s")],
    ids=["unsorted", "repeated"],
)
def test_gripper_stamps_that_do_not_increase_are_refused(
    tmp_path: Path, stamps: list[float], line: str
) -> None:
    sequence = write_sequence(tmp_path / "stamps")
    write_gripper(sequence, stamps)
    assert_one_line_error(gripsight("info", sequence), 1, "gripper.csv", line, "frame 2")


def test_increasing_gripper_stamps_are_read(tmp_path: Path) -> None:
    sequence = write_sequence(tmp_path / "ok")
    write_gripper(sequence, [5.0, 5.5, 5.75])
    assert [frame.stamp_s for frame in SequenceSource(sequence)] == [5.0, 5.5, 5.75]


def test_depth_that_is_a_file_is_refused(tmp_path: Path) -> None:
    sequence = write_sequence(tmp_path / "depthfile")
    (sequence / "depth").write_bytes(b"not a folder")
    assert_one_line_error(
        gripsight("info", sequence), 1, "depth: expected a folder of depth frames, got a file"
    )


def test_a_gripper_csv_fifo_is_refused_without_opening_it(tmp_path: Path) -> None:
    sequence = write_sequence(tmp_path / "fifo")
    os.mkfifo(sequence / "gripper.csv")
    assert_one_line_error(
        gripsight("info", sequence), 1, "gripper.csv: expected a file, got a FIFO"
    )


def test_intrinsics_that_do_not_match_the_images_are_refused(tmp_path: Path) -> None:
    sequence = write_sequence(tmp_path / "intrinsics")
    edit_json(
        sequence,
        intrinsics={"width": 640, "height": 480, "fx": 600.0, "fy": 600.0, "cx": 320.0,
                    "cy": 240.0},
    )
    assert_one_line_error(
        gripsight("info", sequence), 1, "sequence.json: intrinsics", "32x24", "640x480"
    )


def test_matching_intrinsics_are_accepted(tmp_path: Path) -> None:
    sequence = write_sequence(tmp_path / "fine")
    edit_json(
        sequence,
        intrinsics={"width": 32, "height": 24, "fx": 30.0, "fy": 30.0, "cx": 16.0, "cy": 12.0},
    )
    source = SequenceSource(sequence)
    assert source.info.intrinsics is not None and source.info.intrinsics.width == 32


def test_an_onset_past_the_end_is_refused(tmp_path: Path) -> None:
    sequence = write_sequence(tmp_path / "onset")
    edit_json(sequence, label={"slip": True, "onset_frame": FRAMES})
    assert_one_line_error(
        gripsight("info", sequence), 1, "label.onset_frame", f"< {FRAMES} frames", "got 3"
    )


def test_a_dataset_with_a_symlink_loop_is_refused(tmp_path: Path) -> None:
    dataset = tmp_path / "dataset"
    write_sequence(dataset / "a" / "seq")
    (dataset / "a" / "loop").symlink_to("..", target_is_directory=True)
    assert_one_line_error(
        gripsight("evaluate", dataset, "--quiet"), 1, "loop", "symbolic link loop"
    )


def test_a_loop_deeper_down_is_refused_naming_the_link(tmp_path: Path) -> None:
    dataset = tmp_path / "dataset"
    write_sequence(dataset / "a" / "b" / "seq")
    (dataset / "a" / "b" / "up").symlink_to(dataset / "a", target_is_directory=True)
    with pytest.raises(SourceError, match=r"b/up: a symbolic link loop back to .*/dataset/a;"):
        find_sequences(dataset)


def test_two_links_to_one_sequence_give_two_names(tmp_path: Path) -> None:
    dataset = tmp_path / "dataset"
    write_sequence(dataset / "a" / "seq")
    (dataset / "b").symlink_to(dataset / "a", target_is_directory=True)
    assert [name for _, name in find_sequences(dataset)] == ["a/seq", "b/seq"]


def test_a_link_to_a_folder_outside_is_followed_once(tmp_path: Path) -> None:
    write_sequence(tmp_path / "elsewhere" / "seq")
    dataset = tmp_path / "dataset"
    dataset.mkdir()
    (dataset / "linked").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    assert [name for _, name in find_sequences(dataset)] == ["linked/seq"]


# --------------------------------------------------------------------------- frame sizes


def textured_frame(index: int, height: int, width: int) -> Frame:
    rng = np.random.default_rng(100 + index)
    colour = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    depth = np.full((height, width), 0.2, dtype=np.float32)  # all near: one big object
    return Frame(colour, depth, index / FPS, index)


BIG, SMALL, DOT = (60, 80), (30, 40), (1, 1)


@pytest.mark.parametrize("camera", ["eye-in-hand", "external"])
def test_slip_detector_restarts_on_a_size_change(camera: str) -> None:
    detector = SlipDetector(camera=camera)  # type: ignore[arg-type]
    sizes = [BIG, BIG, SMALL, SMALL, BIG, BIG]
    events = [detector.update(textured_frame(i, *s)) for i, s in enumerate(sizes)]
    assert [e.valid for e in events] == [False, True, False, True, False, True]
    assert events[2].reason == "frame size changed from 80x60 to 40x30"
    assert events[4].reason == "frame size changed from 40x30 to 80x60"


def test_slip_detector_survives_a_one_pixel_frame() -> None:
    detector = SlipDetector()
    sizes = [BIG, BIG, DOT, BIG, BIG]
    events = [detector.update(textured_frame(i, *s)) for i, s in enumerate(sizes)]
    assert [e.valid for e in events] == [False, True, False, False, True]
    assert events[2].reason == "frame size changed from 80x60 to 1x1"
    assert events[3].reason == "frame size changed from 1x1 to 80x60"


def test_slip_detector_reports_frames_too_small_for_dis() -> None:
    detector = SlipDetector()
    mask = np.ones(DOT, dtype=bool)
    events = [detector.update(textured_frame(i, *DOT), object_mask=mask) for i in range(2)]
    assert events[1].valid is False
    assert events[1].reason is not None and "too small for DIS flow" in events[1].reason


def test_slip_detector_grows_a_tiny_box_to_what_dis_needs() -> None:
    detector = SlipDetector(load_config(overrides=["slip.flow.crop_margin_px=0"]).slip)
    mask = np.zeros(BIG, dtype=bool)
    mask[30:33, 40:43] = True  # a 3 x 3 object: its box is below DIS's 12 x 12
    events = [detector.update(textured_frame(i, *BIG), object_mask=mask) for i in range(2)]
    assert events[1].valid is True


def test_tactile_tracker_takes_a_new_reference_on_a_size_change() -> None:
    tracker = TactileTracker()
    sizes = [BIG, BIG, SMALL, SMALL, DOT, BIG]
    events = [tracker.update(textured_frame(i, *s)) for i, s in enumerate(sizes)]
    assert [e.valid for e in events] == [True, True, False, True, False, False]
    assert events[2].reason == "frame size changed from 80x60 to 40x30: new reference frame"
    assert events[5].reason == "frame size changed from 1x1 to 80x60: new reference frame"
    assert tracker.reference_index == 5
    assert tracker.update(textured_frame(6, *BIG)).valid is True


def test_tactile_tracker_with_a_region_that_no_longer_fits_recovers() -> None:
    region = RegionParams(shape="rectangle", box_px=(10, 10, 50, 40))
    params = TactileParams(preprocess=TactilePreprocessParams(region=region))
    tracker = TactileTracker(params)
    sizes = [BIG, DOT, DOT, BIG, BIG]
    events = [tracker.update(textured_frame(i, *s)) for i, s in enumerate(sizes)]
    assert [e.valid for e in events] == [True, False, False, False, True]
    assert events[1].reason is not None and "lies outside the 1x1 image" in events[1].reason


def test_grasp_monitor_judges_any_size_without_raising() -> None:
    view = render_head_view(HeadScene(grasp_frame=0), 0).frame
    assert view.depth is not None
    monitor = GraspMonitor()
    analyses = []
    for height, width in [(480, 640), (1, 1), (1, 7), (7, 1), (2, 2), (480, 640)]:
        colour = cv2.resize(view.colour, (width, height), interpolation=cv2.INTER_AREA)
        depth = cv2.resize(view.depth, (width, height), interpolation=cv2.INTER_NEAREST)
        analyses.append(monitor.analyse(Frame(colour, depth, 0.0, len(analyses))))
    events = [a.event for a in analyses]
    assert [e.valid for e in events] == [True, False, False, False, False, True]
    assert all(e.reason for e in events[1:5])
    # Each full-size frame on its own is held (the reported state waits for the
    # hysteresis).
    assert analyses[0].raw_held and analyses[-1].raw_held
