"""Pictures of what the grasp monitor sees (S2 Fig. 10-11). Drawing returns new images."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.grasp.monitor import GraspStatus, at_frame_size
from gripsight.grasp.segment import check_colour

__all__ = ["draw_grasp"]

BoolImage = NDArray[np.bool_]

_PINK = (255, 64, 200)  # S2 Fig. 11 shows the contact points in pink
_MAGENTA_DIM = (150, 60, 150)
_YELLOW = (240, 210, 40)
_CYAN = (40, 200, 240)
_GREEN = (40, 220, 90)
_RED = (230, 40, 40)
_BLUE = (60, 120, 255)
_WHITE = (235, 235, 235)
_ORANGE = (255, 150, 40)
_ALPHA = 0.45  # opacity of the mask tints
_BAR_PX = 28  # height of the title bar


def _tint(image: NDArray[np.uint8], mask: BoolImage | None, rgb: tuple[int, int, int]) -> None:
    if mask is None or not mask.any():
        return
    colour = np.asarray(rgb, dtype=np.float32)
    pixels = image[mask].astype(np.float32)
    image[mask] = np.rint(pixels * (1.0 - _ALPHA) + colour * _ALPHA).astype(np.uint8)


def _thicken(mask: BoolImage) -> BoolImage:
    grown = cv2.dilate(mask.view(np.uint8), np.ones((3, 3), dtype=np.uint8))
    return np.asarray(grown, dtype=np.uint8).view(np.bool_)


def _title(status: GraspStatus) -> str:
    if not status.valid:
        return f"not valid: {status.reason}"
    verdict = "HELD" if status.held else "not held"
    if status.holes is not None:
        return (
            f"{verdict}  on missing depth (transparent?)  "
            f"{100 * status.contact_length_m:.0f} cm contact"
        )
    return f"{verdict}  {status.contact_points} contact points  {status.gripper_pixels} gripper px"


def _bar(image: NDArray[np.uint8], text: str, colour: tuple[int, int, int]) -> None:
    cv2.rectangle(image, (0, 0), (image.shape[1], _BAR_PX), (0, 0, 0), -1)
    cv2.putText(image, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, colour, 1, cv2.LINE_AA)


def draw_grasp(
    colour: NDArray[np.uint8],
    status: GraspStatus,
    *,
    title: str | None = None,
    panels: bool = False,
) -> NDArray[np.uint8]:
    """The frame with the Lab mask, the arm contour and the contact points (S2 Fig. 10).

    On the frame: gripper-coloured pixels tinted cyan, the isolated gripper green, the
    objects contained between the fingers blue, the arm contour (contours from the image
    bottom) yellow, and the counted contact points pink (S2 Fig. 11); where the verdict
    rests on missing depth between the fingers (``status.holes``, a transparent object),
    those regions orange and their contact with the gripper pink. A bar on top gives
    the verdict.

    Parameters
    ----------
    colour : ndarray, shape (H, W, 3), uint8
        The RGB frame ``status`` was computed on; it is not changed.
    status : GraspStatus
        From :func:`~gripsight.grasp.monitor.assess_grasp`.
    title : str or None
        Text for the bar, before the verdict (e.g. ``"#12"``).
    panels : bool
        Also draw, to the right, the Lab mask with the arm contour (S2 Fig. 10, second
        column) and every raw contact point (dim) with the counted ones (pink) on black
        (fourth and last columns).

    Returns
    -------
    ndarray, shape (H, W, 3) or (H, 3 W, 3), uint8
        RGB.
    """
    colour = check_colour(colour)

    def full(mask: BoolImage | None) -> BoolImage | None:
        return None if mask is None else at_frame_size(mask, status.pixel_step, colour.shape)

    lab_mask, arm, contacts = full(status.lab_mask), full(status.arm), full(status.contacts)
    out = colour.copy()
    _tint(out, lab_mask, _CYAN)
    _tint(out, full(status.gripper), _GREEN)
    _tint(out, full(status.objects), _BLUE)
    if arm is not None:
        out[arm] = _YELLOW
    if contacts is not None and contacts.any():
        out[_thicken(contacts)] = _PINK
    holes = full(status.holes)
    if holes is not None:
        _tint(out, holes, _ORANGE)
        boundary = full(status.contact_boundary)
        if boundary is not None and boundary.any():
            out[_thicken(boundary)] = _PINK
    text = _title(status) if title is None else f"{title}  {_title(status)}"
    _bar(out, text, _GREEN if status.held else (_WHITE if status.valid else _RED))
    if not panels:
        return out

    shape = colour.shape
    lab = np.zeros(shape, dtype=np.uint8)
    if lab_mask is not None:
        lab[lab_mask] = _WHITE
    if arm is not None:
        lab[arm] = _YELLOW
    _bar(lab, "Lab segmentation + arm contour", _WHITE)
    touch = np.zeros(shape, dtype=np.uint8)
    contact_map = full(status.contact_map)
    if contact_map is not None:
        touch[contact_map] = _MAGENTA_DIM
    if contacts is not None and contacts.any():
        touch[_thicken(contacts)] = _PINK
    _bar(touch, "contact points: all (dim), between the fingers (pink)", _WHITE)
    return np.hstack((out, lab, touch))
