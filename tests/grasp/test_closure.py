"""Held from the gripper's finger readings, alone and joined with the camera's verdict."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gripsight.config import ClosureParams, GraspParams, apply_overrides, preset_config
from gripsight.errors import ConfigError
from gripsight.frames import Frame, GripperState
from gripsight.grasp import GraspMonitor
from gripsight.grasp.closure import closure_of, fingers_on_object
from gripsight.sinks.sequence import SequenceWriter, write_calibration_images
from gripsight.synthetic.head import render_calibration_images

from .conftest import view

FPS = 30.0


@pytest.mark.parametrize(
    "closure, before, held",
    [
        (0.60, 0.60, True),  # stopped half closed: something between the fingers
        (0.64, 0.60, False),  # closing at 1.2 per second: not there yet
        (0.603, 0.60, True),  # creeping (0.09 per second): a soft object yielding
        (0.606, 0.60, False),  # 0.18 per second: still closing, slowly
        (1.00, 0.96, False),  # closed: nothing between the fingers
        (0.97, 0.97, False),  # stopped, but past closed_above: a sheet is too thin
        (0.00, 0.00, False),  # open
        (0.30, 0.34, False),  # opening at 1.2 per second: a release
        (0.33, 0.34, True),  # opening at 0.3 per second: a loosened grip still holds
    ],
)
def test_the_fingers_stopped_on_something(closure: float, before: float, held: bool) -> None:
    assert fingers_on_object(closure, 1.0 / FPS, (0.0, before)) is held


def test_a_one_count_jitter_of_an_8_bit_position_is_still() -> None:
    count = 1 / 255
    assert fingers_on_object(0.6 + count, 1 / FPS, (0.0, 0.6))
    assert fingers_on_object(0.6 + count, 1 / 120, (0.0, 0.6))  # however fast the camera
    assert not fingers_on_object(0.6 + 2 * count, 1 / FPS, (0.0, 0.6))  # 0.24 per second


def test_a_first_reading_or_a_repeated_stamp_is_read_as_still() -> None:
    assert fingers_on_object(0.5, 0.0, None)
    assert fingers_on_object(0.5, 2.0, (2.0, 0.1))  # no time passed: no rate
    assert not fingers_on_object(0.99, 0.0, None)
    assert closure_of(GripperState(0.4, 0.6)) == pytest.approx(0.5)


def _closures() -> list[float]:
    """Close at 1.2 per second onto an object at 0.6, hold, then run on to closed."""
    closing = [min(0.6, 0.04 * i) for i in range(16)]  # reaches 0.6 at frame 15
    held = [0.6] * 10  # frames 16-25
    dropped = [min(1.0, 0.6 + 0.04 * (i + 1)) for i in range(14)]  # frames 26-39
    return closing + held + dropped


def _frames(colour: np.ndarray, depth: np.ndarray | None) -> list[Frame]:
    return [
        Frame(
            colour=colour,
            depth=depth,
            stamp_s=i / FPS,
            index=i,
            gripper=GripperState(c, c),
        )
        for i, c in enumerate(_closures())
    ]


def test_readings_decide_where_the_camera_cannot_judge() -> None:
    colour = view(grasp_frame=0).frame.colour
    frames = _frames(colour, None)  # no depth: the camera cannot judge any frame
    monitor = GraspMonitor()
    events = [monitor.update(f) for f in frames]
    # Held from the first frame the closure stopped (15: 0.56 -> 0.60 still closed at
    # 1.2 per second) to the last before it ran on (26 already closes again).
    assert [e.held for e in events] == [False] * 16 + [True] * 10 + [False] * 14
    assert all(e.valid and e.reason == "camera: no depth" for e in events)
    camera = GraspMonitor(
        replace(GraspParams(), closure=replace(ClosureParams(), mode="ignore"))
    )
    events = [camera.update(f) for f in frames]
    assert not any(e.held or e.valid for e in events)
    assert {e.reason for e in events} == {"no depth"}


def test_confirm_needs_the_camera_and_the_readings() -> None:
    held_view = view(grasp_frame=0).frame  # the camera sees the box between the fingers
    empty_view = view(0, grasp_frame=None, rest_on_table=False).frame  # an empty gripper
    assert held_view.depth is not None
    confirm = replace(GraspParams(), closure=replace(ClosureParams(), mode="confirm"))
    for frame, reading, expected in [
        (held_view, 0.6, {"decide": True, "confirm": True, "ignore": True}),
        (held_view, 1.0, {"decide": False, "confirm": False, "ignore": True}),
        (empty_view, 0.6, {"decide": True, "confirm": False, "ignore": False}),
    ]:
        still = [
            replace(frame, index=i, stamp_s=i / FPS, gripper=GripperState(reading, reading))
            for i in range(4)
        ]
        ignore = replace(GraspParams(), closure=replace(ClosureParams(), mode="ignore"))
        for mode, params in [
            ("decide", replace(GraspParams(), enter_frames=1)),
            ("confirm", replace(confirm, enter_frames=1)),
            ("ignore", replace(ignore, enter_frames=1)),
        ]:
            monitor = GraspMonitor(params)
            analyses = [monitor.analyse(f) for f in still]
            assert analyses[-1].event.held is expected[mode], (mode, reading)
            status = analyses[-1].status
            assert status.vision_held is (frame is held_view)
            assert status.closure_held is (None if mode == "ignore" else reading < 0.95)


def test_the_paper_preset_ignores_the_readings_and_bad_values_are_refused() -> None:
    assert preset_config("paper").grasp.closure.mode == "ignore"
    assert preset_config("gripsight").grasp.closure.mode == "decide"
    with pytest.raises(ConfigError, match=r"grasp\.closure\.mode: expected one of .*decide"):
        apply_overrides(preset_config("gripsight"), ["grasp.closure.mode=always"])
    with pytest.raises(ConfigError, match=r"grasp\.closure\.open_below, closed_above"):
        apply_overrides(preset_config("gripsight"), ["grasp.closure.open_below=0.96"])
    with pytest.raises(ConfigError, match=r"grasp\.closure\.max_closing_per_s"):
        apply_overrides(preset_config("gripsight"), ["grasp.closure.max_closing_per_s=-1"])


def test_the_grasp_command_says_what_decided(tmp_path: Path) -> None:
    held_view = view(grasp_frame=0)  # the camera sees the box held on every frame
    folder = tmp_path / "seq"
    with SequenceWriter(folder, fps=FPS, intrinsics=None, camera="external") as writer:
        for frame in _frames(held_view.frame.colour, held_view.frame.depth):
            writer.write(frame)
    write_calibration_images(folder, render_calibration_images(seed=0))
    done = subprocess.run(
        [sys.executable, "-m", "gripsight", "grasp", str(folder)],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, done.stderr
    lines = dict(line.split(None, 1) for line in done.stdout.splitlines() if "  " in line)
    # The readings hold frames 16-25 only; the camera holds all 40.
    assert "held frames       10" in done.stdout
    assert "decided by        finger readings on 40 frames" in done.stdout
    assert lines["decided"].endswith("(the camera agreed on 10)")
