"""Writing a calibrated gripper colour as a TOML calibration file (S2 §2)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import tomli_w

from gripsight.config import LabRange
from gripsight.errors import SourceError
from gripsight.grasp.segment import SeparationReport

__all__ = ["calibration_toml", "write_calibration"]


def _percent(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{100.0 * value:.2f} %"


def calibration_toml(
    lab_range: LabRange,
    report: SeparationReport | None = None,
    *,
    names: Sequence[str] = (),
    source: str | Path | None = None,
) -> str:
    """The Lab range as a ``[grasp.gripper_lab]`` TOML table that ``load_config`` and
    :func:`gripsight.sources.calibration.read_calibration` read.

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
