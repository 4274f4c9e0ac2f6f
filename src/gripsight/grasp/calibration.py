"""Reading a calibration folder and writing the calibrated Lab range as TOML (S2 §2).

A calibration folder holds images of the gripper and their masks, as the sequence
format's ``calibration/`` folder: ``NNN.png`` (colour) and ``NNN_mask.png`` (8-bit,
single channel, 255 = gripper, 0 = background). S2 §2 uses five images under different
lighting.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import tomli_w
from numpy.typing import NDArray

from gripsight.config import LabCalibrationParams, LabRange
from gripsight.errors import SourceError
from gripsight.grasp.segment import SeparationReport, calibrate_lab_range

__all__ = [
    "CalibrationSet",
    "load_calibration_folder",
    "calibrate_folder",
    "calibration_toml",
    "write_calibration",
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
        raise SourceError(
            f"{path}: expected only 0 and 255 (255 = gripper), got also {shown}"
        )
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
    """
    found = load_calibration_folder(path)
    if not any(mask.any() for mask in found.masks):
        raise SourceError(f"{found.folder}: no mask marks any gripper pixel (255)")
    lab_range, report = calibrate_lab_range(
        found.images,
        found.masks,
        low_percentile=params.low_percentile,
        high_percentile=params.high_percentile,
        margin=params.margin,
    )
    return lab_range, report, found


def _percent(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{100.0 * value:.2f} %"


def calibration_toml(
    lab_range: LabRange,
    report: SeparationReport | None = None,
    *,
    names: Sequence[str] = (),
    source: str | Path | None = None,
) -> str:
    """The Lab range as a ``[grasp.gripper_lab]`` TOML table that ``load_config`` reads.

    Parameters
    ----------
    lab_range : LabRange
    report : SeparationReport or None
        Written as comments above the table.
    names : sequence of str
        Calibration image names, for the comment.
    source : str or Path or None
        Where the images came from, for the comment.

    Returns
    -------
    str
        TOML text.

    Examples
    --------
    >>> print(calibration_toml(LabRange(10, 20, 130, 140, 150, 160)), end="")
    # Gripper colour for grasp monitoring (S2 §3): OpenCV 8-bit Lab, bounds included.
    [grasp.gripper_lab]
    l_min = 10
    l_max = 20
    a_min = 130
    a_max = 140
    b_min = 150
    b_max = 160
    """
    lines = ["# Gripper colour for grasp monitoring (S2 §3): OpenCV 8-bit Lab, bounds included."]
    if source is not None:
        count = f"{len(names)} images" if names else "images"
        lines.append(f"# Calibrated from {count} in {source}.")
    if report is not None:
        lines += [
            "# On those images:",
            f"#   gripper pixels in range (true-positive rate): "
            f"{_percent(report.true_positive_rate)}",
            f"#   background pixels in range (false-positive rate): "
            f"{_percent(report.false_positive_rate)}",
            f"#   intersection over union with the masks: {report.iou:.3f}",
        ]
        if names and len(names) == len(report.per_image_iou):
            per_image = ", ".join(
                f"{name} {iou:.3f}" for name, iou in zip(names, report.per_image_iou, strict=True)
            )
            lines.append(f"#   per image: {per_image}")
    table = tomli_w.dumps({"grasp": {"gripper_lab": asdict(lab_range)}})
    return "\n".join(lines) + "\n" + table


def write_calibration(
    path: str | Path,
    lab_range: LabRange,
    report: SeparationReport | None = None,
    *,
    names: Sequence[str] = (),
    source: str | Path | None = None,
) -> None:
    """Write :func:`calibration_toml` to ``path`` (replacing it).

    Raises
    ------
    SourceError
        The file cannot be written.
    """
    target = Path(path)
    text = calibration_toml(lab_range, report, names=names, source=source)
    try:
        target.write_text(text, encoding="utf-8")
    except OSError as err:
        raise SourceError(f"{target}: cannot write: {err.strerror}") from err
