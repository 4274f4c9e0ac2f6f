"""The grasp monitor on every second pixel (``grasp.pixel_step``, the default)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gripsight.config import GraspParams, load_config, preset_config
from gripsight.errors import ConfigError, InputError
from gripsight.grasp import GraspMonitor, assess_grasp
from gripsight.grasp.monitor import at_frame_size
from gripsight.synthetic.head import HeadScene, SyntheticHeadSource, render_head_view

EVERY = GraspParams(pixel_step=1)
STEP = GraspParams(pixel_step=2)

#: Held, empty, resting on the table (not held), after a drop: (scene, frame).
SCENES = [
    (HeadScene(seed=1, grasp_frame=0), 5),
    (HeadScene(seed=2, grasp_frame=None), 3),
    (HeadScene(seed=2, grasp_frame=None, rest_on_table=True), 5),
    (HeadScene(seed=3, grasp_frame=0, drop_frame=3), 8),
    (HeadScene(seed=4, grasp_frame=0, width=320, height=240), 2),
]


def test_the_default_judges_every_second_pixel() -> None:
    assert GraspParams().pixel_step == 2
    assert preset_config("paper").grasp.pixel_step == 1  # S2: every pixel


@pytest.mark.parametrize(("scene", "index"), SCENES)
def test_every_second_pixel_gives_the_verdict_and_contact_length_of_every_pixel(
    scene: HeadScene, index: int
) -> None:
    frame = render_head_view(scene, index).frame
    every = assess_grasp(frame.colour, frame.depth, params=EVERY)
    step = assess_grasp(frame.colour, frame.depth, params=STEP)
    assert step.valid == every.valid and step.held == every.held
    if every.held:
        # The held rule is in metres: a quarter of the pixels, about the same length,
        # far above the rule's 2 cm. Coarser pixels read it shorter (640 x 480: 0.52 ->
        # 0.42 m; 320 x 240: 0.49 -> 0.31 m): the depth edges between finger and object,
        # which belong to neither, are as many pixels wide, so more metres.
        assert 0.5 * every.contact_length_m <= step.contact_length_m <= every.contact_length_m
        assert step.contact_length_m > 5 * STEP.min_contact_length_m
        assert step.gripper_pixels == pytest.approx(every.gripper_pixels / 4, rel=0.25)
    else:
        assert step.contact_length_m < STEP.min_contact_length_m


def test_the_masks_are_at_the_resolution_judged_and_scale_back_to_the_frame() -> None:
    v = render_head_view(HeadScene(seed=1, grasp_frame=0), 0)
    height, width = v.frame.colour.shape[:2]
    status = assess_grasp(v.frame.colour, v.frame.depth, params=STEP)
    assert status.pixel_step == 2
    for name in ("lab_mask", "edges", "arm", "gripper", "objects", "contacts"):
        mask = getattr(status, name)
        assert mask is not None and mask.shape == (height // 2, width // 2), name
    gripper = at_frame_size(status.gripper, status.pixel_step, v.frame.colour.shape)
    assert gripper.shape == (height, width)
    # The gripper at the frame's size is the gripper, to a pixel or two at its borders.
    assert (gripper & v.gripper_mask).sum() > 0.95 * v.gripper_mask.sum()
    assert (gripper & ~v.gripper_mask).sum() < 0.05 * v.gripper_mask.sum()
    # A frame of odd size: the last row and column are sampled too.
    odd = assess_grasp(v.frame.colour[:-1, :-3], v.frame.depth[:-1, :-3], params=STEP)
    assert odd.gripper is not None and odd.gripper.shape == (height // 2, (width - 3 + 1) // 2)
    assert at_frame_size(odd.gripper, 2, (height - 1, width - 3)).shape == (height - 1, width - 3)


def test_at_frame_size_repeats_each_pixel_over_its_square_and_checks_the_shape() -> None:
    rng = np.random.default_rng(0)
    mask = rng.random((5, 7)) > 0.5
    big = at_frame_size(mask, 3, (14, 20, 3))
    assert big.shape == (14, 20)
    assert np.array_equal(big[::3, ::3], mask)
    assert np.array_equal(big, np.kron(mask, np.ones((3, 3), bool))[:14, :20])
    assert at_frame_size(mask, 1, (5, 7)) is mask
    with pytest.raises(InputError, match="expected shape"):
        at_frame_size(mask, 2, (14, 20))
    with pytest.raises(InputError, match="expected shape"):
        at_frame_size(mask, 1, (6, 7))


def test_the_monitor_follows_a_grasp_and_a_drop_on_every_second_pixel() -> None:
    scene = HeadScene(frames=16, seed=12, grasp_frame=4, drop_frame=11)
    for params in (EVERY, STEP):
        monitor = GraspMonitor(replace(params, enter_frames=1, leave_frames=1))
        held = [monitor.update(frame).held for frame in SyntheticHeadSource(scene)]
        assert held == [False] * 4 + [True] * 7 + [False] * 5, params.pixel_step


@pytest.mark.parametrize("value", [0, 9])
def test_a_pixel_step_out_of_range_is_refused_naming_the_key(value: int, tmp_path) -> None:
    with pytest.raises(ConfigError, match="grasp.pixel_step"):
        GraspParams(pixel_step=value)
    path = tmp_path / "c.toml"
    path.write_text(f"[grasp]\npixel_step = {value}\n")
    with pytest.raises(ConfigError, match="grasp.pixel_step"):
        load_config(path)
