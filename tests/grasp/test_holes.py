"""A transparent object between the fingers: missing depth where the object is."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from gripsight.config import ConfigError, GraspParams, preset_config
from gripsight.grasp import assess_grasp
from gripsight.grasp.contacts import measure_hole_contact
from gripsight.grasp.monitor import at_frame_size
from gripsight.synthetic.head import HeadScene, SyntheticHeadSource

from .conftest import view

INTRINSICS = SyntheticHeadSource(HeadScene()).info.intrinsics


def _see_through(depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``depth`` with no reading on ``mask``: a transparent object as a stereo camera sees it."""
    out = depth.copy()
    out[mask] = np.nan
    return out


@pytest.mark.parametrize("pixel_step", [1, 2])
def test_an_object_without_depth_between_the_fingers_is_held(pixel_step: int) -> None:
    v = view(grasp_frame=0)
    assert v.frame.depth is not None
    depth = _see_through(v.frame.depth, v.object_mask)
    params = replace(GraspParams(), pixel_step=pixel_step)
    status = assess_grasp(v.frame.colour, depth, params=params, intrinsics=INTRINSICS)
    assert status.valid and status.held
    assert status.holes is not None and status.contact_boundary is not None
    holes = at_frame_size(status.holes, status.pixel_step, depth.shape)
    # The hole taken for the object is the object, and most of it.
    assert (holes & ~v.object_mask).sum() <= 0.02 * holes.sum()
    assert holes.sum() > 0.7 * v.object_mask.sum()
    assert status.contact_length_m >= params.min_contact_length_m
    # Its contact lies on the gripper, beside the object (within a judged pixel).
    boundary = at_frame_size(status.contact_boundary, status.pixel_step, depth.shape)
    near_object = cv2.dilate(v.object_mask.view(np.uint8), np.ones((9, 9), np.uint8)) > 0
    side = 2 * pixel_step - 1
    on_gripper = cv2.dilate(
        (v.gripper_mask & near_object).view(np.uint8), np.ones((side, side), np.uint8)
    )
    assert boundary.any() and np.all(on_gripper[boundary] > 0)
    # Without the rule the camera finds nothing at the gripper's depth.
    off = assess_grasp(
        v.frame.colour, depth, params=replace(params, hole_min_width_m=0.0), intrinsics=INTRINSICS
    )
    assert off.valid and not off.held and off.holes is None


def test_an_object_with_depth_is_judged_on_its_depth_not_on_holes() -> None:
    v = view(grasp_frame=0)
    status = assess_grasp(v.frame.colour, v.frame.depth, intrinsics=INTRINSICS)
    assert status.held and status.holes is None


def test_thin_lines_of_missing_depth_along_an_empty_gripper_hold_nothing() -> None:
    v = view(grasp_frame=None, rest_on_table=False)
    assert v.frame.depth is not None
    # Depth edges leave lines of missing readings a few pixels wide along the fingers:
    # here all along their inner faces, between them.
    grown = cv2.dilate(v.gripper_mask.view(np.uint8), np.ones((7, 7), np.uint8)) > 0
    ys, xs = np.nonzero(v.gripper_mask)
    hull = np.zeros(v.gripper_mask.shape, np.uint8)
    cv2.fillConvexPoly(hull, cv2.convexHull(np.column_stack((xs, ys)).astype(np.int32)), 1)
    lines = grown & ~v.gripper_mask & (hull > 0)
    assert lines.sum() > 500
    depth = _see_through(v.frame.depth, lines)
    for pixel_step in (1, 2):
        params = replace(GraspParams(), pixel_step=pixel_step)
        status = assess_grasp(v.frame.colour, depth, params=params, intrinsics=INTRINSICS)
        assert status.valid and not status.held and status.holes is None
    # On every pixel, the same lines count once the narrowest hole allowed is narrower
    # than they are.
    loose = replace(GraspParams(), hole_min_width_m=0.001, pixel_step=1)
    assert assess_grasp(v.frame.colour, depth, params=loose, intrinsics=INTRINSICS).held


def test_a_hole_narrower_than_the_minimum_width_is_no_object() -> None:
    depth = np.full((40, 40), 0.5, np.float32)
    gripper = np.zeros((40, 40), bool)
    gripper[30:, 5:35] = True
    gripper[10:30, 5:10] = True
    gripper[10:30, 30:35] = True
    depth[12:30, 10:30] = np.nan  # 20 px = 4 cm wide at 0.5 m with fx 250
    box = (5, 10, 30, 30)
    wide = measure_hole_contact(depth, gripper, box, fx_px=250.0, min_width_m=0.03)
    narrow = measure_hole_contact(depth, gripper, box, fx_px=250.0, min_width_m=0.05)
    assert wide.holes.sum() == 18 * 20 and wide.contact.length_m > 0.02
    assert not narrow.holes.any() and narrow.contact.length_m == 0.0
    # A gripper without any reading: nothing to measure at.
    blind = measure_hole_contact(
        np.full((40, 40), np.nan, np.float32), gripper, box, fx_px=250.0, min_width_m=0.01
    )
    assert blind.contact.length_m == 0.0 and not blind.holes.any()


def test_the_paper_preset_counts_no_holes() -> None:
    paper = preset_config("paper").grasp
    assert paper.hole_min_width_m == 0.0
    v = view(grasp_frame=0)
    assert v.frame.depth is not None
    depth = _see_through(v.frame.depth, v.object_mask)
    assert not assess_grasp(v.frame.colour, depth, params=paper).held


def test_a_negative_width_is_refused_naming_the_key() -> None:
    with pytest.raises(ConfigError, match="grasp.hole_min_width_m"):
        GraspParams(hole_min_width_m=-0.01)
