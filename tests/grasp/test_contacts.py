"""Contours from the image bottom, the isolated gripper, objects between the fingers."""

from __future__ import annotations

import numpy as np

from gripsight.grasp.contacts import (
    arm_contour,
    count_contacts,
    isolate_gripper,
    objects_between_fingers,
    reaches_cut,
)
from gripsight.grasp.edges import contact_points, depth_edges

H, W = 120, 160


def _u_gripper() -> np.ndarray:
    """A U: two fingers (rows 30-89) on a palm (rows 90-99), columns 50-109."""
    mask = np.zeros((H, W), bool)
    mask[30:100, 50:60] = True
    mask[30:100, 100:110] = True
    mask[90:100, 50:110] = True
    return mask


def test_arm_contour_keeps_only_contours_from_the_bottom() -> None:
    edges = np.zeros((H, W), bool)
    edges[60:, 40] = True  # reaches the last row
    edges[60, 40:80] = True  # joined to it
    edges[10:30, 120] = True  # floating
    edges[100:117, 140] = True  # ends 3 rows above the bottom
    arm, box = arm_contour(edges, bottom_margin_px=2)
    assert arm[60:, 40].all() and arm[60, 40:80].all()
    assert not arm[10:30, 120].any() and not arm[100:117, 140].any()
    assert box == (40, 60, 40, H - 60)
    wider, _ = arm_contour(edges, bottom_margin_px=3)
    assert wider[100:117, 140].all()


def test_no_contour_at_the_bottom_is_no_arm() -> None:
    edges = np.zeros((H, W), bool)
    edges[10:50, 10] = True
    arm, box = arm_contour(edges)
    assert box is None and not arm.any()


def test_isolate_gripper_drops_colour_away_from_the_arm() -> None:
    gripper = _u_gripper()
    lab = gripper.copy()
    lab[5:20, 5:25] = True  # a gripper-coloured object elsewhere
    arm = np.zeros((H, W), bool)
    arm[100:, 70] = True  # the arm's outline, from the palm to the bottom
    arm[99, 50:110] = True  # ... along the palm's lower side
    found, box = isolate_gripper(lab, arm)
    assert np.array_equal(found, gripper)
    assert box == (50, 30, 60, 70)
    # Only the part inside a box is looked at; the cut shows in reaches_cut.
    part, _ = isolate_gripper(lab, arm, box=(40, 60, 80, 60))
    assert np.array_equal(part, gripper & (np.arange(H)[:, None] >= 60))
    assert reaches_cut(part, (40, 60, 80, 60)) and not reaches_cut(found, (0, 0, W, H))


def test_a_lab_blob_one_pixel_off_the_contour_still_counts() -> None:
    lab = np.zeros((H, W), bool)
    lab[50:60, 50:60] = True
    arm = np.zeros((H, W), bool)
    arm[60:, 55] = True  # starts right below the blob
    found, _ = isolate_gripper(lab, arm)
    assert found.sum() == 100
    arm[:] = False
    arm[61:, 55] = True  # two rows below: not touching
    found, box = isolate_gripper(lab, arm)
    assert box is None and not found.any()


def test_only_objects_contained_between_the_fingers_count() -> None:
    gripper = _u_gripper()
    free = ~gripper
    free[29, :] = False  # a depth edge closes the box held between the fingers
    free[29:90, 60] = free[29:90, 99] = False  # ... and its sides
    free[:, 0:2] = False
    found = objects_between_fingers(free, gripper, (50, 30, 60, 70))
    assert found.count == 1
    assert found.objects[30:90, 61:99].all()
    assert not found.objects[:29].any() and not found.objects[100:].any()
    assert found.between[50, 80] and not found.between[50, 55] and not found.between[10, 80]


def test_the_background_seen_between_the_fingers_is_not_contained() -> None:
    gripper = _u_gripper()
    free = ~gripper  # the gap is open at the top: the background runs on around
    found = objects_between_fingers(free, gripper, (50, 30, 60, 70))
    assert found.count == 0 and not found.objects.any()
    assert found.between[50:90, 60:100].all()


def test_containment_is_decided_on_the_whole_object() -> None:
    # An object between the fingers with a wide tail that runs out of the region first
    # looked at (the gripper's box grown by half its larger side): the part inside that
    # region is mostly between the fingers, the whole object is not.
    gripper = _u_gripper()
    free = np.zeros((H, W), bool)
    free[31:89, 61:99] = True  # between the fingers
    free[31:41, 99:] = True  # tail to the right edge of the image
    free[31:, 146:] = True  # ... and down it to the bottom
    box = (50, 30, 60, 70)
    region = np.zeros((H, W), bool)
    region[0:H, 15:145] = True  # box grown by 35 px, clipped to the image
    between = np.zeros((H, W), bool)
    between[30:90, 60:100] = True
    inside = int((free & between).sum())
    assert inside >= 0.7 * int((free & region).sum())  # the part passes ...
    assert inside < 0.7 * int(free.sum())  # ... the whole does not
    assert objects_between_fingers(free, gripper, box, min_inside_fraction=0.7).count == 0
    assert objects_between_fingers(free, gripper, box, min_inside_fraction=0.5).count == 1


def test_small_specks_are_not_objects() -> None:
    gripper = _u_gripper()
    free = np.zeros((H, W), bool)
    free[50:54, 70:74] = True  # 16 pixels between the fingers
    assert objects_between_fingers(free, gripper, (50, 30, 60, 70)).count == 0
    assert objects_between_fingers(
        free, gripper, (50, 30, 60, 70), min_object_pixels=10
    ).count == 1


def test_contacts_count_only_where_gripper_and_object_meet() -> None:
    gripper = _u_gripper()
    depth = np.full((H, W), 2.0, np.float32)  # far background
    depth[gripper] = 0.60
    held = np.zeros((H, W), bool)
    held[40:90, 60:100] = True
    depth[held] = 0.625  # 2.5 cm behind the fingers
    # A second object touching the outside of the left finger.
    depth[40:80, 30:50] = 0.63
    depth[100:, 72:88] = 0.55  # the arm, from the palm to the image bottom
    cues = depth_edges(depth)
    raw = contact_points(cues)
    arm, arm_box = arm_contour(cues.edges)
    assert arm_box is not None
    found, box = isolate_gripper(gripper, arm)
    assert box is not None
    free = cues.valid & ~cues.edges & ~found
    objects = objects_between_fingers(free, found, box).objects
    points, count = count_contacts(raw, arm, found, objects, box, contact_radius_px=2)
    assert count == points.sum() > 0
    # Contact points lie along the inner sides of the fingers and the palm's top ...
    assert points[60, 59] and points[60, 60] and points[60, 99] and points[60, 100]
    assert points[89, 80] or points[90, 80]
    # ... not where the outside object touches the left finger (raw contacts there).
    assert raw[60, 49] and raw[60, 50]
    assert not points[:, :55].any()
