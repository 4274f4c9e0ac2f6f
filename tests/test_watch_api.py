"""``gripsight.watch`` and ``gripsight.watch_all`` on a synthetic head-camera sequence
written with our own writer, with its calibration/ folder."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

import gripsight
from gripsight import Config, ConfigError, SourceError, WatchEvent
from gripsight.runner import WatchSummary
from gripsight.sinks.calibration import write_calibration
from gripsight.sinks.sequence import SequenceWriter, write_calibration_images
from gripsight.sources.calibration import (
    NoGripperColour,
    read_calibration,
    resolve_gripper_colour,
)
from gripsight.synthetic.head import (
    HeadScene,
    SyntheticHeadSource,
    render_calibration_images,
)

#: Empty for 3 frames, holding from 3, lost from 8.
SCENE = HeadScene(width=320, height=240, frames=11, seed=12, grasp_frame=3, drop_frame=8)
# The monitor's hysteresis reports held on the second held frame (grasp at frame 3) and
# not held on the third frame without it (dropped at frame 8).
STATES = ["empty"] * 4 + ["holding"] * 6 + ["lost"] * 1


@pytest.fixture(scope="module")
def sequence(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The scene as a sequence folder holding calibration/."""
    folder = tmp_path_factory.mktemp("watch") / "seq"
    source = SyntheticHeadSource(SCENE)
    info = source.info
    with SequenceWriter(
        folder, fps=info.fps, intrinsics=info.intrinsics, camera=info.camera, label=info.label
    ) as writer:
        for frame in source:
            writer.write(frame)
    write_calibration_images(folder, render_calibration_images(seed=SCENE.seed))
    return folder


def test_watch_yields_one_event_per_frame(sequence: Path) -> None:
    events = list(gripsight.watch(gripsight.open_source(sequence)))
    assert all(isinstance(e, WatchEvent) for e in events)
    assert [e.frame for e in events] == list(range(SCENE.frames))
    assert [e.state for e in events] == STATES
    assert [e.held for e in events] == [s == "holding" for s in STATES]


def test_watch_takes_a_path_and_calls_back(sequence: Path) -> None:
    called: list[WatchEvent] = []
    events = gripsight.watch(str(sequence), on_event=called.append)
    first = next(events)
    assert called == [first]  # called before it is yielded, one frame at a time
    rest = list(events)
    assert called == [first, *rest]
    assert [e.state for e in called] == STATES


def test_watch_all_calls_back_for_every_frame(sequence: Path) -> None:
    called: list[WatchEvent] = []
    summary = gripsight.watch_all(sequence, called.append)
    assert isinstance(summary, WatchSummary)
    assert summary.frames == len(called) == SCENE.frames
    assert [e.state for e in called] == STATES
    assert summary.changes == ((0, "empty"), (4, "holding"), (10, "lost"))
    assert summary.states == {"holding": 6, "empty": 4, "lost": 1}


def test_a_calibration_file_gives_the_colour(sequence: Path, tmp_path: Path) -> None:
    lab, where = resolve_gripper_colour(Config().grasp, sequence=sequence)
    assert where.startswith(f"{sequence / 'calibration'} (5 images, IoU")
    toml = tmp_path / "gripper.toml"
    write_calibration(toml, lab)
    assert read_calibration(toml) == lab
    config = dataclasses.replace(Config(), grasp=dataclasses.replace(Config().grasp,
                                                                      gripper_lab=lab))
    # A generated source has no folder: the file, or the configuration, gives the colour.
    source = SyntheticHeadSource(SCENE)
    from_file = [e.state for e in gripsight.watch(source, calibration=toml)]
    from_config = [e.state for e in gripsight.watch(source, config)]
    assert from_file == from_config == STATES


def test_without_a_colour_watch_says_so_at_once(sequence: Path) -> None:
    with pytest.raises(NoGripperColour, match="no gripper colour"):
        gripsight.watch(SyntheticHeadSource(SCENE))
    with pytest.raises(ConfigError, match="no gripper colour"):
        gripsight.watch_all(SyntheticHeadSource(SCENE), print)
    # The configuration's colour is used only when no calibration is found.
    odd = dataclasses.replace(Config().grasp.gripper_lab, l_min=0, l_max=1)
    config = dataclasses.replace(
        Config(), grasp=dataclasses.replace(Config().grasp, gripper_lab=odd)
    )
    assert resolve_gripper_colour(config.grasp, sequence=sequence)[0] != odd
    assert resolve_gripper_colour(config.grasp) == (odd, "configuration")


def test_a_missing_path_fails_before_the_first_frame(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="no such file or folder"):
        gripsight.watch(tmp_path / "missing")
