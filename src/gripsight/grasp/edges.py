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
    "any_depth",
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
_ONE = np.ones(1, dtype=np.uint8)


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


def any_depth(depth: NDArray[np.floating]) -> bool:
    """Whether any pixel has a reading (finite and above 0).

    Examples
    --------
    >>> any_depth(np.array([[np.nan, 0.0]], np.float32)), any_depth(np.ones((2, 2), np.float32))
    (False, True)
    """
    return bool(cv2.countNonZero(_valid_u8(_as_depth(depth))))


@dataclass(frozen=True, eq=False, kw_only=True)
class DepthEdges:
    """The depth edges of one frame, with what the contact test reuses.

    Parameters
    ----------
    valid : ndarray, shape (H, W), bool
        Pixels with a reading.
    edges : ndarray, shape (H, W), bool
        Depth edges, missing-depth borders included.
    depth : ndarray, shape (H, W), float32
        The depth in metres the edges were found on.
    """

    valid: BoolImage
    edges: BoolImage
    depth: FloatImage


#: The largest finite float32 and the smallest positive one: ``cv2.inRange`` between
#: them is "finite and above 0" (NaN is in no range).
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_FLOAT32_TINY = float(np.finfo(np.float32).smallest_subnormal)


def _valid_u8(depth: FloatImage) -> NDArray[np.uint8]:
    """255 where ``depth`` is finite and above 0, else 0."""
    return np.asarray(cv2.inRange(depth, _FLOAT32_TINY, _FLOAT32_MAX), dtype=np.uint8)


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

    Notes
    -----
    A pixel whose 3 x 3 window holds a pixel without depth is an edge in any case (a
    missing border), so the jump test is needed only where the whole window has depth,
    and there it can run on the depth as it is: no filled copies of the image.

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
    valid_u8 = _valid_u8(d)
    # A 3 x 3 window holding both valid and missing pixels: a border of missing depth.
    all_valid = cv2.erode(valid_u8, _NEIGHBOURS)
    border = cv2.compare(cv2.dilate(valid_u8, _NEIGHBOURS), all_valid, cv2.CMP_NE)
    t = float(depth_threshold_m)
    # Where the window is all valid: a neighbour farther than d + t or nearer than d - t.
    farther = cv2.compare(  # type: ignore[call-overload]
        cv2.subtract(cv2.dilate(d, _NEIGHBOURS), d), t, cv2.CMP_GT
    )
    nearer = cv2.compare(  # type: ignore[call-overload]
        cv2.subtract(d, cv2.erode(d, _NEIGHBOURS)), t, cv2.CMP_GT
    )
    jump = cv2.bitwise_and(cv2.bitwise_or(farther, nearer), all_valid)
    edges = _as_bool(np.asarray(cv2.bitwise_or(jump, border), dtype=np.uint8))
    return DepthEdges(valid=_as_bool(valid_u8), edges=edges, depth=d)


def _as_bool(mask_u8: NDArray[np.uint8]) -> BoolImage:
    """A 0 / 255 mask as bool."""
    return np.asarray(cv2.min(mask_u8, _ONE), dtype=np.uint8).view(np.bool_)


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
    d = cues.depth[y0:y1, x0:x1]
    valid_u8 = np.ascontiguousarray(cues.valid[y0:y1, x0:x1]).view(np.uint8)
    low = np.full(d.shape, np.inf, dtype=np.float32)
    high = np.full(d.shape, -np.inf, dtype=np.float32)
    cv2.copyTo(d, valid_u8, low)
    cv2.copyTo(d, valid_u8, high)
    up, down = _jumps(low, high, r)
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
