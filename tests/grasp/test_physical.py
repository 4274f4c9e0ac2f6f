"""Contacts in metres, the depth test at the contact, colour under other light,
hysteresis over frames, and the bad inputs of calibration folders."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from gripsight.config import GraspParams, preset_config
from gripsight.errors import InputError, SourceError
from gripsight.frames import Frame
from gripsight.grasp import GraspMonitor, assess_grasp, calibrate_lab_range
from gripsight.grasp.contacts import measure_contact
from gripsight.grasp.monitor import focal_length_px
from gripsight.sources.calibration import calibrate_folder
from gripsight.synthetic.head import HeadScene, SyntheticHeadSource, render_head_view

PARAMS = GraspParams()


def _judge(scene: HeadScene, index: int = 0) -> tuple[float, int, bool]:
    intrinsics = SyntheticHeadSource(scene).info.intrinsics
    frame = render_head_view(scene, index).frame
    status = assess_grasp(frame.colour, frame.depth, intrinsics=intrinsics)
    return status.contact_length_m, status.contact_points, status.held


def test_contact_length_holds_across_resolutions_where_the_pixel_count_does_not() -> None:
    big = _judge(HeadScene(seed=3, grasp_frame=0, width=640, height=480))
    small = _judge(HeadScene(seed=3, grasp_frame=0, width=320, height=240))
    assert big[2] and small[2]
    assert big[1] > 1.6 * small[1]  # the pixel count halves with the resolution ...
    assert small[0] == pytest.approx(big[0], rel=0.3)  # ... the length in metres does not
    assert big[0] > 3 * PARAMS.min_contact_length_m


def test_a_contact_counts_only_with_the_object_at_the_gripper_depth() -> None:
    depth = np.full((10, 12), 0.6, np.float32)
    gripper = np.zeros((10, 12), bool)
    gripper[:, :5] = True
    objects = np.zeros((10, 12), bool)
    objects[:, 7:] = True
    box = (0, 0, 5, 10)
    flush = measure_contact(depth, gripper, objects, box, fx_px=600.0)
    assert flush.length_m == pytest.approx(10 * 0.6 / 600.0)  # 10 boundary pixels
    assert flush.boundary[:, 4].all() and flush.boundary.sum() == 10
    depth[:, 5:] = 0.6 + 2 * PARAMS.max_contact_gap_m  # the open finger in front of it
    assert measure_contact(depth, gripper, objects, box, fx_px=600.0).length_m == 0.0
    depth[:, 5:] = 0.6
    depth[:, 4] = np.nan  # no reading on the boundary: not measured
    assert measure_contact(depth, gripper, objects, box, fx_px=600.0).length_m == 0.0


def test_the_focal_length_comes_from_the_intrinsics_scaled_to_the_frame() -> None:
    intrinsics = SyntheticHeadSource(HeadScene()).info.intrinsics
    assert intrinsics is not None
    assert focal_length_px(intrinsics.width, intrinsics, 57.0) == pytest.approx(intrinsics.fx)
    assert focal_length_px(intrinsics.width // 2, intrinsics, 57.0) == pytest.approx(
        intrinsics.fx / 2
    )
    assert focal_length_px(640, None, 57.0) == pytest.approx(320 / np.tan(np.radians(28.5)))


def test_the_paper_preset_keeps_s2s_pixel_count() -> None:
    paper = preset_config("paper").grasp
    assert (paper.contact_rule, paper.min_contact_points) == ("points", 1)
    assert not paper.calibration.chroma_normalised
    assert (paper.enter_frames, paper.leave_frames) == (1, 1)
    frame = render_head_view(HeadScene(grasp_frame=0), 0).frame
    status = assess_grasp(frame.colour, frame.depth, params=paper)
    assert status.held and status.contact_points >= 1
    few = replace(paper, min_contact_points=status.contact_points + 1)
    assert not assess_grasp(frame.colour, frame.depth, params=few).held


def test_hysteresis_enters_after_n_and_leaves_after_m_frames() -> None:
    scene = HeadScene(frames=16, grasp_frame=4, drop_frame=10, seed=5)
    params = replace(PARAMS, enter_frames=3, leave_frames=2)
    monitor = GraspMonitor(params, intrinsics=SyntheticHeadSource(scene).info.intrinsics)
    source = SyntheticHeadSource(scene)
    analyses = [monitor.analyse(frame) for frame in source]
    raw = [a.raw_held for a in analyses]
    assert raw == [bool(f.labels["held"]) for f in source]
    held = [a.event.held for a in analyses]
    assert held == [False] * 6 + [True] * 5 + [False] * 5  # 4 + 3 - 1, 10 + 2 - 1
    assert [a.status.held for a in analyses] == held
    monitor.reset()
    first = monitor.analyse(next(iter(source)))
    assert not first.event.held and monitor.held_ is False


def test_a_frame_without_depth_is_unknown_and_breaks_no_hysteresis() -> None:
    scene = HeadScene(frames=6, grasp_frame=0, seed=5)
    monitor = GraspMonitor(replace(PARAMS, enter_frames=1, leave_frames=2))
    frames = list(SyntheticHeadSource(scene))
    assert monitor.update(frames[0]).held
    blind = Frame(colour=frames[1].colour, depth=None, stamp_s=frames[1].stamp_s, index=1)
    event = monitor.update(blind)
    assert (event.valid, event.held, event.reason) == (False, False, "no depth")
    assert monitor.update(frames[2]).held  # one unknown frame is not a loss


def test_a_darker_light_is_reported_by_the_colour_check() -> None:
    frame = render_head_view(HeadScene(grasp_frame=0), 0).frame
    status = assess_grasp(frame.colour, frame.depth)
    assert status.colour_ok and abs(status.l_shift) < PARAMS.max_l_shift_fraction
    dim = np.clip(frame.colour.astype(np.float32) * 0.55, 0, 255).astype(np.uint8)
    dimmed = assess_grasp(dim, frame.depth)
    assert dimmed.valid and not dimmed.colour_ok
    assert dimmed.l_shift < -PARAMS.max_l_shift_fraction
    assert dimmed.reason == "gripper colour off calibration"
    analysis = GraspMonitor(replace(PARAMS, enter_frames=1)).analyse(
        Frame(colour=dim, depth=frame.depth, stamp_s=0.0, index=0)
    )
    assert not analysis.colour_ok and analysis.event.reason == "gripper colour off calibration"


def _lightings() -> tuple[list[np.ndarray], list[np.ndarray]]:
    """An orange gripper beside a brown surface under three lights."""
    images, masks = [], []
    for light in (1.0, 0.6, 0.35):
        image = np.zeros((20, 40, 3), np.uint8)
        image[:, :20] = np.array([230, 110, 30]) * light
        image[:, 20:] = np.array([150, 105, 70]) * light
        mask = np.zeros((20, 40), np.uint8)
        mask[:, :20] = 255
        images.append(image)
        masks.append(mask)
    return images, masks


def test_chroma_normalised_calibration_keeps_a_duller_surface_out() -> None:
    images, masks = _lightings()
    plain, plain_report = calibrate_lab_range(images, masks, chroma_normalised=False)
    scaled, scaled_report = calibrate_lab_range(images, masks, chroma_normalised=True)
    assert plain_report.true_positive_rate == scaled_report.true_positive_rate == 1.0
    assert plain_report.false_positive_rate > 0.5  # one box over three lights holds brown
    assert scaled_report.false_positive_rate == 0.0


def test_the_margin_follows_the_spread_of_the_calibration_pixels() -> None:
    rng = np.random.default_rng(7)
    ranges = []
    for spread in (2.0, 8.0):
        image = np.clip(rng.normal(150, spread, (30, 30, 3)), 0, 255).astype(np.uint8)
        image[..., 2] = 40
        mask = np.full((30, 30), 255, np.uint8)
        lab, _ = calibrate_lab_range([image], [mask], chroma_normalised=False, mad_k=3.0)
        tight, _ = calibrate_lab_range([image], [mask], chroma_normalised=False, mad_k=0.0)
        ranges.append((lab.l_max - lab.l_min) - (tight.l_max - tight.l_min))
    assert ranges[1] > ranges[0] > 0  # wider spread, wider MAD margin
    with pytest.raises(InputError, match="mad_k: expected >= 0"):
        calibrate_lab_range([image], [mask], mad_k=-1.0)


def _write_folder(folder: Path, mask_shape: tuple[int, int]) -> None:
    folder.mkdir()
    images, masks = _lightings()
    for i, (image, mask) in enumerate(zip(images, masks, strict=True)):
        cv2.imwrite(str(folder / f"{i:03d}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(folder / f"{i:03d}_mask.png"), cv2.resize(mask, mask_shape[::-1]))


def test_a_mask_of_another_size_is_one_line_naming_the_file(tmp_path: Path) -> None:
    _write_folder(tmp_path / "cal", (10, 40))
    with pytest.raises(SourceError, match=r"000_mask.png: expected size 40x20 like 000.png"):
        calibrate_folder(tmp_path / "cal")
    out = subprocess.run(
        [sys.executable, "-m", "gripsight", "grasp", "calibrate", str(tmp_path / "cal"),
         "-o", str(tmp_path / "g.toml")],
        capture_output=True, text=True, timeout=120,
    )
    assert out.returncode == 1
    assert out.stderr.count("\n") == 1 and "000_mask.png: expected size 40x20" in out.stderr
    assert not (tmp_path / "g.toml").exists()
