"""The S2 grasp monitor on synthetic head-camera scenes with a known grasp."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gripsight.config import GraspParams, LabRange
from gripsight.errors import InputError
from gripsight.frames import Frame
from gripsight.grasp import GraspEvent, GraspMonitor, assess_grasp
from gripsight.grasp.contacts import Segmented, find_gripper_by_colour
from gripsight.grasp.segment import gripper_colour_mask, rgb_to_lab
from gripsight.synthetic.head import HeadScene, SyntheticHeadSource, render_head_view

from .conftest import view

#: S2's mechanics on every pixel; tests/grasp/test_pixel_step.py runs the monitor on
#: every second pixel, as by default.
PARAMS = GraspParams(pixel_step=1)


def test_an_object_between_the_fingers_is_held() -> None:
    v = view(grasp_frame=0)
    status = assess_grasp(v.frame.colour, v.frame.depth, params=PARAMS)
    assert status.valid and status.reason is None
    assert status.held
    assert status.contact_points >= 10 * PARAMS.min_contact_points
    assert status.contacts is not None and status.objects is not None
    # The contact points lie on the border between the fingers and the held box.
    border = _near(v.gripper_mask, 2) & _near(v.object_mask, 2)
    assert np.all(border[status.contacts])
    # The contained object is the held box (less its edge pixels).
    assert (status.objects & ~v.object_mask).sum() == 0
    assert status.objects.sum() > 0.8 * v.object_mask.sum()


def test_the_isolated_gripper_is_the_gripper() -> None:
    v = view(grasp_frame=0)
    status = assess_grasp(v.frame.colour, v.frame.depth, params=PARAMS)
    assert status.gripper is not None
    assert np.array_equal(status.gripper, v.gripper_mask)
    assert status.gripper_pixels == int(v.gripper_mask.sum())


@pytest.mark.parametrize(
    "scene, frame",
    [
        ({"grasp_frame": None, "rest_on_table": False}, 0),  # open, empty, in the air
        ({"grasp_frame": 0, "drop_frame": 1}, 1),  # closed on nothing after a drop
    ],
)
def test_an_empty_gripper_is_not_held(scene: dict[str, object], frame: int) -> None:
    v = view(frame, **scene)
    status = assess_grasp(v.frame.colour, v.frame.depth, params=PARAMS)
    assert status.valid and not status.held
    assert status.contact_points == 0
    assert status.gripper_pixels == int(v.gripper_mask.sum())


def test_fingertips_touching_the_table_hold_nothing() -> None:
    v = view(grasp_frame=None, rest_on_table=True)
    assert v.touching_table
    for isolation in ("colour", "arm"):
        params = replace(PARAMS, gripper_isolation=isolation)
        status = assess_grasp(v.frame.colour, v.frame.depth, params=params)
        assert status.valid and not status.held and status.contact_points == 0
    status = assess_grasp(
        v.frame.colour, v.frame.depth, params=replace(PARAMS, full_frame_masks=True)
    )
    # The table does touch the gripper: raw contact points line the fingers ...
    assert status.contact_map is not None and status.arm is not None
    touching = status.contact_map & status.arm & _near(v.gripper_mask, 2)
    assert touching.sum() > 10 * PARAMS.min_contact_points
    # ... and would count if the table seen between the fingers were an object there.
    loose = replace(PARAMS, min_inside_fraction=1e-6, contact_rule="points")
    assert assess_grasp(v.frame.colour, v.frame.depth, params=loose).held


def test_a_gripper_coloured_distractor_does_not_count() -> None:
    for scene in ({"grasp_frame": 0}, {"grasp_frame": None}):
        with_it = view(**scene, distractor=True)
        without = view(**scene, distractor=False)
        full = replace(PARAMS, full_frame_masks=True)
        a = assess_grasp(with_it.frame.colour, with_it.frame.depth, params=full)
        b = assess_grasp(without.frame.colour, without.frame.depth, params=full)
        assert a.lab_mask is not None and a.gripper is not None
        # It is segmented by colour, touches the table (raw contacts at its base) ...
        assert a.lab_mask[with_it.distractor_mask].mean() > 0.95
        assert a.contact_map is not None
        assert (a.contact_map & _near(with_it.distractor_mask, 2)).any()
        # ... and is not part of the gripper and changes nothing.
        assert not (a.gripper & with_it.distractor_mask).any()
        assert (a.held, a.contact_points, a.gripper_pixels) == (
            b.held, b.contact_points, b.gripper_pixels
        )


def test_zero_and_nan_depth_give_the_same_verdict() -> None:
    nan = view(grasp_frame=0, missing_as_zero=False)
    zero = view(grasp_frame=0, missing_as_zero=True)
    assert nan.frame.depth is not None and zero.frame.depth is not None
    assert np.isnan(nan.frame.depth).any() and (zero.frame.depth == 0).any()
    a = assess_grasp(nan.frame.colour, nan.frame.depth, params=PARAMS)
    b = assess_grasp(zero.frame.colour, zero.frame.depth, params=PARAMS)
    assert a.held and (a.contact_points, a.gripper_pixels) == (b.contact_points, b.gripper_pixels)
    assert a.contacts is not None and b.contacts is not None
    assert np.array_equal(a.contacts, b.contacts)


def test_missing_depth_regions_do_not_break_the_grasp() -> None:
    v = view(grasp_frame=0, missing_depth=True, edge_holes=0.5)
    depth = v.frame.depth
    assert depth is not None
    # The arm's nearest rows, wall patches, the tray and half the box outline: no depth.
    assert np.isnan(depth[-5:][v.frame.colour[-5:, :, 0] < 90]).all()
    assert np.isnan(depth).mean() > 0.03
    status = assess_grasp(v.frame.colour, depth, params=PARAMS)
    assert status.valid and status.held
    # A large hole right across the fingers and the box leaves the gripper judged.
    holed = depth.copy()
    holed[250:270, :] = np.nan
    status = assess_grasp(v.frame.colour, holed, params=PARAMS)
    assert status.valid and status.held


def test_holes_in_the_box_outline_are_bridged_by_the_contact_radius() -> None:
    v = view(grasp_frame=0, edge_holes=1.0, seed=3)
    wide = assess_grasp(v.frame.colour, v.frame.depth, params=PARAMS)
    narrow = assess_grasp(
        v.frame.colour, v.frame.depth, params=replace(PARAMS, contact_radius_px=1)
    )
    assert wide.held and wide.contact_points > narrow.contact_points


def test_the_default_minimum_separates_held_from_empty_with_margin() -> None:
    held: list[int] = []
    empty: list[int] = []
    for seed in range(3):
        for depth_noise_m in (0.001, 0.003):
            scene = HeadScene(
                frames=30, grasp_frame=10, drop_frame=20, seed=seed,
                depth_noise_m=depth_noise_m, noise_std=3.0,
            )
            for index in (0, 15, 25):
                v = render_head_view(scene, index)
                status = assess_grasp(v.frame.colour, v.frame.depth, params=PARAMS)
                (held if v.held else empty).append(status.contact_points)
    assert max(empty) < PARAMS.min_contact_points
    assert min(held) > 10 * PARAMS.min_contact_points


def test_full_frame_masks_change_the_pictures_not_the_verdict() -> None:
    for scene in ({"grasp_frame": 0}, {"grasp_frame": None}, {"grasp_frame": 0, "drop_frame": 1}):
        v = view(1 if "drop_frame" in scene else 0, **scene)
        fast = assess_grasp(v.frame.colour, v.frame.depth, params=PARAMS)
        full = assess_grasp(
            v.frame.colour, v.frame.depth, params=replace(PARAMS, full_frame_masks=True)
        )
        assert (fast.held, fast.contact_points, fast.gripper_pixels) == (
            full.held, full.contact_points, full.gripper_pixels
        )
        assert fast.lab_mask is not None and full.lab_mask is not None
        assert full.lab_mask[v.distractor_mask].all() and not fast.lab_mask[v.distractor_mask].any()


def test_frames_that_cannot_be_judged_say_why() -> None:
    v = view(grasp_frame=0)
    colour, depth = v.frame.colour, v.frame.depth
    assert depth is not None
    status = assess_grasp(colour, None, params=PARAMS)
    assert (status.valid, status.held, status.reason) == (False, False, "no depth")
    status = assess_grasp(colour, np.full_like(depth, np.nan))
    assert (status.valid, status.reason) == (False, "no depth readings")
    wall = np.full_like(depth, 1.2)  # a flat wall: no contours
    status = assess_grasp(colour, wall, params=replace(PARAMS, gripper_isolation="arm"))
    assert (status.valid, status.reason) == (False, "no arm contour")
    # Found by its colour, the gripper needs no contour ("both" falls back to it);
    # nothing is between its fingers.
    for isolation in ("colour", "both"):
        params = replace(PARAMS, gripper_isolation=isolation)
        status = assess_grasp(colour, wall, params=params)
        assert status.valid and not status.held and status.contact_length_m == 0.0
        assert status.gripper_pixels == int(v.gripper_mask.sum())
    blue = LabRange(l_min=0, l_max=255, a_min=0, a_max=120, b_min=0, b_max=100)
    status = assess_grasp(colour, depth, params=replace(PARAMS, gripper_lab=blue))
    assert (status.valid, status.held, status.reason) == (False, False, "no gripper pixels")


def test_inputs_are_checked_and_not_changed() -> None:
    v = view(grasp_frame=0)
    colour, depth = v.frame.colour, v.frame.depth
    assert depth is not None
    before = colour.copy(), depth.copy()
    assess_grasp(colour, depth, params=PARAMS)
    assert np.array_equal(colour, before[0])
    np.testing.assert_array_equal(depth, before[1])
    with pytest.raises(InputError, match=r"depth: expected shape \(480, 640\) like colour"):
        assess_grasp(colour, depth[:100], params=PARAMS)
    with pytest.raises(InputError, match="depth: expected a float array"):
        assess_grasp(colour, np.nan_to_num(depth * 1000).astype(np.uint16))
    with pytest.raises(InputError, match="colour: expected uint8"):
        assess_grasp(colour.astype(np.float32), depth)


def test_the_monitor_follows_a_grasp_and_a_drop() -> None:
    scene = HeadScene(frames=12, grasp_frame=4, drop_frame=9, seed=5)
    source = SyntheticHeadSource(scene)
    monitor = GraspMonitor(replace(PARAMS, enter_frames=1, leave_frames=1))
    events = [monitor.update(frame) for frame in source]
    assert [e.held for e in events] == [bool(f.labels["held"]) for f in source]
    assert [e.held for e in events] == [False] * 4 + [True] * 5 + [False] * 3
    assert [e.frame for e in events] == list(range(12))
    assert events[5].stamp_s == pytest.approx(5 / scene.fps)
    assert all(e.valid for e in events)
    assert monitor.last is not None and not monitor.last.held
    monitor.reset()
    assert monitor.last is None


def test_event_record_has_exactly_the_documented_fields() -> None:
    v = view(grasp_frame=0)
    analysis = GraspMonitor(replace(PARAMS, enter_frames=1)).analyse(v.frame)
    record = analysis.event.to_dict()
    assert list(record) == list(GraspEvent.FIELDS) == [
        "frame", "stamp_s", "held", "contact_points", "gripper_pixels", "valid", "reason",
    ]
    assert record["held"] is True and record["valid"] is True and record["reason"] is None
    assert record["contact_points"] == analysis.status.contact_points
    no_depth = Frame(colour=v.frame.colour, depth=None, stamp_s=1.5, index=7)
    assert GraspMonitor(PARAMS).update(no_depth).to_dict() == {
        "frame": 7, "stamp_s": 1.5, "held": False, "contact_points": 0,
        "gripper_pixels": 0, "valid": False, "reason": "no depth",
    }


def _near(mask: np.ndarray, radius_px: int) -> np.ndarray:
    import cv2

    size = 2 * radius_px + 1
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((size, size), np.uint8))
    return np.asarray(grown, dtype=bool)


def _occluded_by_a_bar(v: object, columns: slice) -> tuple[np.ndarray, np.ndarray]:
    """The view's frame with a dark bar, nearer than the gripper, over ``columns``."""
    colour = v.frame.colour.copy()  # type: ignore[attr-defined]
    depth = v.frame.depth.copy()  # type: ignore[attr-defined]
    colour[:, columns] = (40, 40, 45)
    depth[:, columns] = np.nanmin(depth) - 0.05
    return colour, depth


def test_colour_isolation_keeps_a_gripper_cut_in_two_by_an_arm_in_front() -> None:
    # Without the gripper-coloured distractor: each half alone is smaller than it
    # (a limit of the colour isolation, in docs/grasp.md).
    v = view(grasp_frame=0, distractor=False)
    cols = np.flatnonzero(v.gripper_mask.any(axis=0))
    middle = (cols[0] + cols[-1]) // 2
    bar = slice(middle - 6, middle + 6)
    colour, depth = _occluded_by_a_bar(v, bar)
    by_colour = replace(PARAMS, gripper_isolation="colour")
    status = assess_grasp(colour, depth, params=by_colour)
    assert status.valid and status.gripper is not None
    visible = v.gripper_mask.copy()
    visible[:, bar] = False
    # Both sides of the bar are gripper, and nothing else is.
    assert np.array_equal(status.gripper, visible)
    # With only the largest part kept, one side is lost.
    alone = assess_grasp(colour, depth, params=replace(by_colour, join_fraction=1.0))
    assert alone.gripper is not None and alone.gripper.sum() < 0.8 * visible.sum()


def test_the_coarse_search_finds_the_same_gripper_as_every_pixel() -> None:
    for scene in ({"grasp_frame": 0}, {"grasp_frame": None, "rest_on_table": True}):
        v = view(**scene, distractor=True)
        by_colour = replace(PARAMS, gripper_isolation="colour")
        fine = assess_grasp(
            v.frame.colour, v.frame.depth, params=replace(by_colour, search_step_px=1)
        )
        coarse = assess_grasp(v.frame.colour, v.frame.depth, params=by_colour)
        assert fine.gripper is not None and coarse.gripper is not None
        assert np.array_equal(fine.gripper, coarse.gripper)
        assert np.array_equal(coarse.gripper, v.gripper_mask)
        assert (fine.held, fine.contact_length_m) == (coarse.held, coarse.contact_length_m)


def test_the_colour_fallback_reuses_the_colour_already_segmented() -> None:
    v = view(grasp_frame=0, distractor=True)
    colour = v.frame.colour
    kwargs = {"lab_range": PARAMS.gripper_lab,
              "chroma_normalised": PARAMS.calibration.chroma_normalised}
    alone = find_gripper_by_colour(colour, **kwargs)
    assert alone.box is not None
    whole = (0, 0, colour.shape[1], colour.shape[0])
    lab = rgb_to_lab(colour)
    mask = gripper_colour_mask(lab, **kwargs)
    same = find_gripper_by_colour(
        colour, **kwargs, segmented=Segmented(mask, np.ascontiguousarray(lab[..., 0]), whole)
    )
    assert np.array_equal(same.gripper, alone.gripper) and same.box == alone.box
    assert np.array_equal(same.lightness, alone.lightness)
    # What was segmented is copied, not converted again: a region said to hold no
    # gripper colour gives no full-resolution gripper there.
    blank = find_gripper_by_colour(
        colour, **kwargs, segmented=Segmented(np.zeros_like(mask), lab[..., 0].copy(), whole)
    )
    assert not blank.gripper.any()
    # Where the region runs out of the segmented box, it is converted.
    corner = (0, 0, 4, 4)
    outside = find_gripper_by_colour(
        colour, **kwargs, segmented=Segmented(np.zeros_like(mask), lab[..., 0].copy(), corner)
    )
    assert np.array_equal(outside.gripper, alone.gripper)


def test_colour_and_arm_isolation_agree_where_the_arm_contour_holds_the_gripper() -> None:
    arm = replace(PARAMS, gripper_isolation="arm")
    by_colour = replace(PARAMS, gripper_isolation="colour")
    for scene, frame in (({"grasp_frame": 0}, 0), ({"grasp_frame": None}, 0),
                         ({"grasp_frame": 0, "drop_frame": 1}, 1)):
        v = view(frame, **scene, distractor=True)
        a = assess_grasp(v.frame.colour, v.frame.depth, params=by_colour)
        b = assess_grasp(v.frame.colour, v.frame.depth, params=arm)
        assert a.gripper is not None and b.gripper is not None
        assert np.array_equal(a.gripper, b.gripper)
        assert (a.held, a.contact_points, a.contact_length_m) == (
            b.held, b.contact_points, b.contact_length_m
        )


def test_both_falls_back_to_colour_only_where_the_arm_contour_holds_no_gripper() -> None:
    v = view(grasp_frame=0, distractor=False)
    colour, depth = v.frame.colour.copy(), v.frame.depth.copy()
    assert depth is not None
    # A band of far wall across the bottom rows: no contour reaches the image bottom
    # through it, so S2's rule finds no arm.
    depth[-12:] = 2.0
    colour[-12:] = (90, 90, 90)
    arm = assess_grasp(colour, depth, params=replace(PARAMS, gripper_isolation="arm"))
    assert not arm.valid and arm.reason in ("no arm contour", "no gripper pixels")
    both = assess_grasp(colour, depth, params=PARAMS)
    by_colour = assess_grasp(colour, depth, params=replace(PARAMS, gripper_isolation="colour"))
    assert both.valid and both.held
    assert (both.held, both.contact_length_m, both.gripper_pixels) == (
        by_colour.held, by_colour.contact_length_m, by_colour.gripper_pixels
    )
    # Where the arm contour holds the gripper, "both" is S2's rule.
    normal = view(grasp_frame=0)
    s2 = assess_grasp(
        normal.frame.colour, normal.frame.depth, params=replace(PARAMS, gripper_isolation="arm")
    )
    default = assess_grasp(normal.frame.colour, normal.frame.depth, params=PARAMS)
    assert default.arm is not None and np.array_equal(default.arm, s2.arm)


@pytest.mark.parametrize("isolation", ["both", "colour", "arm"])
def test_the_l_shift_is_the_median_lightness_of_the_gripper(isolation: str) -> None:
    """The colour check's shift: the gripper's median Lab L against the range's middle,
    in half widths (whatever way the median is found)."""
    params = replace(PARAMS, gripper_isolation=isolation)
    lab_range = params.gripper_lab
    for scene, index in ((HeadScene(seed=1, grasp_frame=0), 5), (HeadScene(seed=4), 2)):
        frame = render_head_view(scene, index).frame
        status = assess_grasp(frame.colour, frame.depth, params=params)
        assert status.valid and status.gripper is not None
        values = rgb_to_lab(frame.colour)[..., 0][status.gripper]
        middle = (lab_range.l_min + lab_range.l_max) / 2
        half = (lab_range.l_max - lab_range.l_min) / 2
        assert status.l_shift == (float(np.median(values)) - middle) / half
