"""Reading gripper-colour calibrations: calibration folders and calibration files (S2 §2).

A calibration folder holds images of the gripper and their masks, as the sequence
format's ``calibration/`` folder: ``NNN.png`` (colour) and ``NNN_mask.png`` (8-bit,
single channel, 255 = gripper, 0 = background). S2 §2 uses five images under different
lighting. A calibration file is the ``[grasp.gripper_lab]`` TOML table that
:func:`gripsight.sinks.calibration.write_calibration` writes.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import (
    PLAIN_LAB_RANGE,
    GraspParams,
    LabCalibrationParams,
    LabRange,
    load_config,
    read_toml,
)
from gripsight.errors import ConfigError, InputError, SourceError
from gripsight.grasp.segment import SeparationReport, calibrate_lab_range

__all__ = [
    "CalibrationSet",
    "load_calibration_folder",
    "calibrate_folder",
    "read_calibration",
    "NoGripperColour",
    "resolve_gripper_colour",
]

_IMAGE = re.compile(r"^(\d+)\.png$", re.IGNORECASE)
_MASK = re.compile(r"^(\d+)_mask\.png$", re.IGNORECASE)
_DEFAULT_CALIBRATION = LabCalibrationParams()


@dataclass(frozen=True, eq=False)
class CalibrationSet:
    """Calibration images and masks read from one folder, in number order.

    Parameters
    ----------
    folder : Path
        The folder they were read from.
    names : tuple of str
        The image file names (``000.png``, ...).
    images : tuple of ndarray, shape (H, W, 3), uint8
        RGB.
    masks : tuple of ndarray, shape (H, W), uint8
        0 or 255 (255 = gripper), the size of their image.
    """

    folder: Path
    names: tuple[str, ...]
    images: tuple[NDArray[np.uint8], ...]
    masks: tuple[NDArray[np.uint8], ...]

    def __len__(self) -> int:
        return len(self.images)


def _read_image(path: Path) -> NDArray[np.uint8]:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise SourceError(f"{path}: cannot read as an image")
    return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)


def _read_mask(path: Path, image_path: Path, shape: tuple[int, ...]) -> NDArray[np.uint8]:
    mask = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if mask is None:
        raise SourceError(f"{path}: cannot read as an image")
    if mask.ndim != 2 or mask.dtype != np.uint8:
        channels = 1 if mask.ndim == 2 else mask.shape[2]
        raise SourceError(
            f"{path}: expected an 8-bit single-channel mask (255 = gripper), got "
            f"{channels} channel(s) of {mask.dtype}"
        )
    if mask.shape != shape[:2]:
        raise SourceError(
            f"{path}: expected size {shape[1]}x{shape[0]} like {image_path.name}, "
            f"got {mask.shape[1]}x{mask.shape[0]}"
        )
    values = np.unique(mask)
    odd = values[(values != 0) & (values != 255)]
    if len(odd):
        shown = ", ".join(str(int(v)) for v in odd[:5]) + (", ..." if len(odd) > 5 else "")
        raise SourceError(f"{path}: expected only 0 and 255 (255 = gripper), got also {shown}")
    return np.asarray(mask, dtype=np.uint8)


def load_calibration_folder(path: str | Path) -> CalibrationSet:
    """Read the ``NNN.png`` / ``NNN_mask.png`` pairs of a calibration folder.

    Parameters
    ----------
    path : str or Path
        The calibration folder, or a sequence folder holding a ``calibration/`` folder.

    Returns
    -------
    CalibrationSet
        Pairs in number order.

    Raises
    ------
    SourceError
        The folder is missing, holds no pairs, an image has no mask or a mask no image,
        a file cannot be read, a mask is not 8-bit single channel, differs in size from
        its image or holds values other than 0 and 255. The message starts with the
        folder or file.
    """
    folder = Path(path)
    if not folder.exists():
        raise SourceError(f"{folder}: no such calibration folder")
    if not folder.is_dir():
        raise SourceError(f"{folder}: not a folder; expected a calibration folder")
    if (folder / "calibration").is_dir():
        folder = folder / "calibration"
    images: dict[int, Path] = {}
    masks: dict[int, Path] = {}
    for entry in folder.iterdir():
        for pattern, found in ((_IMAGE, images), (_MASK, masks)):
            match = pattern.match(entry.name)
            if match and entry.is_file():
                found[int(match.group(1))] = entry
    if not images and not masks:
        raise SourceError(
            f"{folder}: no calibration images; expected NNN.png with NNN_mask.png "
            "(8-bit, 255 = gripper)"
        )
    for number in sorted(images.keys() - masks.keys()):
        image = images[number]
        raise SourceError(f"{image}: no mask; expected {image.stem}_mask.png beside it")
    for number in sorted(masks.keys() - images.keys()):
        mask = masks[number]
        stem = mask.name[: -len("_mask.png")]
        raise SourceError(f"{mask}: no image; expected {stem}.png beside it")
    names: list[str] = []
    colour: list[NDArray[np.uint8]] = []
    binary: list[NDArray[np.uint8]] = []
    for number in sorted(images):
        pixels = _read_image(images[number])
        names.append(images[number].name)
        colour.append(pixels)
        binary.append(_read_mask(masks[number], images[number], pixels.shape))
    return CalibrationSet(folder, tuple(names), tuple(colour), tuple(binary))


def calibrate_folder(
    path: str | Path, *, params: LabCalibrationParams = _DEFAULT_CALIBRATION
) -> tuple[LabRange, SeparationReport, CalibrationSet]:
    """Read a calibration folder and derive the gripper's Lab range from it.

    Parameters
    ----------
    path : str or Path
        See :func:`load_calibration_folder`.
    params : LabCalibrationParams

    Returns
    -------
    lab_range : LabRange
    report : SeparationReport
    images : CalibrationSet

    Raises
    ------
    SourceError
        See :func:`load_calibration_folder`; also when no mask has gripper pixels.
    InputError
        The calibrated range holds none of the gripper pixels; the message names the
        folder.
    """
    found = load_calibration_folder(path)
    if not any(mask.any() for mask in found.masks):
        raise SourceError(f"{found.folder}: no mask marks any gripper pixel (255)")
    try:
        lab_range, report = calibrate_lab_range(
            found.images,
            found.masks,
            low_percentile=params.low_percentile,
            high_percentile=params.high_percentile,
            margin=params.margin,
            mad_k=params.mad_k,
            chroma_normalised=params.chroma_normalised,
        )
    except InputError as err:
        raise InputError(f"{found.folder}: {err}") from err
    return lab_range, report, found


def read_calibration(path: str | Path) -> LabRange:
    """The gripper's Lab range from a file written by
    :func:`gripsight.sinks.calibration.write_calibration`.

    Raises
    ------
    ConfigError
        The file cannot be read, is not TOML, has no ``[grasp.gripper_lab]`` table, or
        the table has a wrong key or value.
    """
    data = read_toml(path, "calibration file")
    if not isinstance(data.get("grasp"), dict) or "gripper_lab" not in data["grasp"]:
        raise ConfigError(
            f"{path}: no [grasp.gripper_lab] table (write one with "
            "`gripsight grasp calibrate DIR -o gripper.toml`)"
        )
    return load_config(path).grasp.gripper_lab


class NoGripperColour(ConfigError):
    """Neither a calibration file, a ``calibration/`` folder nor the configuration gives
    the gripper's colour."""


def resolve_gripper_colour(
    params: GraspParams,
    *,
    calibration: str | Path | None = None,
    sequence: str | Path | None = None,
) -> tuple[LabRange, str]:
    """The gripper colour to use, and where it came from.

    A Lab range is specific to one gripper under one lighting, so it is taken from, in
    this order: ``calibration`` (a file written by
    :func:`gripsight.sinks.calibration.write_calibration`), the ``calibration/`` folder of
    the sequence folder ``sequence`` (calibrated with ``params.calibration``), a
    ``gripper_lab`` set in ``params`` (any range other than the built-in default).

    Parameters
    ----------
    params : GraspParams
    calibration : str or Path or None
        A calibration file.
    sequence : str or Path or None
        A sequence folder, which may hold ``calibration/``; a path that is not a folder
        (a video file) is ignored.

    Returns
    -------
    lab_range : LabRange
        The gripper colour (``params.gripper_lab`` when it came from the configuration).
    where : str
        The file, the folder (with its image count and IoU) or ``"configuration"``.

    Raises
    ------
    NoGripperColour
        None of the three gives a colour.
    ConfigError, SourceError
        The calibration file or folder cannot be used.

    References
    ----------
    S2 §2: five calibration images of the gripper under different lighting.
    """
    if calibration is not None:
        return read_calibration(calibration), str(calibration)
    if sequence is not None and (Path(sequence) / "calibration").is_dir():
        folder = Path(sequence) / "calibration"
        lab, report, images = calibrate_folder(folder, params=params.calibration)
        return lab, f"{folder} ({len(images)} images, IoU {report.iou:.3f} with their masks)"
    if params.gripper_lab not in (LabRange(), PLAIN_LAB_RANGE):
        return params.gripper_lab, "configuration"
    raise NoGripperColour(
        "no gripper colour: give a calibration file (from `gripsight grasp calibrate "
        "DIR -o gripper.toml`), a sequence folder holding calibration/, or a "
        "configuration with [grasp.gripper_lab]"
    )
