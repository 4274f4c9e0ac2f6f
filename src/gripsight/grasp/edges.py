"""Depth edges and the raw contact points between two objects (S2 §3, Fig. 6-7).

A pixel is a depth edge when its depth jumps by more than the depth threshold to one of
its 8 neighbours; the pixels on both sides of a border between depth and no depth are
edges too (S2 §3: "the border pixels in terms of presence/absence of information have
been also considered as contours"). A raw contact point is a pixel where two surfaces
meet that are apart by more than the depth threshold (two objects) and less than the
contact threshold (touching): S2's "contact points between two objects separated by less
than 5 cm".

Everything is computed with minimum and maximum filters over the valid depth (3 x 3 for
edges, ``2 r + 1`` square for contacts), so no pixel is visited from Python. NaN and 0
both mean no reading.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import GraspParams
from gripsight.errors import InputError

__all__ = [
    "Box",
    "DepthEdges",
    "valid_depth",
    "depth_edges",
    "contact_points",
    "find_depth_edges",
    "find_contact_points",
]

BoolImage = NDArray[np.bool_]
FloatImage = NDArray[np.float32]
#: ``(x, y, width, height)`` in pixels.
Box = tuple[int, int, int, int]

_DEFAULT = GraspParams()
_NEIGHBOURS = np.ones((3, 3), dtype=np.uint8)


def _as_depth(depth: object) -> FloatImage:
    if not isinstance(depth, np.ndarray) or depth.ndim != 2:
        got = getattr(depth, "shape", type(depth).__name__)
        raise InputError(f"depth: expected an (H, W) array in metres, got {got}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise InputError(f"depth: expected a float array in metres, got {depth.dtype}")
    return np.asarray(depth, dtype=np.float32)


def valid_depth(depth: NDArray[np.floating]) -> BoolImage:
    """Pixels with a reading: finite and above 0.

    Parameters
    ----------
    depth : ndarray, shape (H, W), float
        Metres; NaN or 0 where there is no reading.

    Returns
    -------
    ndarray, shape (H, W), bool

    Examples
    --------
    >>> valid_depth(np.array([[0.5, np.nan, 0.0]], np.float32)).tolist()
    [[True, False, False]]
    """
    d = _as_depth(depth)
    out: BoolImage = (d > 0) & (d < np.inf)
    return out


@dataclass(frozen=True, eq=False, kw_only=True)
class DepthEdges:
    """The depth edges of one frame, with what the contact test reuses.

    Parameters
    ----------
    valid : ndarray, shape (H, W), bool
        Pixels with a reading.
    edges : ndarray, shape (H, W), bool
        Depth edges, missing-depth borders included.
    nearest_fill : ndarray, shape (H, W), float32
        Depth in metres, +inf where there is no reading (for minimum filters).
    farthest_fill : ndarray, shape (H, W), float32
        Depth in metres, -inf where there is no reading (for maximum filters).
    """

    valid: BoolImage
    edges: BoolImage
    nearest_fill: FloatImage
    farthest_fill: FloatImage


def _jumps(low: FloatImage, high: FloatImage, radius_px: int) -> tuple[FloatImage, FloatImage]:
    """Largest jump to a farther and to a nearer pixel within the window; -inf where the
    pixel has no depth."""
    size = 2 * radius_px + 1
    kernel = _NEIGHBOURS if radius_px == 1 else np.ones((size, size), dtype=np.uint8)
    farthest = np.asarray(cv2.dilate(high, kernel), dtype=np.float32)
    nearest = np.asarray(cv2.erode(low, kernel), dtype=np.float32)
    return farthest - low, high - nearest


def depth_edges(
    depth: NDArray[np.floating], *, depth_threshold_m: float = _DEFAULT.depth_threshold_m
) -> DepthEdges:
    """Depth edges: a jump above ``depth_threshold_m`` to an 8-neighbour, or a missing border.

    Parameters
    ----------
    depth : ndarray, shape (H, W), float
        Metres; NaN or 0 where there is no reading.
    depth_threshold_m : float
        S2 §3: 0.01 m.

    Returns
    -------
    DepthEdges

    References
    ----------
    S2 §3 and Fig. 7. S2 Algorithm 1 writes the test as ``distance <= Depth_threshold``
    for an edge; the text ("a leap ... limited to 0.01 depth units") and Fig. 7 show
    edges where the jump is larger, which is what is computed here. A pixel without
    depth is an edge when a neighbour has depth (Algorithm 1's "neighbourhood
    classification"), and so is a pixel with depth next to one without.
    """
    if not depth_threshold_m > 0:
        raise InputError(f"depth_threshold_m: expected > 0, got {depth_threshold_m}")
    d = _as_depth(depth)
    valid = valid_depth(d)
    valid_u8 = valid.view(np.uint8)
    low = np.full(d.shape, np.inf, dtype=np.float32)
    high = np.full(d.shape, -np.inf, dtype=np.float32)
    cv2.copyTo(d, valid_u8, low)
    cv2.copyTo(d, valid_u8, high)
    up, down = _jumps(low, high, 1)
    t = np.float32(depth_threshold_m)
    # A 3 x 3 window holding both valid and missing pixels: a border of missing depth.
    border = cv2.dilate(valid_u8, _NEIGHBOURS) != cv2.erode(valid_u8, _NEIGHBOURS)
    edges: BoolImage = (up > t) | (down > t) | border
    return DepthEdges(valid=valid, edges=edges, nearest_fill=low, farthest_fill=high)


def contact_points(
    cues: DepthEdges,
    *,
    depth_threshold_m: float = _DEFAULT.depth_threshold_m,
    contact_threshold_m: float = _DEFAULT.contact_threshold_m,
    contact_radius_px: int = _DEFAULT.contact_radius_px,
    box: Box | None = None,
) -> BoolImage:
    """Raw contact points: two surfaces apart by more than the depth threshold and less
    than the contact threshold, within ``contact_radius_px`` of each other.

    The test runs on the farthest and the nearest valid depth in the ``(2 r + 1)``
    square window, so a pixel whose window also holds a third, much farther surface (a
    corner where an object, the gripper and the far background meet) can be missed.

    Parameters
    ----------
    cues : DepthEdges
        From :func:`depth_edges`.
    depth_threshold_m : float
        S2 §3: 0.01 m.
    contact_threshold_m : float
        S2 §3: 0.05 m.
    contact_radius_px : int
        1 = the 8 neighbours.
    box : (x, y, width, height) or None
        Compute only inside this box (False outside); the whole image when None.

    Returns
    -------
    ndarray, shape (H, W), bool
        Only pixels with a reading can be contact points.

    References
    ----------
    S2 §3 ("all the contact points between two objects separated by less than 5 cm")
    and Fig. 6. S2 Algorithm 1 writes the test as ``Depth_pixel <= Contact_threshold``;
    read with the text, the 5 cm bound is on the distance between the two objects, not
    on the depth itself.
    """
    r = contact_radius_px
    if r < 1:
        raise InputError(f"contact_radius_px: expected >= 1, got {r}")
    height, width = cues.valid.shape
    x, y, w, h = box if box is not None else (0, 0, width, height)
    # The window of a pixel in the box reaches r beyond it.
    x0, y0 = max(x - r, 0), max(y - r, 0)
    x1, y1 = min(x + w + r, width), min(y + h + r, height)
    up, down = _jumps(cues.nearest_fill[y0:y1, x0:x1], cues.farthest_fill[y0:y1, x0:x1], r)
    t, c = np.float32(depth_threshold_m), np.float32(contact_threshold_m)
    inner = ((up > t) & (up < c)) | ((down > t) & (down < c))
    out = np.zeros((height, width), dtype=bool)
    ix0, iy0 = max(x, 0), max(y, 0)
    ix1, iy1 = min(x + w, width), min(y + h, height)
    out[iy0:iy1, ix0:ix1] = inner[iy0 - y0 : iy1 - y0, ix0 - x0 : ix1 - x0]
    return out


def find_depth_edges(
    depth: NDArray[np.floating], *, depth_threshold_m: float = _DEFAULT.depth_threshold_m
) -> BoolImage:
    """The depth-edge image alone (see :func:`depth_edges`).

    Parameters
    ----------
    depth : ndarray, shape (H, W), float
        Metres; NaN or 0 where there is no reading.
    depth_threshold_m : float
        S2 §3: 0.01 m.

    Returns
    -------
    ndarray, shape (H, W), bool

    Examples
    --------
    >>> d = np.ones((4, 6), np.float32); d[:, 3:] = 1.05
    >>> find_depth_edges(d).astype(int)[0].tolist()
    [0, 0, 1, 1, 0, 0]
    """
    return depth_edges(depth, depth_threshold_m=depth_threshold_m).edges


def find_contact_points(
    depth: NDArray[np.floating],
    *,
    depth_threshold_m: float = _DEFAULT.depth_threshold_m,
    contact_threshold_m: float = _DEFAULT.contact_threshold_m,
    contact_radius_px: int = _DEFAULT.contact_radius_px,
) -> BoolImage:
    """The raw contact points of a whole depth image (see :func:`contact_points`).

    Parameters
    ----------
    depth : ndarray, shape (H, W), float
        Metres; NaN or 0 where there is no reading.
    depth_threshold_m, contact_threshold_m : float
        S2 §3: 0.01 m and 0.05 m.
    contact_radius_px : int

    Returns
    -------
    ndarray, shape (H, W), bool

    Examples
    --------
    >>> d = np.ones((3, 6), np.float32); d[:, 3:] = 1.03   # touching: 3 cm apart
    >>> find_contact_points(d, contact_radius_px=1).astype(int)[0].tolist()
    [0, 0, 1, 1, 0, 0]
    >>> d[:, 3:] = 1.20                                     # 20 cm apart: no contact
    >>> bool(find_contact_points(d).any())
    False
    """
    cues = depth_edges(depth, depth_threshold_m=depth_threshold_m)
    return contact_points(
        cues,
        depth_threshold_m=depth_threshold_m,
        contact_threshold_m=contact_threshold_m,
        contact_radius_px=contact_radius_px,
    )
