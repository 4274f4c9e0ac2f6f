"""Lucas-Kanade tracking of Shi-Tomasi corners against a reference frame.

S1 §2.4.1 tracks the pins' corners from the *reference* frame (the first frame of the
video) to every frame, so each point's flow is its displacement, not its velocity, and
averages the x components into one signal. A tactile stream is not always a smooth
video: datasets hold independent presses, videos skip frames, and on a regular pin array
a point that starts its search in the wrong place locks onto the neighbouring pin. So
every frame is measured against the reference on its own merits (each can be turned off
in :class:`~gripsight.config.LKParams`):

- every reference corner is searched for on every frame from its reference position
  (pyramidal LK, coarse to fine); a point lost on one frame is looked for again on the
  next;
- where the previous frame placed the points, a second search starts there; the two
  results are compared as whole fields: where they agree, each point keeps the one with
  the lower forward-backward error against the reference; where they differ by a pin,
  the previous frame's is taken only when the stream has shown itself continuous (the
  field's recent steps all under ``continuity_fraction`` of the pitch), else the one
  from the reference;
- a forward-backward check against the reference drops points that do not track back;
- the displacement field is smooth over a pin's neighbours: a point whose displacement
  differs from the median of its ``neighbours`` nearest (a KD-tree of the reference
  corners) by more than ``max_neighbour_fraction`` of the pitch is re-searched from the
  neighbours' displacement and dropped if it still disagrees. The pitch is measured on
  the reference (:func:`~gripsight.tactile.preprocess.estimate_pitch_px`).

References
----------
S1 §1.5.2.1 (Eq. 1-2) and §2.4.1; J. Shi and C. Tomasi, "Good features to track", 1994;
J.-Y. Bouguet, "Pyramidal implementation of the Lucas Kanade feature tracker", 2000;
Z. Kalal, K. Mikolajczyk and J. Matas, "Forward-backward error", ICPR 2010.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gripsight.config import LKParams
from gripsight.errors import InputError
from gripsight.tactile.preprocess import estimate_pitch_px

__all__ = [
    "PointTracks",
    "detect_corners",
    "track_points",
    "neighbour_median",
    "filter_field",
    "reference_pitch_px",
    "pyramid_levels",
    "fit_similarity",
    "LKTracker",
]

GreyImage = NDArray[np.uint8]
BoolImage = NDArray[np.bool_]
Points = NDArray[np.float32]


@dataclass(frozen=True, eq=False, kw_only=True)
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
        Reference points not measured on this frame (lost, out of the region, or
        disagreeing with their neighbours); they are looked for again on the next.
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


def _fb_track(
    reference: GreyImage,
    image: GreyImage,
    points: Points,
    guess: Points,
    params: LKParams,
) -> tuple[Points, NDArray[np.float64]]:
    """Pyramidal LK from ``points`` (searching from ``guess``) and its forward-backward error.

    The backward search starts as far from the result as the forward one started from
    the point (``current - (guess - points)``), so that it is no easier than the forward
    one. The error is inf where LK lost the point or it left the image.
    """
    current, found = _lk(reference, image, points, guess, params)
    height, width = image.shape
    found &= (
        (current[:, 0] >= 0)
        & (current[:, 0] <= width - 1)
        & (current[:, 1] >= 0)
        & (current[:, 1] <= height - 1)
    )
    error = np.full(len(points), np.inf)
    if not found.any():
        return current, error
    if params.fb_max_error_px <= 0:
        error[found] = 0.0
        return current, error
    back_guess = np.ascontiguousarray(current[found] - (guess[found] - points[found]))
    back, back_found = _lk(image, reference, current[found], back_guess, params)
    distance = np.linalg.norm(back - points[found], axis=1).astype(np.float64)
    error[found] = np.where(back_found, distance, np.inf)
    return current, error


def _accepted(error: NDArray[np.float64], params: LKParams) -> NDArray[np.bool_]:
    limit = params.fb_max_error_px if params.fb_max_error_px > 0 else np.inf
    return np.asarray(np.isfinite(error) & (error <= limit))


def neighbour_median(
    reference_xy: Points,
    displacement_px: Points,
    good: NDArray[np.bool_],
    *,
    neighbours: int,
) -> Points:
    """For every point, the median displacement of its nearest good neighbours.

    Parameters
    ----------
    reference_xy : ndarray, shape (N, 2)
        Where the points are in the reference frame (the neighbourhoods are found there).
    displacement_px : ndarray, shape (N, 2)
    good : ndarray, shape (N,), bool
        The points whose displacement counts.
    neighbours : int
        How many good neighbours, the point itself not counted.

    Returns
    -------
    ndarray, shape (N, 2), float32
        NaN where fewer than two good points exist.
    """
    out = np.full(reference_xy.shape, np.nan, dtype=np.float32)
    index = np.nonzero(good)[0]
    if len(index) < 3:
        return out
    k = min(neighbours + 1, len(index))
    _, nearest = cKDTree(reference_xy[index]).query(reference_xy, k=k)
    nearest = index[np.asarray(nearest).reshape(len(reference_xy), k)]
    values = displacement_px[nearest]  # (N, k, 2)
    own = nearest == np.arange(len(reference_xy))[:, None]
    values = np.where(own[..., None], np.nan, values)
    return np.asarray(np.nanmedian(values, axis=1), dtype=np.float32)


def filter_field(
    reference_xy: Points,
    displacement_px: Points,
    good: NDArray[np.bool_],
    *,
    pitch_px: float,
    max_fraction: float,
    neighbours: int,
) -> NDArray[np.bool_]:
    """``good`` less the points whose displacement disagrees with their neighbours'.

    A point is dropped when its displacement is more than ``max_fraction * pitch_px``
    from the median displacement of its ``neighbours`` nearest good points: on a pin
    array the field is smooth, and a point one pin off differs by a whole pitch.
    """
    if max_fraction <= 0 or good.sum() < 3:
        return good.copy()
    median = neighbour_median(reference_xy, displacement_px, good, neighbours=neighbours)
    off = np.linalg.norm(displacement_px - median, axis=1)
    return np.asarray(good & ~(off > max_fraction * pitch_px))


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
        ``params.fb_max_error_px > 0``) that, tracked back from where they were found
        (the search starting as far from it as the forward one did), do not land within
        that distance of where they started.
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
    current, error = _fb_track(reference, image, points, guess, params)
    return current, _accepted(error, params)


def fit_similarity(
    reference_xy: Points, current_xy: Points, *, threshold_px: float
) -> tuple[float, float, float, float] | None:
    """The similarity that best moves the reference points onto the current ones.

    ``cv2.estimateAffinePartial2D`` with RANSAC (inliers within ``threshold_px``):
    translation, rotation and uniform scale. The translation is given at the centroid
    of the reference points, so that it is the field's shift there and does not depend
    on where the image origin is.

    Returns
    -------
    (dx_px, dy_px, rotation_deg, scale) or None
        ``rotation_deg`` positive turning +x towards +y (clockwise as displayed);
        ``scale`` above 1 where the field spreads (a deeper press). None for fewer than
        three points or no fit.
    """
    if len(reference_xy) < 3:
        return None
    matrix, _ = cv2.estimateAffinePartial2D(
        np.ascontiguousarray(reference_xy, dtype=np.float32),
        np.ascontiguousarray(current_xy, dtype=np.float32),
        method=cv2.RANSAC,
        ransacReprojThreshold=threshold_px,
    )
    if matrix is None:
        return None
    centre = np.asarray(reference_xy, dtype=np.float64).mean(axis=0)
    moved = matrix[:, :2] @ centre + matrix[:, 2]
    dx, dy = moved - centre
    angle = math.degrees(math.atan2(matrix[1, 0], matrix[0, 0]))
    scale = math.hypot(matrix[0, 0], matrix[1, 0])
    return float(dx), float(dy), float(angle), float(scale)


def pyramid_levels(pitch_px: float, params: LKParams) -> int:
    """Pyramid levels for a marker array of ``pitch_px``: at most ``params.max_level``,
    and so few that the coarsest keeps the pitch at ``params.min_level_pitch_px`` or more.

    Examples
    --------
    >>> [pyramid_levels(p, LKParams()) for p in (6.0, 12.0, 24.0, 100.0)]
    [0, 1, 2, 2]
    """
    if params.min_level_pitch_px <= 0:
        return params.max_level
    ratio = pitch_px / params.min_level_pitch_px
    levels = int(math.floor(math.log2(ratio))) if ratio >= 1 else 0
    return max(0, min(params.max_level, levels))


def reference_pitch_px(
    reference: GreyImage, corners_xy: Points, mask: BoolImage | None = None
) -> float:
    """The marker pitch of a reference frame, pixels.

    The first ring of the image's autocorrelation
    (:func:`~gripsight.tactile.preprocess.estimate_pitch_px`); where there is none, the
    median distance between neighbouring corners.
    """
    pitch = estimate_pitch_px(reference, mask)
    if pitch is not None and pitch >= 2.0:
        return pitch
    if len(corners_xy) >= 2:
        distances, _ = cKDTree(corners_xy).query(corners_xy, k=2)
        return max(2.0, float(np.median(distances[:, 1])))
    return float(max(reference.shape))


@dataclass
class _Field:
    """One candidate answer for every reference point."""

    current: Points
    error: NDArray[np.float64]
    ok: NDArray[np.bool_]

    def median(self, reference_xy: Points) -> NDArray[np.float64] | None:
        if not self.ok.any():
            return None
        return np.asarray(
            np.median((self.current - reference_xy)[self.ok], axis=0), dtype=np.float64
        )


class LKTracker:
    """Corners of the reference frame measured on every frame of a stream.

    Parameters
    ----------
    params : LKParams
    mask : ndarray, shape (H, W), bool, optional
        The marker region (S1 §2.3's crop): corners are found there, and points found
        outside it are not counted.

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
        self._given = params
        self.params = params
        self.mask = mask
        self.reset()

    def reset(self) -> None:
        """Forget the reference and every point."""
        self.params = self._given
        self._reference: GreyImage | None = None
        self._ids = np.zeros(0, dtype=np.int64)
        self._ref_xy = np.zeros((0, 2), dtype=np.float32)
        self._prev_xy = np.zeros((0, 2), dtype=np.float32)
        self._prev_ok = np.zeros(0, dtype=bool)
        self._cur_ok = np.zeros(0, dtype=bool)
        self._prev_median: NDArray[np.float64] | None = None
        self._steps: list[float] = []
        self._next_id = 0
        self.initial_points = 0
        self.pitch_px = 0.0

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
        self.reset()
        self._reference = reference.copy()
        corners = detect_corners(reference, mask=self.mask, params=self.params)
        self._ids = np.arange(len(corners), dtype=np.int64)
        self._next_id = len(corners)
        self._ref_xy = corners
        self._prev_xy = corners.copy()
        self._prev_ok = np.ones(len(corners), dtype=bool)
        self._cur_ok = self._prev_ok.copy()
        self._prev_median = np.zeros(2, dtype=np.float64)
        self.initial_points = len(corners)
        lattice = self._given.pitch_px or estimate_pitch_px(reference, self.mask)
        self.pitch_px = self._given.pitch_px or reference_pitch_px(reference, corners, self.mask)
        # Fewer levels only on a marker array; other textures keep the whole pyramid.
        if lattice:
            levels = pyramid_levels(self.pitch_px, self._given)
            self.params = replace(self._given, max_level=levels)
        return self.tracks()

    def tracks(self, lost: int = 0, added: int = 0) -> PointTracks:
        """The points measured on the last frame."""
        ok = self._cur_ok
        return PointTracks(
            ids=self._ids[ok].copy(),
            reference_xy=self._ref_xy[ok].copy(),
            current_xy=self._prev_xy[ok].copy(),
            lost=lost,
            added=added,
        )

    def _in_region(self, xy: Points) -> NDArray[np.bool_]:
        if self.mask is None:
            return np.ones(len(xy), dtype=bool)
        height, width = self.mask.shape
        cols = np.clip(np.round(xy[:, 0]).astype(int), 0, width - 1)
        rows = np.clip(np.round(xy[:, 1]).astype(int), 0, height - 1)
        return np.asarray(self.mask[rows, cols])

    def _search(self, image: GreyImage, guess: Points) -> _Field:
        assert self._reference is not None
        current, error = _fb_track(self._reference, image, self._ref_xy, guess, self.params)
        ok = _accepted(error, self.params) & self._in_region(current)
        ok = self._smooth(current, ok)
        return _Field(current, error, ok)

    def _smooth(self, current: Points, ok: NDArray[np.bool_]) -> NDArray[np.bool_]:
        params = self.params
        return filter_field(
            self._ref_xy,
            current - self._ref_xy,
            ok,
            pitch_px=self.pitch_px,
            max_fraction=params.max_neighbour_fraction,
            neighbours=params.neighbours,
        )

    def _choose(self, image: GreyImage, from_reference: _Field) -> _Field:
        """The reference-seeded field, or the previous-seeded one where it is the better."""
        params = self.params
        if not params.from_previous or not self._prev_ok.any():
            return from_reference
        seeded = self._prev_ok & (np.linalg.norm(self._prev_xy - self._ref_xy, axis=1) > 0.5)
        if seeded.sum() < 3:
            return from_reference
        guess = np.where(seeded[:, None], self._prev_xy, self._ref_xy).astype(np.float32)
        from_previous = self._search(image, guess)
        a = from_reference.median(self._ref_xy)
        b = from_previous.median(self._ref_xy)
        if b is None:
            return from_reference
        if a is not None and np.linalg.norm(a - b) <= 0.25 * self.pitch_px:
            # The same answer: each point keeps its better-checked result.
            take_b = from_previous.ok & (
                ~from_reference.ok | (from_previous.error < from_reference.error)
            )
            current = np.where(take_b[:, None], from_previous.current, from_reference.current)
            error = np.where(take_b, from_previous.error, from_reference.error)
            ok = from_reference.ok | from_previous.ok
            return _Field(current.astype(np.float32), error, self._smooth(current, ok))
        # Different pins: the images alone cannot tell; a continuous stream can.
        continuous = (
            len(self._steps) >= 1
            and max(self._steps) <= params.continuity_fraction * self.pitch_px
            and self._prev_median is not None
        )
        if a is None or (
            continuous
            and self._prev_median is not None
            and np.linalg.norm(b - self._prev_median) < np.linalg.norm(a - self._prev_median)
            and from_previous.ok.sum() >= 0.5 * from_reference.ok.sum()
        ):
            return from_previous
        return from_reference

    def _reseed(self, image: GreyImage, field: _Field) -> _Field:
        """Search the points the field dropped again, from their neighbours' displacement."""
        params = self.params
        if params.max_neighbour_fraction <= 0 or field.ok.sum() < 3 or field.ok.all():
            return field
        displacement = field.current - self._ref_xy
        median = neighbour_median(
            self._ref_xy, displacement, field.ok, neighbours=params.neighbours
        )
        retry = ~field.ok & np.all(np.isfinite(median), axis=1)
        if not retry.any():
            return field
        assert self._reference is not None
        guess = (self._ref_xy[retry] + median[retry]).astype(np.float32)
        current, error = _fb_track(self._reference, image, self._ref_xy[retry], guess, params)
        agree = np.linalg.norm(current - guess, axis=1) <= (
            params.max_neighbour_fraction * self.pitch_px
        )
        ok = _accepted(error, params) & self._in_region(current) & agree
        out_current = field.current.copy()
        out_error = field.error.copy()
        out_ok = field.ok.copy()
        index = np.nonzero(retry)[0][ok]
        out_current[index] = current[ok]
        out_error[index] = error[ok]
        out_ok[index] = True
        return _Field(out_current, out_error, out_ok)

    def update(self, image: GreyImage) -> PointTracks:
        """Measure the reference points in ``image`` and return those found."""
        if self._reference is None:
            raise InputError("LKTracker.update: call set_reference first")
        _check_grey("image", image)
        if len(self._ref_xy) == 0:
            return self.tracks()
        field = self._choose(image, self._search(image, self._ref_xy))
        field = self._reseed(image, field)
        median = field.median(self._ref_xy)
        if median is not None and self._prev_median is not None:
            self._steps = [*self._steps, float(np.linalg.norm(median - self._prev_median))][
                -self.params.continuity_frames :
            ]
        elif median is None:
            self._steps = []
        self._prev_median = median
        self._prev_xy = np.where(field.ok[:, None], field.current, self._prev_xy).astype(np.float32)
        self._prev_ok = self._prev_ok | field.ok
        self._cur_ok = field.ok
        self._prev_xy[field.ok] = field.current[field.ok]
        lost = int((~field.ok).sum())
        added = 0
        if (
            self.params.redetect_fraction > 0
            and field.ok.sum() < self.params.redetect_fraction * self.initial_points
        ):
            added = self._redetect(image)
        return self.tracks(lost, added)

    def _redetect(self, image: GreyImage) -> int:
        assert self._reference is not None
        params = self.params
        found_xy = self._prev_xy[self._cur_ok]
        new = detect_corners(image, mask=self.mask, params=params, exclude_xy=found_xy)
        if len(new) == 0:
            return 0
        shift = (
            np.median(found_xy - self._ref_xy[self._cur_ok], axis=0).astype(np.float32)
            if len(found_xy)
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
        # ... and they must move with the points around them.
        if params.max_neighbour_fraction > 0 and self._cur_ok.sum() >= 3 and ok.any():
            all_ref = np.concatenate([self._ref_xy[self._cur_ok], ref_xy])
            all_d = np.concatenate([found_xy - self._ref_xy[self._cur_ok], new - ref_xy])
            good = np.concatenate([np.ones(len(found_xy), bool), np.zeros(len(new), bool)])
            median = neighbour_median(all_ref, all_d, good, neighbours=params.neighbours)[
                len(found_xy) :
            ]
            ok &= np.linalg.norm((new - ref_xy) - median, axis=1) <= (
                params.max_neighbour_fraction * self.pitch_px
            )
        count = int(ok.sum())
        ids = np.arange(self._next_id, self._next_id + count, dtype=np.int64)
        self._next_id += count
        self._ids = np.concatenate([self._ids, ids])
        self._ref_xy = np.concatenate([self._ref_xy, ref_xy[ok]]).astype(np.float32)
        self._prev_xy = np.concatenate([self._prev_xy, new[ok]]).astype(np.float32)
        self._prev_ok = np.concatenate([self._prev_ok, np.ones(count, bool)])
        self._cur_ok = np.concatenate([self._cur_ok, np.ones(count, bool)])
        return count
