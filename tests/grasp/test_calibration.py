"""Calibration folders (``NNN.png`` + ``NNN_mask.png``) and the calibrated range as TOML."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from gripsight.config import LabRange, load_config
from gripsight.errors import ConfigError, SourceError
from gripsight.grasp import assess_grasp
from gripsight.grasp.monitor import at_frame_size
from gripsight.sinks.calibration import calibration_toml, write_calibration
from gripsight.sources.calibration import calibrate_folder, load_calibration_folder
from gripsight.synthetic.head import HeadScene, render_calibration_images, render_head_view


def _write_folder(
    folder: Path, count: int = 5, seed: int = 0
) -> list[tuple[np.ndarray, np.ndarray]]:
    folder.mkdir(parents=True, exist_ok=True)
    pairs = render_calibration_images(count=count, seed=seed, width=320, height=240)
    for i, (image, mask) in enumerate(pairs):
        assert cv2.imwrite(str(folder / f"{i:03d}.png"), image[..., ::-1])
        assert cv2.imwrite(str(folder / f"{i:03d}_mask.png"), mask)
    return pairs


def test_a_folder_reads_back_in_number_order(tmp_path: Path) -> None:
    pairs = _write_folder(tmp_path / "cal", count=3)
    (tmp_path / "cal" / "notes.txt").write_text("ignored")
    found = load_calibration_folder(tmp_path / "cal")
    assert found.names == ("000.png", "001.png", "002.png") and len(found) == 3
    for (image, mask), got_image, got_mask in zip(pairs, found.images, found.masks, strict=True):
        assert np.array_equal(got_image, image)  # RGB, lossless
        assert np.array_equal(got_mask, mask)


def test_a_sequence_folder_is_read_through_its_calibration_folder(tmp_path: Path) -> None:
    _write_folder(tmp_path / "seq" / "calibration", count=2)
    (tmp_path / "seq" / "sequence.json").write_text("{}")
    found = load_calibration_folder(tmp_path / "seq")
    assert found.folder == tmp_path / "seq" / "calibration" and len(found) == 2


def test_calibrated_toml_reads_back_through_load_config(tmp_path: Path) -> None:
    _write_folder(tmp_path / "cal")
    lab_range, report, found = calibrate_folder(tmp_path / "cal")
    assert report.true_positive_rate > 0.97 and report.false_positive_rate < 0.001
    target = tmp_path / "gripper.toml"
    write_calibration(target, lab_range, report, names=found.names, source=found.folder)
    text = target.read_text()
    assert "[grasp.gripper_lab]" in text and "false-positive rate" in text and "000.png" in text
    config = load_config(target)
    assert config.grasp.gripper_lab == lab_range
    assert config.grasp.depth_threshold_m == 0.01  # the rest keeps its defaults
    # ... and the range it gives finds the gripper on a frame of the same scene.
    v = render_head_view(HeadScene(width=320, height=240, grasp_frame=0), 0)
    status = assess_grasp(v.frame.colour, v.frame.depth, params=config.grasp)
    assert status.held and status.gripper is not None
    gripper = at_frame_size(status.gripper, status.pixel_step, v.frame.colour.shape)
    assert (gripper == v.gripper_mask).mean() > 0.995  # every second pixel: its borders


def test_calibration_toml_without_a_report_is_the_table_alone() -> None:
    text = calibration_toml(LabRange(1, 2, 3, 4, 5, 6))
    body = [line for line in text.splitlines() if not line.startswith("#")]
    assert body == [
        "[grasp.gripper_lab]", "l_min = 1", "l_max = 2", "a_min = 3", "a_max = 4",
        "b_min = 5", "b_max = 6",
    ]


@pytest.mark.parametrize(
    "table, message",
    [
        ("l_min = 300", r"grasp.gripper_lab.l_min: expected an integer in \[0, 255\], got 300"),
        ("a_min = 200\na_max = 100", "grasp.gripper_lab.a_min: expected <= a_max = 100"),
        ("b_max = 1.5", "grasp.gripper_lab.b_max: expected an integer"),
        ("c_min = 1", "unknown key grasp.gripper_lab.c_min"),
    ],
)
def test_bad_calibration_files_name_the_key(tmp_path: Path, table: str, message: str) -> None:
    path = tmp_path / "gripper.toml"
    path.write_text(f"[grasp.gripper_lab]\n{table}\n")
    with pytest.raises(ConfigError, match=f"gripper.toml: {message}"):
        load_config(path)


def test_a_missing_calibration_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="gripper.toml: no such configuration file"):
        load_config(tmp_path / "gripper.toml")


def _folder_with(tmp_path: Path, **files: np.ndarray | bytes) -> Path:
    folder = tmp_path / "cal"
    folder.mkdir()
    for name, content in files.items():
        path = folder / name.replace("__", ".")
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            assert cv2.imwrite(str(path), content)
    return folder


IMAGE = np.full((20, 30, 3), 90, np.uint8)
MASK = np.zeros((20, 30), np.uint8)
MASK[5:15, 5:15] = 255


@pytest.mark.parametrize(
    "files, message",
    [
        ({}, "cal: no calibration images; expected NNN.png with NNN_mask.png"),
        ({"001__png": IMAGE}, r"001.png: no mask; expected 001_mask.png beside it"),
        ({"001__png": IMAGE, "001_mask__png": MASK, "002_mask__png": MASK},
         r"002_mask.png: no image; expected 002.png beside it"),
        ({"001__png": IMAGE, "001_mask__png": MASK[:10]},
         r"001_mask.png: expected size 30x20 like 001.png, got 30x10"),
        ({"001__png": IMAGE, "001_mask__png": np.where(MASK > 0, 200, 0).astype(np.uint8)},
         r"001_mask.png: expected only 0 and 255 \(255 = gripper\), got also 200"),
        ({"001__png": IMAGE, "001_mask__png": np.dstack([MASK] * 3)},
         r"001_mask.png: expected an 8-bit single-channel mask .* got 3 channel"),
        ({"001__png": IMAGE, "001_mask__png": MASK.astype(np.uint16) * 257},
         r"001_mask.png: expected an 8-bit single-channel mask .* of uint16"),
        ({"001__png": b"not a png", "001_mask__png": MASK}, r"001.png: cannot read as an image"),
    ],
)
def test_bad_calibration_folders_name_the_file(
    tmp_path: Path, files: dict[str, np.ndarray | bytes], message: str
) -> None:
    folder = _folder_with(tmp_path, **files)
    with pytest.raises(SourceError, match=message):
        load_calibration_folder(folder)


def test_missing_folders_and_empty_masks_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="nowhere: no such calibration folder"):
        load_calibration_folder(tmp_path / "nowhere")
    (tmp_path / "file.png").write_bytes(b"x")
    with pytest.raises(SourceError, match="file.png: not a folder"):
        load_calibration_folder(tmp_path / "file.png")
    folder = _folder_with(tmp_path, **{"000__png": IMAGE, "000_mask__png": np.zeros_like(MASK)})
    assert len(load_calibration_folder(folder)) == 1  # reading is fine ...
    with pytest.raises(SourceError, match="no mask marks any gripper pixel"):
        calibrate_folder(folder)  # ... calibrating is not


def test_write_calibration_reports_an_unwritable_path(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="cannot write"):
        write_calibration(tmp_path / "no" / "such" / "gripper.toml", LabRange())
