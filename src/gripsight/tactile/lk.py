"""Lucas-Kanade tracking of Shi-Tomasi corners against a reference frame.

S1 §2.4.1 tracks the pins' corners from the *reference* frame (the first frame of the
video) to every frame, so each point's flow is its displacement, not its velocity, and
averages the x components into one signal. gripsight adds three things S1 does not
need on a still pillow but a gripper does (each can be turned off in
:class:`~gripsight.config.LKParams`): each search starts where the point was in the
previous frame, a forward-backward check drops points that were lost, and when too few
points remain new corners are found in the current frame and tracked back to the
reference.

References
----------
S1 §1.5.2.1 (Eq. 1-2) and §2.4.1; J. Shi and C. Tomasi, "Good features to track", 1994;
J.-Y. Bouguet, "Pyramidal implementation of the Lucas Kanade feature tracker", 2000.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import LKParams
from gripsight.errors import InputError

__all__ = ["PointTracks", "detect_corners", "track_points", "LKTracker"]

GreyImage = NDArray[np.uint8]
BoolImage = NDArray[np.bool_]
Points = NDArray[np.float32]


@dataclass(frozen=True, eq=False)
class PointTracks:
    """Points followed from the reference frame to the current one.

    Parameters
    ----------
    ids : ndarray, shape (N,), int64
        A number per point, kept for the point's life; re-detected points get new ones.
    reference_xy : ndarray, shape (N, 2), float32
        Where each point is in the reference frame, pixels (x right, y down).
    current_xy : ndarray, shape (N, 2), float32
        Where it is in the current frame.
    lost : int
        Points dropped on this frame (lost, or out of the region).
    added : int
        Points added on this frame by re-detection.
    """

    ids: NDArray[np.int64]
    reference_xy: Points
    current_xy: Points
    lost: int = 0
    added: int = 0

    @property
    def displacement_px(self) -> Points:
        """``current_xy - reference_xy``, shape (N, 2)."""
        return np.asarray(self.current_xy - self.reference_xy, dtype=np.float32)

    def __len__(self) -> int:
        return int(self.ids.shape[0])


def _check_grey(name: str, image: GreyImage) -> None:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 2:
        got = getattr(image, "shape", type(image).__name__)
        raise InputError(f"{name}: expected a grey (H, W) uint8 image, got {got}")


def detect_corners(
    image: GreyImage,
    *,
    mask: BoolImage | None = None,
    params: LKParams = LKParams(),
    exclude_xy: Points | None = None,
) -> Points:
    """Shi-Tomasi corners of a grey image.

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8
    mask : ndarray, shape (H, W), bool, optional
        Only corners inside it.
    params : LKParams
        ``max_corners``, ``quality_level``, ``min_distance_px``, ``block_size_px``.
    exclude_xy : ndarray, shape (M, 2), optional
        Points already tracked: no new corner within ``min_distance_px`` of them.

    Returns
    -------
    ndarray, shape (N, 2), float32
        Corner positions, x and y in pixels, strongest first.
    """
    _check_grey("image", image)
    cv_mask = None
    if mask is not None or exclude_xy is not None:
        keep = (
            np.ones(image.shape, dtype=np.uint8) * 255
            if mask is None
            else mask.astype(np.uint8) * 255
        )
        if exclude_xy is not None and len(exclude_xy):
            radius = max(1, int(round(params.min_distance_px)))
            for x, y in np.round(exclude_xy).astype(int):
                cv2.circle(keep, (int(x), int(y)), radius, 0, thickness=-1)
        cv_mask = keep
    corners = cv2.goodFeaturesToTrack(
        image,
        maxCorners=params.max_corners,
        qualityLevel=params.quality_level,
        minDistance=params.min_distance_px,
        mask=cv_mask,
        blockSize=params.block_size_px,
    )
    if corners is None:
        return np.zeros((0, 2), dtype=np.float32)
    return np.asarray(corners.reshape(-1, 2), dtype=np.float32)


def _lk(
    image_from: GreyImage,
    image_to: GreyImage,
    points: Points,
    guess: Points,
    params: LKParams,
) -> tuple[Points, NDArray[np.bool_]]:
    size = (params.win_size_px, params.win_size_px)
    criteria = (
        cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT,
        params.max_iterations,
        params.epsilon,
    )
    moved, status, _ = cv2.calcOpticalFlowPyrLK(
        image_from,
        image_to,
        points.reshape(-1, 1, 2),
        guess.reshape(-1, 1, 2).copy(),
        winSize=size,
        maxLevel=params.max_level,
        criteria=criteria,
        flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
    )
    return moved.reshape(-1, 2).astype(np.float32), status.reshape(-1).astype(bool)


def track_points(
    reference: GreyImage,
    image: GreyImage,
    reference_xy: Points,
    *,
    guess_xy: Points | None = None,
    params: LKParams = LKParams(),
) -> tuple[Points, NDArray[np.bool_]]:
    """Follow points from the reference image into another image (pyramidal LK).

    Parameters
    ----------
    reference, image : ndarray, shape (H, W), uint8
        The reference frame and the current frame, same shape.
    reference_xy : ndarray, shape (N, 2), float32
        Points in the reference frame.
    guess_xy : ndarray, shape (N, 2), optional
        Where to start the search in ``image`` (default: the reference positions).
    params : LKParams
        Window, pyramid, stopping criteria and the forward-backward tolerance.

    Returns
    -------
    current_xy : ndarray, shape (N, 2), float32
        The points in ``image``.
    found : ndarray, shape (N,), bool
        False for points LK lost, that left the image, or (with
        ``params.fb_max_error_px > 0``) that do not track back to within that distance
        of where they started.
    """
    _check_grey("reference", reference)
    _check_grey("image", image)
    if reference.shape != image.shape:
        raise InputError(
            f"image: expected shape {reference.shape} like the reference, got {image.shape}"
        )
    points = np.ascontiguousarray(reference_xy, dtype=np.float32).reshape(-1, 2)
    if len(points) == 0:
        return points.copy(), np.zeros(0, dtype=bool)
    guess = points if guess_xy is None else np.ascontiguousarray(guess_xy, dtype=np.float32)
    if guess.shape != points.shape:
        raise InputError(f"guess_xy: expected shape {points.shape}, got {guess.shape}")
    current, found = _lk(reference, image, points, guess, params)
    height, width = image.shape
    inside = (
        (current[:, 0] >= 0)
        & (current[:, 0] <= width - 1)
        & (current[:, 1] >= 0)
        & (current[:, 1] <= height - 1)
    )
    found &= inside
    if params.fb_max_error_px > 0 and found.any():
        back, back_found = _lk(image, reference, current, points, params)
        error = np.linalg.norm(back - points, axis=1)
        found &= back_found & (error <= params.fb_max_error_px)
    return current, found


class LKTracker:
    """Corners of the reference frame followed through a stream of frames.

    Parameters
    ----------
    params : LKParams
    mask : ndarray, shape (H, W), bool, optional
        The marker region (S1 §2.3's crop): corners are found there, and points that
        leave it are dropped.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> image = (rng.random((64, 64)) * 255).astype(np.uint8)
    >>> tracker = LKTracker()
    >>> _ = tracker.set_reference(image)
    >>> tracks = tracker.update(np.roll(image, 2, axis=1))
    >>> bool(abs(float(np.median(tracks.displacement_px[:, 0])) - 2.0) < 0.1)
    True
    """

    def __init__(self, params: LKParams = LKParams(), *, mask: BoolImage | None = None) -> None:
        self.params = params
        self.mask = mask
        self.reset()

    def reset(self) -> None:
        """Forget the reference and every point."""
        self._reference: GreyImage | None = None
        self._ids = np.zeros(0, dtype=np.int64)
        self._ref_xy = np.zeros((0, 2), dtype=np.float32)
        self._cur_xy = np.zeros((0, 2), dtype=np.float32)
        self._next_id = 0
        self.initial_points = 0

    @property
    def has_reference(self) -> bool:
        """True once :meth:`set_reference` was called."""
        return self._reference is not None

    def set_reference(self, reference: GreyImage) -> PointTracks:
        """Take ``reference`` as the frame displacements are measured from."""
        _check_grey("reference", reference)
        if self.mask is not None and self.mask.shape != reference.shape:
            raise InputError(
                f"mask: expected shape {reference.shape} like the frames, got {self.mask.shape}"
            )
        self._reference = reference.copy()
        corners = detect_corners(reference, mask=self.mask, params=self.params)
        self._ids = np.arange(len(corners), dtype=np.int64)
        self._next_id = len(corners)
        self._ref_xy = corners
        self._cur_xy = corners.copy()
        self.initial_points = len(corners)
        return self.tracks()

    def tracks(self, lost: int = 0, added: int = 0) -> PointTracks:
        """The points as they stand."""
        return PointTracks(self._ids.copy(), self._ref_xy.copy(), self._cur_xy.copy(), lost, added)

    def _in_region(self, xy: Points) -> NDArray[np.bool_]:
        if self.mask is None:
            return np.ones(len(xy), dtype=bool)
        height, width = self.mask.shape
        cols = np.clip(np.round(xy[:, 0]).astype(int), 0, width - 1)
        rows = np.clip(np.round(xy[:, 1]).astype(int), 0, height - 1)
        return np.asarray(self.mask[rows, cols])

    def update(self, image: GreyImage) -> PointTracks:
        """Follow the points into ``image`` and return them."""
        if self._reference is None:
            raise InputError("LKTracker.update: call set_reference first")
        params = self.params
        guess = self._cur_xy if params.from_previous else self._ref_xy
        current, found = track_points(
            self._reference, image, self._ref_xy, guess_xy=guess, params=params
        )
        found &= self._in_region(current)
        lost = int((~found).sum())
        self._ids, self._ref_xy, self._cur_xy = (
            self._ids[found],
            self._ref_xy[found],
            current[found],
        )
        added = 0
        if (
            params.redetect_fraction > 0
            and len(self._ids) < params.redetect_fraction * self.initial_points
        ):
            added = self._redetect(image)
        return self.tracks(lost, added)

    def _redetect(self, image: GreyImage) -> int:
        assert self._reference is not None
        params = self.params
        new = detect_corners(image, mask=self.mask, params=params, exclude_xy=self._cur_xy)
        if len(new) == 0:
            return 0
        shift = (
            np.median(self._cur_xy - self._ref_xy, axis=0).astype(np.float32)
            if len(self._ids)
            else np.zeros(2, dtype=np.float32)
        )
        # Track the new corners back to the reference, then check them forward again.
        ref_xy, back_found = track_points(
            image, self._reference, new, guess_xy=new - shift, params=params
        )
        forward, forward_found = track_points(
            self._reference, image, ref_xy, guess_xy=new, params=params
        )
        ok = (
            back_found
            & forward_found
            & (np.linalg.norm(forward - new, axis=1) <= max(params.fb_max_error_px, 0.5))
        )
        ok &= self._in_region(ref_xy)
        count = int(ok.sum())
        ids = np.arange(self._next_id, self._next_id + count, dtype=np.int64)
        self._next_id += count
        self._ids = np.concatenate([self._ids, ids])
        self._ref_xy = np.concatenate([self._ref_xy, ref_xy[ok]])
        self._cur_xy = np.concatenate([self._cur_xy, new[ok]])
        return count
