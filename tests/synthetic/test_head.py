"""The synthetic head-camera scene used by the grasp tests: determinism and ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from gripsight.errors import InputError
from gripsight.grasp.segment import rgb_to_lab
from gripsight.sources.base import Source
from gripsight.synthetic.head import (
    GRIPPER_RGB,
    HeadScene,
    SyntheticHeadSource,
    held_at,
    render_calibration_images,
    render_head_view,
)


def test_rendering_is_deterministic_and_seeded() -> None:
    scene = HeadScene(seed=11)
    a, b = render_head_view(scene, 3), render_head_view(scene, 3)
    assert np.array_equal(a.frame.colour, b.frame.colour)
    np.testing.assert_array_equal(a.frame.depth, b.frame.depth)  # NaN where NaN
    other = render_head_view(HeadScene(seed=12), 3)
    assert not np.array_equal(a.frame.colour, other.frame.colour)


def test_frames_follow_the_format() -> None:
    v = render_head_view(HeadScene(), 0)
    assert v.frame.colour.shape == (480, 640, 3) and v.frame.colour.dtype == np.uint8
    assert v.frame.depth is not None and v.frame.depth.dtype == np.float32
    assert v.frame.depth.shape == (480, 640)
    small = render_head_view(HeadScene(width=320, height=240), 0)
    assert small.frame.colour.shape == (240, 320, 3)


def test_held_labels_follow_grasp_and_drop() -> None:
    scene = HeadScene(frames=10, grasp_frame=3, drop_frame=7)
    assert [held_at(scene, i) for i in range(10)] == [False] * 3 + [True] * 4 + [False] * 3
    assert [render_head_view(scene, i).frame.labels["held"] for i in (2, 3, 6, 7)] == [0, 1, 1, 0]
    assert not held_at(HeadScene(grasp_frame=None), 5)


def test_ground_truth_masks_match_the_pictures() -> None:
    v = render_head_view(HeadScene(grasp_frame=0, noise_std=0.0), 0)
    depth = v.frame.depth
    assert depth is not None
    gripper_lab = rgb_to_lab(np.array([[GRIPPER_RGB]], np.uint8))[0, 0].astype(int)
    lab = rgb_to_lab(v.frame.colour).astype(int)
    assert np.abs(lab[v.gripper_mask][:, 1:] - gripper_lab[1:]).max() <= 8
    assert np.abs(lab[v.distractor_mask][:, 1:] - gripper_lab[1:]).max() <= 8
    # The held box is 2.5 cm behind the fingers, row for row (within depth noise).
    rows = np.flatnonzero(v.object_mask.any(axis=1) & v.gripper_mask.any(axis=1))
    row = rows[len(rows) // 2]
    box = np.nanmedian(depth[row][v.object_mask[row]])
    finger = np.nanmedian(depth[row][v.gripper_mask[row]])
    assert box - finger == pytest.approx(0.025, abs=0.002)
    assert not (v.gripper_mask & v.object_mask).any()


def test_resting_fingertips_touch_the_table_in_depth() -> None:
    v = render_head_view(HeadScene(grasp_frame=None, rest_on_table=True, depth_noise_m=0.0), 0)
    depth = v.frame.depth
    assert depth is not None and v.touching_table
    tip = int(np.flatnonzero(v.gripper_mask.any(axis=1))[0])
    col = int(np.flatnonzero(v.gripper_mask[tip])[0])
    assert abs(float(depth[tip, col]) - float(depth[tip - 1, col])) < 0.002


def test_missing_depth_as_zero() -> None:
    v = render_head_view(HeadScene(missing_as_zero=True), 0)
    assert v.frame.depth is not None
    assert not np.isnan(v.frame.depth).any() and (v.frame.depth == 0).mean() > 0.03
    none = render_head_view(HeadScene(missing_depth=False), 0)
    assert none.frame.depth is not None and not np.isnan(none.frame.depth).any()


def test_source_iterates_frames_with_labels() -> None:
    source = SyntheticHeadSource(HeadScene(frames=4, grasp_frame=2))
    assert isinstance(source, Source) and len(source) == 4
    assert source.info.camera == "external" and source.info.has_depth
    assert source.info.label.held_at_end is True
    assert [f.index for f in source] == [0, 1, 2, 3]
    assert np.array_equal(source.render(2).frame.colour, list(source)[2].colour)


def test_calibration_images_have_binary_masks_of_the_gripper() -> None:
    pairs = render_calibration_images(count=3, seed=1)
    assert len(pairs) == 3
    means = []
    for image, mask in pairs:
        assert image.shape == (480, 640, 3) and mask.shape == (480, 640)
        assert set(np.unique(mask).tolist()) == {0, 255}
        means.append(float(image[mask == 255].mean()))
    assert max(means) - min(means) > 10  # lit differently


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"width": 100}, "width >= 160"),
        ({"frames": 0}, "frames >= 1"),
        ({"grasp_frame": 5, "drop_frame": 5}, "drop_frame after grasp_frame"),
        ({"grasp_frame": None, "drop_frame": 5}, "drop_frame after grasp_frame"),
        ({"edge_holes": 1.5}, "edge_holes in"),
    ],
)
def test_bad_scenes_are_refused(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(InputError, match=message):
        HeadScene(**kwargs)  # type: ignore[arg-type]


def test_frame_index_is_checked() -> None:
    with pytest.raises(InputError, match="index"):
        render_head_view(HeadScene(frames=3), 3)
