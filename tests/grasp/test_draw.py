"""Pictures of the grasp monitor (S2 Fig. 10-11)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gripsight.config import GraspParams
from gripsight.grasp import assess_grasp, draw_grasp
from gripsight.grasp.draw import _BAR_PX, _PINK, _YELLOW
from gripsight.grasp.monitor import at_frame_size

from .conftest import view

FULL = replace(GraspParams(), full_frame_masks=True)


def _has(image: np.ndarray, rgb: tuple[int, int, int]) -> np.ndarray:
    return np.asarray(np.all(image == np.array(rgb, np.uint8), axis=-1))


def test_held_frame_shows_contact_points_and_arm_contour() -> None:
    v = view(grasp_frame=0)
    colour = v.frame.colour
    before = colour.copy()
    status = assess_grasp(colour, v.frame.depth, params=FULL)
    picture = draw_grasp(colour, status, title="#0")
    assert np.array_equal(colour, before)  # the frame is not painted on
    assert picture.shape == colour.shape and picture.dtype == np.uint8
    assert status.contacts is not None and status.arm is not None
    # The masks are at the monitor's resolution (every pixel_step-th pixel).
    contacts = at_frame_size(status.contacts, status.pixel_step, colour.shape)
    arm = at_frame_size(status.arm, status.pixel_step, colour.shape)
    pink = _has(picture, _PINK)
    assert contacts.any() and pink[contacts].all()
    assert _has(picture, _YELLOW)[arm & ~pink].all()
    # The distractor is tinted (in the Lab mask) but not green like the gripper.
    assert not np.array_equal(picture[v.distractor_mask], colour[v.distractor_mask])


def test_empty_frame_has_no_pink() -> None:
    v = view(grasp_frame=None)
    status = assess_grasp(v.frame.colour, v.frame.depth, params=FULL)
    picture = draw_grasp(v.frame.colour, status)
    assert not status.held and not _has(picture, _PINK).any()


def test_panels_put_the_lab_mask_and_the_contact_map_beside_the_frame() -> None:
    v = view(grasp_frame=0)
    status = assess_grasp(v.frame.colour, v.frame.depth, params=FULL)
    picture = draw_grasp(v.frame.colour, status, panels=True)
    h, w = v.frame.colour.shape[:2]
    assert picture.shape == (h, 3 * w, 3)
    lab_panel, touch_panel = picture[:, w : 2 * w], picture[:, 2 * w :]
    assert status.lab_mask is not None and status.contacts is not None
    below_bar = np.zeros((h, w), bool)
    below_bar[40:] = True
    # The distractor is white in the Lab panel; counted contacts pink in the last.
    assert (lab_panel[v.distractor_mask & below_bar] > 200).all()
    contacts = at_frame_size(status.contacts, status.pixel_step, v.frame.colour.shape)
    assert contacts.any() and _has(touch_panel, _PINK)[contacts].all()


def test_a_frame_that_cannot_be_judged_still_draws() -> None:
    v = view(grasp_frame=0)
    status = assess_grasp(v.frame.colour, None)
    picture = draw_grasp(v.frame.colour, status, panels=True)
    w = v.frame.colour.shape[1]
    assert np.array_equal(picture[40:, :w], v.frame.colour[40:])
    assert not picture[40:, w:].any()


def test_a_hold_on_missing_depth_shows_the_hole_and_says_so() -> None:
    v = view(grasp_frame=0)
    assert v.frame.depth is not None
    depth = v.frame.depth.copy()
    depth[v.object_mask] = np.nan  # a transparent object: no reading on it
    status = assess_grasp(v.frame.colour, depth, params=FULL)
    assert status.held and status.holes is not None
    picture = draw_grasp(v.frame.colour, status)
    holes = at_frame_size(status.holes, status.pixel_step, v.frame.colour.shape)
    pink = _has(picture, _PINK)
    # The hole is tinted orange (its red channel raised, its blue lowered) ...
    inside = holes & ~pink
    inside[:_BAR_PX] = False
    assert inside.any()
    raised = picture[inside].astype(int) - v.frame.colour[inside].astype(int)
    assert np.mean(raised[:, 0] - raised[:, 2]) > 30
    # ... and its contact with the gripper is pink, beside the gripper.
    assert pink[_BAR_PX:].any()
