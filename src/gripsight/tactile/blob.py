"""Marker tracking with OpenCV's SimpleBlobDetector, matched to the reference frame.

S1 §2.4.2 detects the pins as blobs (the Laplacian-of-Gaussian idea of §1.5.2.2, OpenCV's
``SimpleBlobDetector``) and takes the median of their x displacements as the signal.
Markers may be bright pins on a dark skin (TacTip, S1's pillow) or dark dots on a bright
one (GelSight); the polarity is found on the reference frame unless set. Every frame is
matched to the reference on its own merits: a robust global shift is found first (the
median offset from each reference marker to its nearest blob, iterated from no shift and
from the previous frame's shift, keeping the one that matches more markers), then the
markers are paired by a global assignment (``scipy.optimize.linear_sum_assignment``) of
the shifted reference markers to the blobs, gated at half the markers' pitch (the median
nearest-neighbour distance of the reference markers), and once more after a similarity
transform fitted to those pairs, so that rotation and dilation do not push the rim's
markers past the gate. No marker can be paired with its neighbour's blob.

References
----------
S1 §1.5.2.2 (Eq. 3) and §2.4.2; H. W. Kuhn, "The Hungarian method for the assignment
problem", 1955.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from gripsight.config import BlobParams
from gripsight.errors import InputError

__all__ = [
    "MarkerMatches",
    "marker_polarity",
    "marker_spacing",
    "detect_markers",
    "match_markers",
    "global_shift",
    "assign_markers",
    "BlobTracker",
]

GreyImage = NDArray[np.uint8]
BoolImage = NDArray[np.bool_]
Points = NDArray[np.float32]


def marker_polarity(image: GreyImage, mask: BoolImage | None = None) -> Literal["dark", "bright"]:
    """Whether the markers are darker or brighter than the skin around them.

    The skin covers most of the image, so its level is the median; markers are the
    tail on the other side. When the median lies above the middle of the 2nd-98th
    percentile range, the markers are dark.
    """
    values = image[mask] if mask is not None else image.reshape(-1)
    if values.size == 0:
        return "dark"
    low, median, high = np.percentile(values, [2.0, 50.0, 98.0])
    return "dark" if median >= (low + high) / 2.0 else "bright"


def _detector(params: BlobParams, polarity: Literal["dark", "bright"]) -> Any:
    p = cv2.SimpleBlobDetector_Params()  # type: ignore[attr-defined]
    p.minThreshold = params.min_threshold
    p.maxThreshold = params.max_threshold
    p.thresholdStep = params.threshold_step
    p.filterByColor = True
    p.blobColor = 0 if polarity == "dark" else 255
    p.filterByArea = True
    p.minArea = params.min_area_px
    p.maxArea = params.max_area_px
    p.filterByCircularity = params.min_circularity > 0
    p.minCircularity = params.min_circularity
    p.filterByConvexity = False
    p.filterByInertia = False
    return cv2.SimpleBlobDetector_create(p)  # type: ignore[attr-defined]


def detect_markers(
    image: GreyImage,
    *,
    polarity: Literal["dark", "bright"],
    mask: BoolImage | None = None,
    params: BlobParams = BlobParams(),
) -> Points:
    """Blob centres of the markers in a grey image.

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8
    polarity : {"dark", "bright"}
        The markers' polarity (see :func:`marker_polarity`).
    mask : ndarray, shape (H, W), bool, optional
        Only blobs whose centre lies inside it; outside it the image is filled with the
        skin's level so that the region's border makes no blob.
    params : BlobParams

    Returns
    -------
    ndarray, shape (N, 2), float32
        x and y of each blob, pixels.
    """
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 2:
        raise InputError(
            f"image: expected a grey (H, W) uint8 image, got {getattr(image, 'shape', image)}"
        )
    work = image
    if mask is not None:
        if mask.shape != image.shape:
            raise InputError(f"mask: expected shape {image.shape} like the image, got {mask.shape}")
        inside = image[mask]
        fill = np.uint8(np.median(inside)) if inside.size else np.uint8(0)
        work = np.where(mask, image, fill).astype(np.uint8)
    keypoints = _detector(params, polarity).detect(work)
    if not keypoints:
        return np.zeros((0, 2), dtype=np.float32)
    xy = np.array([k.pt for k in keypoints], dtype=np.float32)
    if mask is not None:
        height, width = mask.shape
        cols = np.clip(np.round(xy[:, 0]).astype(int), 0, width - 1)
        rows = np.clip(np.round(xy[:, 1]).astype(int), 0, height - 1)
        xy = xy[mask[rows, cols]]
    return xy


#: The automatic matching gate as a fraction of the marker spacing: half of it, so that
#: no marker reaches its neighbour's blob (*gripsight*).
_AUTO_MATCH_FRACTION = 0.5
#: The radius when the reference has too few markers to measure their spacing.
_FALLBACK_MATCH_PX = 6.0


def marker_spacing(points_xy: Points) -> float:
    """The median distance from each marker to its nearest neighbour, pixels.

    ``_FALLBACK_MATCH_PX / 0.5`` when there are fewer than two markers.
    """
    if len(points_xy) < 2:
        return _FALLBACK_MATCH_PX / _AUTO_MATCH_FRACTION
    distances, _ = cKDTree(points_xy).query(points_xy, k=2)
    return float(np.median(distances[:, 1]))


def match_markers(
    expected_xy: Points, detected_xy: Points, *, max_match_px: float
) -> NDArray[np.int64]:
    """For each expected marker, the index of its blob, or -1.

    Pairs are taken nearest first, each blob and each marker at most once, and only
    within ``max_match_px``.
    """
    matches = np.full(len(expected_xy), -1, dtype=np.int64)
    if len(expected_xy) == 0 or len(detected_xy) == 0:
        return matches
    tree = cKDTree(detected_xy)
    k = min(3, len(detected_xy))
    distances, indices = tree.query(expected_xy, k=k, distance_upper_bound=max_match_px)
    distances = distances.reshape(len(expected_xy), k)
    indices = indices.reshape(len(expected_xy), k)
    rows, cols = np.nonzero(np.isfinite(distances))
    order = np.argsort(distances[rows, cols], kind="stable")
    used = np.zeros(len(detected_xy), dtype=bool)
    for r, c in zip(rows[order], cols[order], strict=True):
        blob = indices[r, c]
        if matches[r] < 0 and not used[blob]:
            matches[r] = blob
            used[blob] = True
    return matches


def global_shift(
    reference_xy: Points,
    detected_xy: Points,
    *,
    start_px: NDArray[np.float64],
    gate_px: float,
    iterations: int = 4,
) -> tuple[NDArray[np.float64], int]:
    """The markers' common shift: the median offset to the nearest blob, iterated.

    Starting from ``start_px``, each reference marker moved by the shift is paired with
    its nearest blob within ``gate_px`` and the shift becomes the median offset of those
    pairs. Returns the shift and how many markers it pairs.
    """
    shift = np.asarray(start_px, dtype=np.float64).copy()
    if len(reference_xy) == 0 or len(detected_xy) == 0:
        return shift, 0
    tree = cKDTree(detected_xy)
    count = 0
    for _ in range(iterations):
        distances, index = tree.query(reference_xy + shift, k=1, distance_upper_bound=gate_px)
        near = np.isfinite(distances)
        count = int(near.sum())
        if count == 0:
            break
        shift = np.median(detected_xy[index[near]] - reference_xy[near], axis=0).astype(np.float64)
    return shift, count


def assign_markers(
    expected_xy: Points, detected_xy: Points, *, max_match_px: float
) -> NDArray[np.int64]:
    """For each expected marker, the index of its blob, or -1: a global assignment.

    The pairing that minimises the summed distances
    (``scipy.optimize.linear_sum_assignment``), each blob and marker used at most once,
    and no pair farther apart than ``max_match_px``.
    """
    matches = np.full(len(expected_xy), -1, dtype=np.int64)
    if len(expected_xy) == 0 or len(detected_xy) == 0:
        return matches
    tree = cKDTree(detected_xy)
    pairs = tree.sparse_distance_matrix(
        cKDTree(expected_xy), max_distance=max_match_px, output_type="coo_matrix"
    )
    if pairs.nnz == 0:
        return matches
    # Dense only over the markers and blobs that have a partner within the gate.
    rows_used, row_index = np.unique(pairs.col, return_inverse=True)
    cols_used, col_index = np.unique(pairs.row, return_inverse=True)
    big = 1e6
    cost = np.full((len(rows_used), len(cols_used)), big)
    cost[row_index, col_index] = pairs.data
    r, c = linear_sum_assignment(cost)
    keep = cost[r, c] <= max_match_px
    matches[rows_used[r[keep]]] = cols_used[c[keep]]
    return matches


def _fit_similarity(source: Points, target: Points) -> NDArray[np.float64] | None:
    if len(source) < 3:
        return None
    matrix, _ = cv2.estimateAffinePartial2D(
        source.astype(np.float32), target.astype(np.float32), method=cv2.LMEDS
    )
    return None if matrix is None else np.asarray(matrix, dtype=np.float64)


@dataclass(frozen=True, eq=False, kw_only=True)
class MarkerMatches:
    """The reference markers found in the current frame.

    Parameters
    ----------
    ids : ndarray, shape (N,), int64
        Index of each found marker among the reference frame's markers.
    reference_xy, current_xy : ndarray, shape (N, 2), float32
        The marker in the reference frame and in the current frame, pixels.
    markers : int
        Markers found in the reference frame.
    """

    ids: NDArray[np.int64]
    reference_xy: Points
    current_xy: Points
    markers: int

    @property
    def displacement_px(self) -> Points:
        """``current_xy - reference_xy``, shape (N, 2)."""
        return np.asarray(self.current_xy - self.reference_xy, dtype=np.float32)

    def __len__(self) -> int:
        return int(self.ids.shape[0])


class BlobTracker:
    """The reference frame's markers followed as blobs through a stream of frames.

    Parameters
    ----------
    params : BlobParams
    mask : ndarray, shape (H, W), bool, optional
        The marker region.
    """

    def __init__(self, params: BlobParams = BlobParams(), *, mask: BoolImage | None = None) -> None:
        self.params = params
        self.mask = mask
        self.reset()

    def reset(self) -> None:
        """Forget the reference."""
        self.polarity: Literal["dark", "bright"] | None = None
        self.match_radius_px = self.params.max_match_px
        self.shift_gate_px = self.params.max_match_px
        self._ref_xy = np.zeros((0, 2), dtype=np.float32)
        self._last_xy = np.zeros((0, 2), dtype=np.float32)
        self._step = np.zeros(2, dtype=np.float32)
        self._steps: list[float] = []

    @property
    def has_reference(self) -> bool:
        """True once :meth:`set_reference` was called."""
        return self.polarity is not None

    def set_reference(self, reference: GreyImage) -> MarkerMatches:
        """Find the markers of the reference frame."""
        polarity = self.params.marker
        if polarity == "auto":
            polarity = marker_polarity(reference, self.mask)
        self.polarity = polarity
        self._ref_xy = detect_markers(
            reference, polarity=polarity, mask=self.mask, params=self.params
        )
        self._last_xy = self._ref_xy.copy()
        self._step = np.zeros(2, dtype=np.float32)
        self._steps = []
        spacing = marker_spacing(self._ref_xy)
        self.match_radius_px = self.params.max_match_px or _AUTO_MATCH_FRACTION * spacing
        self.shift_gate_px = _AUTO_MATCH_FRACTION * spacing
        ids = np.arange(len(self._ref_xy), dtype=np.int64)
        return MarkerMatches(
            ids=ids,
            reference_xy=self._ref_xy.copy(),
            current_xy=self._ref_xy.copy(),
            markers=len(self._ref_xy),
        )

    def update(self, image: GreyImage) -> MarkerMatches:
        """Find the reference markers in ``image``."""
        if self.polarity is None:
            raise InputError("BlobTracker.update: call set_reference first")
        detected = detect_markers(image, polarity=self.polarity, mask=self.mask, params=self.params)
        gate = self.match_radius_px
        reference = self._ref_xy
        # A robust global shift, from no shift and from the previous frame's.
        shift, count = global_shift(
            reference, detected, start_px=np.zeros(2), gate_px=self.shift_gate_px
        )
        if np.linalg.norm(self._step) > 0.5:
            other, other_count = global_shift(
                reference,
                detected,
                start_px=self._step.astype(np.float64),
                gate_px=self.shift_gate_px,
            )
            # A pin apart, the images cannot tell; a continuous stream can (as in LK).
            apart = np.linalg.norm(other - shift) > 0.25 * self.shift_gate_px * 2
            continuous = bool(self._steps) and max(self._steps) <= 0.25 * 2 * self.shift_gate_px
            if other_count > count or (apart and continuous and other_count >= 0.9 * count):
                shift, count = other, other_count
        matches = assign_markers(
            (reference + shift).astype(np.float32), detected, max_match_px=gate
        )
        found = matches >= 0
        # Once more after a similarity fitted to the pairs (rotation, dilation).
        fit = _fit_similarity(reference[found], detected[matches[found]])
        if fit is not None:
            expected = reference @ fit[:, :2].T + fit[:, 2]
            again = assign_markers(expected.astype(np.float32), detected, max_match_px=gate)
            if (again >= 0).sum() >= found.sum():
                matches, found = again, again >= 0
        ids = np.nonzero(found)[0].astype(np.int64)
        current = detected[matches[found]]
        if len(ids):
            step = np.median(current - reference[ids], axis=0).astype(np.float32)
            self._steps = [*self._steps, float(np.linalg.norm(step - self._step))][-3:]
            self._step = step
        else:
            self._steps = []
        self._last_xy[ids] = current
        return MarkerMatches(
            ids=ids,
            reference_xy=reference[ids].copy(),
            current_xy=current.copy(),
            markers=len(reference),
        )
