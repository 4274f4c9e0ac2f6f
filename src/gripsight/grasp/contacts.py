"""The arm contour, the isolated gripper and the contact points between its fingers (S2 §3).

S2 §3 keeps, of all the depth contours, those that start at the image bottom (the camera
is on the robot's head, so the arm enters from below), combines them with the Lab
segmentation to isolate the gripper, and checks for contact points with "only the
objects contained between the robot fingers". Here:

- the contours are the 8-connected components of the depth-edge image; the arm contour
  is every component that reaches the bottom rows (:func:`arm_contour`);
- the gripper is every 8-connected component of the Lab mask that touches the arm
  contour (:func:`isolate_gripper`), so a gripper-coloured object elsewhere drops out;
- the objects are the 8-connected components of the pixels with depth that are neither
  edges nor gripper; one is contained between the fingers when most of it lies inside
  the convex hull of the gripper (:func:`objects_between_fingers`), so the table or the
  wall seen between the fingers is not;
- a contact point is a raw contact point on the arm contour within reach of both the
  gripper and a contained object (:func:`count_contacts`);
- the contact is measured in metres along the gripper's boundary, only where the object
  is at the gripper's depth (:func:`measure_contact`);
- where no object with depth touches the gripper, a wide region without depth readings
  between the fingers may: a transparent object, seen through (:func:`measure_hole_contact`).

Each step works inside the bounding box of the previous one, and on the whole image only
when that box cannot decide, so the cost follows the size of the arm in the image rather
than the size of the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import GraspParams, LabRange
from gripsight.grasp.edges import Box
from gripsight.grasp.segment import gripper_colour_by_table

__all__ = [
    "Box",
    "arm_contour",
    "isolate_gripper",
    "ColourGripper",
    "Segmented",
    "box_inside",
    "find_gripper_by_colour",
    "FingerObjects",
    "objects_between_fingers",
    "count_contacts",
    "grow_box",
    "grow_to_follow",
    "reaches_cut",
    "part_reaches_cut",
    "ContactLength",
    "measure_contact",
    "HoleContact",
    "measure_hole_contact",
]

BoolImage = NDArray[np.bool_]

_DEFAULT = GraspParams()
_NEIGHBOURS = np.ones((3, 3), dtype=np.uint8)


def grow_box(box: Box, margin_px: int, shape: tuple[int, ...]) -> Box:
    """``box`` grown by ``margin_px`` on every side and clipped to an image of ``shape``."""
    x, y, w, h = box
    height, width = shape[:2]
    x0, y0 = max(x - margin_px, 0), max(y - margin_px, 0)
    x1, y1 = min(x + w + margin_px, width), min(y + h + margin_px, height)
    return x0, y0, x1 - x0, y1 - y0


def _slices(box: Box) -> tuple[slice, slice]:
    x, y, w, h = box
    return slice(y, y + h), slice(x, x + w)


def _bounding_box(mask: BoolImage, origin: tuple[int, int] = (0, 0)) -> Box | None:
    rows = np.flatnonzero(mask.any(axis=1))
    if len(rows) == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    x, y = origin
    return (
        x + int(cols[0]),
        y + int(rows[0]),
        int(cols[-1] - cols[0]) + 1,
        int(rows[-1] - rows[0]) + 1,
    )


def arm_contour(
    edges: BoolImage, *, bottom_margin_px: int = _DEFAULT.bottom_margin_px
) -> tuple[BoolImage, Box | None]:
    """The depth contours that start at the image bottom.

    Parameters
    ----------
    edges : ndarray, shape (H, W), bool
        Depth edges (:func:`~gripsight.grasp.edges.depth_edges`).
    bottom_margin_px : int
        A contour starts at the bottom when it reaches this many rows from the last one.

    Returns
    -------
    arm : ndarray, shape (H, W), bool
        Every 8-connected edge component that reaches the bottom rows.
    box : (x, y, width, height) or None
        Bounding box of ``arm``; None when there is no such contour.

    References
    ----------
    S2 §3 and Fig. 7: "all the contours out of the image bottom are discarded".

    Examples
    --------
    >>> e = np.zeros((6, 6), bool); e[2:, 1] = True; e[1, 4] = True
    >>> arm, box = arm_contour(e, bottom_margin_px=0)
    >>> arm.astype(int)[:, 1].tolist(), bool(arm[1, 4]), box
    ([0, 0, 1, 1, 1, 1], False, (1, 2, 1, 4))
    """
    height = edges.shape[0]
    first_row = max(height - 1 - bottom_margin_px, 0)
    band = edges[first_row:]
    if not band.any():
        return np.zeros_like(edges), None
    # One seed per 8-connected piece of the bottom band, then a flood fill from each:
    # the fill visits only the edge pixels of the contours it follows.
    n, labels = cv2.connectedComponents(band.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    pieces, first = np.unique(np.asarray(labels).ravel(), return_index=True)
    image = edges.view(np.uint8).copy()
    for index in first[pieces > 0]:
        row, col = divmod(int(index), band.shape[1])
        seed = (col, first_row + row)
        if image[seed[1], seed[0]] == 1:
            cv2.floodFill(image, None, seed, 2, 0, 0, 8)
    arm: BoolImage = image == 2
    return arm, _bounding_box(arm)


def isolate_gripper(
    lab_mask: BoolImage, arm: BoolImage, *, box: Box | None = None
) -> tuple[BoolImage, Box | None]:
    """The gripper: the Lab-mask components that touch the arm contour.

    A component touches the contour when one of its pixels is on it or next to it
    (8-neighbourhood), which allows a one-pixel misalignment of colour and depth
    borders.

    Parameters
    ----------
    lab_mask : ndarray, shape (H, W), bool
        Gripper-coloured pixels (:func:`~gripsight.grasp.segment.segment_lab`).
    arm : ndarray, shape (H, W), bool
        The arm contour (:func:`arm_contour`).
    box : (x, y, width, height) or None
        Look for components only inside this box (they are cut at its sides); the whole
        image when None. With the arm contour's box grown by one pixel, a gripper whose
        outline is all depth edge lies inside; see :func:`reaches_cut`.

    Returns
    -------
    gripper : ndarray, shape (H, W), bool
    box : (x, y, width, height) or None
        Bounding box of ``gripper``; None when it is empty.

    References
    ----------
    S2 §3: "Once the contours are obtained, they are combined with the colour segmented
    image. In this way, the gripper is properly identified within the visual scene."
    """
    region = box if box is not None else (0, 0, lab_mask.shape[1], lab_mask.shape[0])
    gripper = np.zeros_like(lab_mask)
    roi = _slices(region)
    lab_roi = np.ascontiguousarray(lab_mask[roi])
    near_arm = np.asarray(cv2.dilate(arm[roi].view(np.uint8), _NEIGHBOURS), dtype=np.uint8)
    seeds = lab_roi & near_arm.view(np.bool_)
    if not seeds.any():
        return gripper, None
    inside, (x0, y0, w, h) = _components_holding(lab_roi, seeds)
    gripper[roi][y0 : y0 + h, x0 : x0 + w] = inside
    return gripper, (region[0] + x0, region[1] + y0, w, h)


def _components_with_stats(mask: BoolImage) -> tuple[int, Any, Any, Any]:
    """:func:`cv2.connectedComponentsWithStats` (8-connected) by Grana's block algorithm.

    The same components as the default algorithm, which with statistics took three
    times as long on a 640x480 mask (2.4 ms against 0.7 ms, one thread).
    """
    return cv2.connectedComponentsWithStatsWithAlgorithm(
        mask.view(np.uint8), 8, cv2.CV_32S, cv2.CCL_GRANA
    )


def _components_holding(part: BoolImage, seeds: BoolImage) -> tuple[BoolImage, Box]:
    """The 8-connected components of ``part`` that hold a pixel of ``seeds`` (some must),
    cut to their joint bounding box, and that box within ``part``."""
    n, labels_img, stats, _ = _components_with_stats(part)
    labels = np.asarray(labels_img)
    lut = np.zeros(n, dtype=bool)
    lut[labels[seeds]] = True
    lut[0] = False
    chosen = np.asarray(stats)[lut]
    # The components' joint box: only its pixels can be in them.
    x0 = int(chosen[:, cv2.CC_STAT_LEFT].min())
    y0 = int(chosen[:, cv2.CC_STAT_TOP].min())
    x1 = int((chosen[:, cv2.CC_STAT_LEFT] + chosen[:, cv2.CC_STAT_WIDTH]).max())
    y1 = int((chosen[:, cv2.CC_STAT_TOP] + chosen[:, cv2.CC_STAT_HEIGHT]).max())
    inside: BoolImage = np.take(lut, labels[y0:y1, x0:x1])
    return inside, (x0, y0, x1 - x0, y1 - y0)


@dataclass(frozen=True, eq=False)
class Segmented:
    """The gripper colour already segmented inside ``box``.

    Parameters
    ----------
    lab_mask : ndarray, shape (H, W), bool
        Gripper-coloured pixels (valid inside ``box``).
    lightness : ndarray, shape (H, W), uint8
        Lab L (valid inside ``box``).
    box : (x, y, width, height)
    """

    lab_mask: BoolImage
    lightness: NDArray[np.uint8]
    box: Box


def box_inside(inner: Box, outer: Box) -> bool:
    """Whether box ``inner`` lies inside box ``outer``.

    >>> box_inside((2, 2, 3, 3), (0, 0, 5, 5)), box_inside((2, 2, 4, 3), (0, 0, 5, 5))
    (True, False)
    """
    x, y, w, h = inner
    ox, oy, ow, oh = outer
    return x >= ox and y >= oy and x + w <= ox + ow and y + h <= oy + oh


@dataclass(frozen=True, eq=False)
class ColourGripper:
    """The gripper found by its colour alone (:func:`find_gripper_by_colour`).

    Parameters
    ----------
    gripper : ndarray, shape (H, W), bool
        The gripper's pixels.
    box : (x, y, width, height) or None
        Bounding box of ``gripper``; None when no gripper-coloured region was found.
    lab_mask : ndarray, shape (H, W), bool
        Gripper-coloured pixels of the region segmented at full resolution (False
        elsewhere).
    lightness : ndarray, shape (H, W), uint8
        Lab L of that region (0 elsewhere).
    """

    gripper: BoolImage
    box: Box | None
    lab_mask: BoolImage
    lightness: NDArray[np.uint8]


def find_gripper_by_colour(
    colour: NDArray[np.uint8],
    *,
    lab_range: LabRange,
    chroma_normalised: bool,
    step_px: int = _DEFAULT.search_step_px,
    join_fraction: float = _DEFAULT.join_fraction,
    segmented: Segmented | None = None,
) -> ColourGripper:
    """The gripper: the largest gripper-coloured region, with the large ones beside it.

    1. On the coarse grid (every ``step_px``-th pixel and row), the 8-connected
       components of the gripper-coloured pixels; the largest is the gripper, and so is
       any other of at least ``join_fraction`` of its size whose box meets the largest's
       box grown by half its larger side (a finger an occluder cut off from the palm).
    2. At full resolution, inside those components' box grown by ``step_px``: the
       8-connected components of the gripper-coloured pixels that hold a chosen coarse
       pixel. A component that runs on to a side of that region is followed in a region
       grown by half the larger side of the gripper's box, up to the whole frame.

    Parameters
    ----------
    colour : ndarray, shape (H, W, 3), uint8
        RGB image.
    lab_range : LabRange
        The gripper's colour range.
    chroma_normalised : bool
        Whether ``lab_range`` applies to the normalised chroma
        (:func:`~gripsight.grasp.segment.normalise_chroma`).
    step_px : int
        Coarse grid step, pixels (1 = every pixel).
    join_fraction : float
    segmented : Segmented, optional
        A region already segmented with the same ``lab_range`` (by S2's isolation, before
        this falls back to the colour): step 2 copies its mask and lightness where its
        region lies inside, instead of converting those pixels again.

    Returns
    -------
    ColourGripper

    References
    ----------
    *gripsight*. S2 §3 isolates the gripper by its colour on the depth contours that
    start at the image bottom (:func:`arm_contour`, :func:`isolate_gripper`); here the
    colour and the size decide, so no depth contour has to join the gripper to the arm.

    Examples
    --------
    >>> from gripsight.config import LabRange
    >>> image = np.zeros((40, 40, 3), np.uint8)
    >>> image[10:20, 5:25] = (230, 120, 30)          # the gripper, orange
    >>> image[30:33, 30:33] = (230, 120, 30)         # a small orange speck
    >>> orange = LabRange(l_min=100, l_max=255, a_min=140, a_max=200, b_min=150, b_max=230)
    >>> found = find_gripper_by_colour(image, lab_range=orange, chroma_normalised=False)
    >>> found.box, int(found.gripper.sum())
    ((5, 10, 20, 10), 200)
    """
    height, width = colour.shape[:2]
    lab_mask = np.zeros((height, width), dtype=bool)
    lightness = np.zeros((height, width), dtype=np.uint8)
    step = max(int(step_px), 1)
    coarse = _every_nth(colour, step)
    coarse_mask, _ = gripper_colour_by_table(
        coarse, lab_range=lab_range, chroma_normalised=chroma_normalised
    )
    n, labels_img, stats_img, _ = _components_with_stats(coarse_mask)
    if n <= 1:
        return ColourGripper(np.zeros_like(lab_mask), None, lab_mask, lightness)
    stats = np.asarray(stats_img)
    areas = stats[1:, cv2.CC_STAT_AREA]
    largest = 1 + int(np.argmax(areas))
    lx, ly, lw, lh = (int(v) for v in stats[largest, :4])
    reach = max(lw, lh) // 2
    x0, y0, x1, y1 = lx - reach, ly - reach, lx + lw + reach, ly + lh + reach
    left, top = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    right = left + stats[:, cv2.CC_STAT_WIDTH]
    bottom = top + stats[:, cv2.CC_STAT_HEIGHT]
    chosen = (
        (stats[:, cv2.CC_STAT_AREA] >= join_fraction * areas[largest - 1])
        & (left < x1) & (right > x0) & (top < y1) & (bottom > y0)
    )
    chosen[0] = False
    chosen[largest] = True
    cx0, cy0 = int(left[chosen].min()), int(top[chosen].min())
    cx1, cy1 = int(right[chosen].max()), int(bottom[chosen].max())
    seeds_coarse = _Seeds(np.asarray(labels_img), chosen)
    region = grow_box(
        (cx0 * step, cy0 * step, (cx1 - cx0) * step, (cy1 - cy0) * step), step, colour.shape
    )
    done: Box | None = None
    while True:
        if region != done:
            roi = _slices(region)
            if segmented is not None and box_inside(region, segmented.box):
                lab_mask[roi] = segmented.lab_mask[roi]
                lightness[roi] = segmented.lightness[roi]
            else:
                lab_mask[roi], lightness[roi] = gripper_colour_by_table(
                    colour[roi], lab_range=lab_range, chroma_normalised=chroma_normalised
                )
            done = region
        gripper, box = _holding_coarse_seeds(lab_mask, seeds_coarse, step, region)
        if box is None or not reaches_cut(gripper, region):
            return ColourGripper(gripper, box, lab_mask, lightness)
        region = grow_to_follow(region, box, colour.shape)


def _every_nth(image: NDArray[np.uint8], step: int) -> NDArray[np.uint8]:
    """``image[::step, ::step]`` as a contiguous array."""
    height, width = image.shape[:2]
    if step > 1 and height % step == 0 and width % step == 0:
        # Nearest-neighbour resizing by an exact factor picks the same pixels, faster.
        return np.asarray(
            cv2.resize(
                image, (width // step, height // step), interpolation=cv2.INTER_NEAREST
            ),
            dtype=image.dtype,
        )
    return np.ascontiguousarray(image[::step, ::step])


@dataclass(frozen=True, eq=False)
class _Seeds:
    """The chosen components of the coarse grid: ``labels`` and which labels are chosen."""

    labels: NDArray[np.int32]
    chosen: NDArray[np.bool_]

    def __getitem__(self, key: tuple[slice, slice]) -> BoolImage:
        out: BoolImage = self.chosen[self.labels[key]]
        return out


def _holding_coarse_seeds(
    mask: BoolImage, seeds_coarse: _Seeds, step: int, region: Box
) -> tuple[BoolImage, Box | None]:
    """The 8-connected components of ``mask`` inside ``region`` that hold a seed of the
    coarse grid (``seeds_coarse[i, j]`` is pixel ``(i * step, j * step)``)."""
    x, y, w, h = region
    roi = _slices(region)
    part = np.ascontiguousarray(mask[roi])
    seeds = np.zeros_like(part)
    # The coarse pixels inside the region, at their full-resolution places.
    i0, j0 = -(-y // step), -(-x // step)
    i1, j1 = -(-(y + h) // step), -(-(x + w) // step)
    seeds[i0 * step - y :: step, j0 * step - x :: step] = seeds_coarse[i0:i1, j0:j1]
    seeds &= part
    gripper = np.zeros_like(mask)
    if not seeds.any():
        return gripper, None
    inside, (bx, by, bw, bh) = _components_holding(part, seeds)
    gripper[roi][by : by + bh, bx : bx + bw] = inside
    return gripper, (x + bx, y + by, bw, bh)


def grow_to_follow(region: Box, box: Box, shape: tuple[int, ...]) -> Box:
    """The region holding ``region`` and ``box`` grown by half its larger side, clipped to
    an image of ``shape``: where to look again for something (in ``box``) that ran on to
    a side of ``region``."""
    x, y, w, h = box
    grown = grow_box(box, max(max(w, h) // 2, 1), shape)
    x0, y0 = min(region[0], grown[0]), min(region[1], grown[1])
    x1 = max(region[0] + region[2], grown[0] + grown[2])
    y1 = max(region[1] + region[3], grown[1] + grown[3])
    return x0, y0, x1 - x0, y1 - y0


def reaches_cut(mask: BoolImage, box: Box) -> bool:
    """Whether ``mask`` touches a side of ``box`` that is not a side of the image.

    A component found inside ``box`` that does may run on beyond it.
    """
    x, y, w, h = box
    return part_reaches_cut(mask[y : y + h, x : x + w], box, mask.shape)


def part_reaches_cut(part: BoolImage, box: Box, shape: tuple[int, ...]) -> bool:
    """Whether ``part`` (the pixels of ``box`` of an image of ``shape``) touches a side of
    ``box`` that is not a side of the image."""
    x, y, w, h = box
    height, width = shape[:2]
    return bool(
        (y > 0 and part[0].any())
        or (y + h < height and part[-1].any())
        or (x > 0 and part[:, 0].any())
        or (x + w < width and part[:, -1].any())
    )


@dataclass(frozen=True, eq=False)
class FingerObjects:
    """What lies between the fingers on one frame.

    Parameters
    ----------
    between : ndarray, shape (H, W), bool
        The convex hull of the gripper, less the gripper itself.
    objects : ndarray, shape (H, W), bool
        Pixels of the objects contained between the fingers.
    count : int
        How many such objects.
    """

    between: BoolImage
    objects: BoolImage
    count: int


def objects_between_fingers(
    free: BoolImage,
    gripper: BoolImage,
    box: Box,
    *,
    min_inside_fraction: float = _DEFAULT.min_inside_fraction,
    min_object_pixels: int = _DEFAULT.min_object_pixels,
) -> FingerObjects:
    """The objects contained between the fingers.

    The objects are the 8-connected components of ``free``; one is contained when at
    least ``min_inside_fraction`` of its pixels lie in the convex hull of the gripper.
    Components are labelled inside the gripper's bounding box grown by half its larger
    side, and on the whole image only when a component cut by that region's border
    passes the test on its part inside it.

    Parameters
    ----------
    free : ndarray, shape (H, W), bool
        Pixels with depth that are neither depth edges nor gripper.
    gripper : ndarray, shape (H, W), bool
        The isolated gripper (:func:`isolate_gripper`).
    box : (x, y, width, height)
        Bounding box of ``gripper``.
    min_inside_fraction : float
        Fraction of an object's pixels that must lie in the gripper's convex hull.
    min_object_pixels : int
        Smaller components are ignored.

    Returns
    -------
    FingerObjects

    References
    ----------
    S2 §3: "only the objects contained between the robot fingers are considered".
    """
    shape = gripper.shape
    hull_roi = _slices(box)
    hull = _convex_hull(gripper[hull_roi])
    between = np.zeros_like(gripper)
    between[hull_roi] = hull & ~gripper[hull_roi]
    objects = np.zeros_like(gripper)
    if not between[hull_roi].any():
        return FingerObjects(between, objects, 0)

    region = grow_box(box, max(box[2], box[3]) // 2, shape)
    contained = _contained(free, between, region, min_inside_fraction, min_object_pixels)
    if contained is None:  # an object may run on beyond the region: label the whole image
        region = (0, 0, shape[1], shape[0])
        contained = _contained(free, between, region, min_inside_fraction, min_object_pixels)
    assert contained is not None
    chosen, labels = contained
    which = np.flatnonzero(chosen)
    part = objects[_slices(region)]
    if len(which) > 2:  # noisy depth makes many: one table lookup for all of them
        part[...] = np.take(chosen, labels)
    else:  # one pass per contained object, not per pixel
        for label in which:
            part |= labels == label
    return FingerObjects(between, objects, len(which))


def _convex_hull(mask: BoolImage) -> BoolImage:
    """The filled convex hull of ``mask``'s pixels, from the first and last pixel of each
    row (the hull of a set is the hull of its row extremes)."""
    hull = np.zeros(mask.shape, dtype=np.uint8)
    rows = np.flatnonzero(mask.any(axis=1))
    if len(rows) == 0:
        return hull.view(np.bool_)
    inner = mask[rows]
    first = np.argmax(inner, axis=1)
    last = mask.shape[1] - 1 - np.argmax(inner[:, ::-1], axis=1)
    points = np.concatenate(
        (np.column_stack((first, rows)), np.column_stack((last, rows)))
    ).astype(np.int32)
    cv2.fillConvexPoly(hull, cv2.convexHull(points), 1)
    return hull.view(np.bool_)


def _contained(
    free: BoolImage,
    between: BoolImage,
    region: Box,
    min_inside_fraction: float,
    min_object_pixels: int,
) -> tuple[NDArray[np.bool_], NDArray[np.int32]] | None:
    """Which components of ``free`` inside ``region`` are contained; their labels.

    None when a component cut by a side of the region passes the test on its part
    inside: its whole may not, so the region cannot decide.
    """
    roi = _slices(region)
    n, labels_img = cv2.connectedComponents(
        np.ascontiguousarray(free[roi]).view(np.uint8), connectivity=8, ltype=cv2.CV_32S
    )
    labels = np.asarray(labels_img, dtype=np.int32)
    area = np.bincount(labels.ravel(), minlength=n)
    inside = np.bincount(labels[between[roi]], minlength=n)
    contained = (inside >= min_inside_fraction * area) & (area >= min_object_pixels)
    contained[0] = False
    x, y, w, h = region
    height, width = free.shape
    cut = np.zeros(n, dtype=bool)
    for side, is_cut in (
        (labels[0], y > 0),
        (labels[-1], y + h < height),
        (labels[:, 0], x > 0),
        (labels[:, -1], x + w < width),
    ):
        if is_cut:
            cut[side] = True
    if (contained & cut).any():
        return None
    return contained, labels


def count_contacts(
    contacts: BoolImage,
    arm: BoolImage,
    gripper: BoolImage,
    objects: BoolImage,
    box: Box,
    *,
    contact_radius_px: int = _DEFAULT.contact_radius_px,
) -> tuple[BoolImage, int]:
    """Contact points between the gripper and the objects contained between its fingers.

    A pixel counts when it is a raw contact point, on the arm contour, and within
    ``contact_radius_px`` of both the gripper and a contained object (so both sides of
    the border between a finger and the object count).

    Parameters
    ----------
    contacts : ndarray, shape (H, W), bool
        Raw contact points (:func:`~gripsight.grasp.edges.contact_points`); only the
        part inside ``box`` grown by ``contact_radius_px`` is read.
    arm : ndarray, shape (H, W), bool
        The arm contour (:func:`arm_contour`).
    gripper : ndarray, shape (H, W), bool
        The isolated gripper.
    objects : ndarray, shape (H, W), bool
        Objects contained between the fingers (:func:`objects_between_fingers`).
    box : (x, y, width, height)
        Bounding box of ``gripper``.
    contact_radius_px : int

    Returns
    -------
    points : ndarray, shape (H, W), bool
        The counted contact points.
    count : int

    References
    ----------
    S2 Algorithm 1: ``if LAB_segmented && Contact_points then nContactPoints++``, where
    ``Contact_points`` needs ``Arm_detection``; S2 §3: "the overlap between this last
    image and the raw contact points segmentation".
    """
    r = contact_radius_px
    roi = _slices(grow_box(box, r, gripper.shape))
    points = np.zeros_like(gripper)
    candidates = contacts[roi] & arm[roi]
    if not candidates.any() or not objects[roi].any():
        return points, 0
    kernel = np.ones((2 * r + 1, 2 * r + 1), dtype=np.uint8)
    near_gripper = cv2.dilate(np.ascontiguousarray(gripper[roi]).view(np.uint8), kernel)
    near_objects = cv2.dilate(np.ascontiguousarray(objects[roi]).view(np.uint8), kernel)
    found = candidates & (np.asarray(near_gripper) > 0) & (np.asarray(near_objects) > 0)
    points[roi] = found
    return points, int(np.count_nonzero(found))


@dataclass(frozen=True, eq=False)
class ContactLength:
    """The contact between the gripper and the held object, measured in metres.

    Parameters
    ----------
    boundary : ndarray, shape (H, W), bool
        The gripper's boundary pixels (one pixel thick, on the gripper) that touch a
        contained object at the gripper's depth.
    length_m : float
        Their length: each pixel counts its depth / fx metres (a pixel seen at depth
        ``d`` spans ``d / fx`` metres); a diagonal run is counted about 1 / sqrt(2)
        short.
    gripper_near_m : float
        The gripper's near depth (5th percentile of its depth readings), metres; NaN
        without any.
    """

    boundary: BoolImage
    length_m: float
    gripper_near_m: float


def measure_contact(
    depth: NDArray[np.float32],
    gripper: BoolImage,
    objects: BoolImage,
    box: Box,
    *,
    fx_px: float,
    contact_radius_px: int = _DEFAULT.contact_radius_px,
    max_contact_gap_m: float = _DEFAULT.max_contact_gap_m,
    gripper_depth_band_m: float = _DEFAULT.gripper_depth_band_m,
) -> ContactLength:
    """Length in metres of the gripper's boundary in contact with a contained object.

    A boundary pixel of the gripper (one with a neighbour that is not gripper) counts
    when a contained object lies within ``contact_radius_px + 1`` pixels of it at the
    gripper's depth: some object pixel there is no more than ``max_contact_gap_m``
    nearer or farther than the boundary pixel, and the boundary pixel itself is no
    farther than ``gripper_depth_band_m`` behind the gripper's near depth. An open
    finger seen in front of the object, or an object behind the gripper that it merely
    overlaps in the image, is not at the gripper's depth and does not count, whatever
    its pixel count. A boundary pixel without a depth reading does not count.

    Parameters
    ----------
    depth : ndarray, shape (H, W), float32
        Metres, NaN or 0 where there is no reading.
    gripper, objects : ndarray, shape (H, W), bool
        The isolated gripper and the objects contained between its fingers.
    box : (x, y, width, height)
        Bounding box of ``gripper``.
    fx_px : float
        Horizontal focal length, pixels.
    contact_radius_px : int
    max_contact_gap_m, gripper_depth_band_m : float

    Returns
    -------
    ContactLength

    References
    ----------
    S2 §3 and Algorithm 1 count contact pixels where the depth jumps by 1 to 5 cm;
    *gripsight* measures the length of the contact, object and gripper at one depth, so
    a threshold holds across distances and resolutions.

    Examples
    --------
    >>> d = np.full((8, 8), 0.5, np.float32); g = np.zeros((8, 8), bool); g[:, :4] = True
    >>> o = np.zeros((8, 8), bool); o[:, 6:] = True
    >>> m = measure_contact(d, g, o, (0, 0, 4, 8), fx_px=500.0, contact_radius_px=2)
    >>> round(m.length_m, 4)  # 8 boundary pixels at 0.5 m, 1 mm each
    0.008
    >>> d[:, 6:] = 0.6        # the object 10 cm behind the gripper: no contact
    >>> measure_contact(d, g, o, (0, 0, 4, 8), fx_px=500.0).length_m
    0.0
    """
    r = contact_radius_px + 1
    shape = gripper.shape
    boundary = np.zeros_like(gripper)
    roi = _slices(grow_box(box, r, shape))
    d = depth[roi]
    g = np.ascontiguousarray(gripper[roi])
    o = np.ascontiguousarray(objects[roi])
    with np.errstate(invalid="ignore"):
        has = (d > 0) & (d < np.inf)
    readings = d[g & has]
    if len(readings) == 0:
        return ContactLength(boundary, 0.0, math.nan)
    near = float(np.percentile(readings, 5))
    if not o.any():
        return ContactLength(boundary, 0.0, near)
    kernel = np.ones((2 * r + 1, 2 * r + 1), dtype=np.uint8)
    seen = o & has
    nearest = np.full(d.shape, np.inf, dtype=np.float32)
    farthest = np.full(d.shape, -np.inf, dtype=np.float32)
    cv2.copyTo(d, seen.view(np.uint8), nearest)
    cv2.copyTo(d, seen.view(np.uint8), farthest)
    nearest = np.asarray(cv2.erode(nearest, kernel), dtype=np.float32)
    farthest = np.asarray(cv2.dilate(farthest, kernel), dtype=np.float32)
    inner = g & has & (np.asarray(cv2.erode(g.view(np.uint8), _NEIGHBOURS)) == 0)
    gap = np.float32(max_contact_gap_m)
    with np.errstate(invalid="ignore"):
        found = (
            inner
            & (nearest <= d + gap)
            & (farthest >= d - gap)
            & (d <= np.float32(near + gripper_depth_band_m))
        )
    boundary[roi] = found
    return ContactLength(boundary, float(d[found].sum()) / fx_px, near)


@dataclass(frozen=True, eq=False)
class HoleContact:
    """The contact between the gripper and a region of missing depth between its fingers.

    Parameters
    ----------
    holes : ndarray, shape (H, W), bool
        The regions without depth readings taken as an object.
    contact : ContactLength
        Its contact with the gripper, the holes taken at the gripper's depth.
    """

    holes: BoolImage
    contact: ContactLength


def measure_hole_contact(
    depth: NDArray[np.float32],
    gripper: BoolImage,
    box: Box,
    *,
    fx_px: float,
    min_width_m: float,
    min_inside_fraction: float = _DEFAULT.min_inside_fraction,
    min_object_pixels: int = _DEFAULT.min_object_pixels,
    contact_radius_px: int = _DEFAULT.contact_radius_px,
    max_contact_gap_m: float = _DEFAULT.max_contact_gap_m,
    gripper_depth_band_m: float = _DEFAULT.gripper_depth_band_m,
) -> HoleContact:
    """Contact between the gripper and a hole in the depth between its fingers.

    A depth camera sees through a transparent object or reads nothing on it, so between
    fingers that hold one there is no surface at the gripper's depth, only missing
    readings. Here such a region is an object at the gripper's depth when

    - it is at least ``min_width_m`` wide: the missing readings are opened by a square
      that wide at the gripper's median depth, which removes the thin lines of missing
      readings along depth edges and keeps a held object's hole;
    - it is contained between the fingers as any object is
      (:func:`objects_between_fingers`: ``min_inside_fraction`` of its pixels in the
      gripper's convex hull, at least ``min_object_pixels``);

    and its contact is :func:`measure_contact`'s with the holes, and the gripper's own
    pixels without a reading, set to the gripper's median depth. The holes are sought
    in the gripper's bounding box grown by half its larger side; a hole running on
    beyond it is judged on its part inside.

    Parameters
    ----------
    depth : ndarray, shape (H, W), float32
        Metres, NaN or 0 where there is no reading.
    gripper : ndarray, shape (H, W), bool
    box : (x, y, width, height)
        Bounding box of ``gripper``.
    fx_px : float
        Horizontal focal length, pixels.
    min_width_m : float
        Narrowest hole that counts, metres at the gripper's depth.
    min_inside_fraction, min_object_pixels, contact_radius_px : see
        :func:`objects_between_fingers` and :func:`measure_contact`.
    max_contact_gap_m, gripper_depth_band_m : float
        See :func:`measure_contact`.

    Returns
    -------
    HoleContact
        Length 0 and no holes where none qualifies or the gripper has no depth reading.

    Examples
    --------
    >>> d = np.full((40, 40), 0.5, np.float32); g = np.zeros((40, 40), bool)
    >>> g[30:, 5:35] = True; g[10:30, 5:10] = True; g[10:30, 30:35] = True  # a U
    >>> d[12:30, 10:30] = np.nan     # a transparent object between the fingers
    >>> m = measure_hole_contact(d, g, (5, 10, 30, 30), fx_px=500.0, min_width_m=0.01)
    >>> round(m.contact.length_m, 3), int(m.holes.sum())
    (0.066, 360)
    >>> d[12:30, 10:30] = 0.5; d[12:30, 18:20] = np.nan  # a line along a depth edge
    >>> measure_hole_contact(d, g, (5, 10, 30, 30), fx_px=500.0, min_width_m=0.01).contact.length_m
    0.0
    """
    shape = gripper.shape
    none = HoleContact(
        np.zeros(shape, dtype=bool), ContactLength(np.zeros(shape, dtype=bool), 0.0, math.nan)
    )
    region = grow_box(box, max(box[2], box[3]) // 2, shape)
    roi = _slices(region)
    d = depth[roi]
    g = np.ascontiguousarray(gripper[roi])
    with np.errstate(invalid="ignore"):
        has = (d > 0) & (d < np.inf)
    readings = d[g & has]
    if readings.size == 0:
        return none
    gripper_m = np.float32(np.median(readings))
    side = max(3, int(round(min_width_m * fx_px / float(gripper_m))))
    holes = np.asarray(
        cv2.morphologyEx(
            (~has & ~g).view(np.uint8), cv2.MORPH_OPEN, np.ones((side, side), np.uint8)
        ),
        dtype=np.uint8,
    ).view(np.bool_)
    if not holes.any():
        return none
    x, y = region[0], region[1]
    local_box = (box[0] - x, box[1] - y, box[2], box[3])
    found = objects_between_fingers(
        holes,
        g,
        local_box,
        min_inside_fraction=min_inside_fraction,
        min_object_pixels=min_object_pixels,
    )
    if not found.objects.any():
        return none
    filled = d.astype(np.float32)  # a copy
    np.copyto(filled, gripper_m, where=found.objects | (g & ~has))
    measured = measure_contact(
        filled,
        g,
        found.objects,
        local_box,
        fx_px=fx_px,
        contact_radius_px=contact_radius_px,
        max_contact_gap_m=max_contact_gap_m,
        gripper_depth_band_m=gripper_depth_band_m,
    )
    holes_out = np.zeros(shape, dtype=bool)
    holes_out[roi] = found.objects
    boundary = np.zeros(shape, dtype=bool)
    boundary[roi] = measured.boundary
    return HoleContact(
        holes_out, ContactLength(boundary, measured.length_m, measured.gripper_near_m)
    )
