"""Slip from a tactile marker field: the physics of a contact that lets go.

Each frame is compared with the frame ``window_frames`` before it (rates over a short
window; never the clip's time or length). From the Lucas-Kanade markers of
:mod:`gripsight.tactile.lk` tracked in both, and from the preprocessed images:

``motion``
    ``log(1 + mean |d|)``, the mean marker displacement ``d`` over the window, pixels.
``inhomogeneity``
    The RMS residual of an affine fit of the displacement field, relative to its mean
    length (+ 0.5 px): a held contact deforms the gel smoothly (an affine field), a
    slipping one tears it (Hu et al. 2023 classify slip from the disorder of the marker
    displacement field).
``direction_entropy``
    Entropy of the magnitude-weighted histogram of displacement directions (8 bins),
    over the markers that moved, divided by ``log 8``: 0 when all move one way, 1 when
    every way is equally likely.
``rim_motion``
    Partial slip: the contact is the set of markers displaced from the reference by more
    than ``contact_px``; its outer half (by distance from the contact's centroid) moving
    against its inner half, relative to the mean motion.
``contact_shrink``
    How much the contact's share of the markers fell over the window (0 when it grew
    or held): the contact shrinks as the object leaves. Only the fall counts: a contact
    that appears is a grasp, and which recordings show their grasp is a property of how
    they were recorded, not of slip.
``fade``
    ``log((1 + image change) / (1 + mean |d|))``: the imprint changing more than the
    markers move (the object leaves, the imprint fades) against the gel carrying the
    imprint with it.

Each feature is averaged over the last ``smooth_frames`` judged frames (a trailing mean:
one noisy window does not decide, a contact that keeps letting go does). A logistic model
of these averages (coefficients in :data:`SLIP_MODEL`, fitted by
``python benchmarks/tactile_slip.py --train`` on the shared GelSight Mini clips) gives a
frame's slip probability. It is reported as the ``magnitude_px`` of a
:class:`~gripsight.events.SlipEvent`, a probability in [0, 1] despite the field's name,
so the slip evaluation (per-frame scores, exact threshold search) runs on tactile
sequences unchanged: a sequence slips when any frame's probability exceeds
``tactile.slip.threshold_px``.

The first ``warmup_frames`` frames of a stream are not measured at all: the tracker's
reference is the first frame after them (the GelSight Mini clips' first 5 frames are
stale or garbled camera frames).

This is *gripsight*'s, not S1's: S1 tracks a pillow's motion and has no slip. What it
gives on real GelSight clips is measured in ``docs/tactile.md``.

References
----------
Hu, Y. et al. (2023), slip detection from the entropy of the marker displacement field
of a GelSight Mini. S1 §2.4.1 for the tracker.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import TactileParams
from gripsight.events import SlipEvent
from gripsight.frames import Frame
from gripsight.tactile.lk import PointTracks
from gripsight.tactile.tracker import TactileTracker

__all__ = [
    "FEATURE_NAMES",
    "MIN_COMMON_POINTS",
    "SLIP_MODEL",
    "SequenceVerdict",
    "SlipModel",
    "TactileSlipDetector",
    "coherent_motion",
    "image_change",
    "marker_field_features",
    "judge_sequence",
    "slip_probability",
    "trailing_mean",
]

#: Fewer markers seen in both frames than this: the frame is not judged (*gripsight*).
MIN_COMMON_POINTS = 5
#: The per-frame features, in the order of :func:`marker_field_features`' vector.
FEATURE_NAMES = (
    "motion",
    "inhomogeneity",
    "direction_entropy",
    "rim_motion",
    "contact_shrink",
    "fade",
)
#: Added to mean lengths before dividing by them, pixels: a still field has no shape.
_MOTION_FLOOR_PX = 0.5
#: A marker counts as moving for the direction histogram above this, pixels.
_MOVING_PX = 0.3
#: Direction histogram bins (45 degrees each).
_DIRECTION_BINS = 8
#: Side of the block the images are averaged over before comparing them, pixels: the
#: markers' own motion then changes the image less than the imprint's fading does.
_IMAGE_BLOCK_PX = 8


@dataclass(frozen=True)
class SlipModel:
    """A logistic model of the per-frame features.

    ``p = 1 / (1 + exp(-(intercept + sum(weights * (x - mean) / scale))))``.
    """

    mean: tuple[float, ...]
    scale: tuple[float, ...]
    weights: tuple[float, ...]
    intercept: float


#: Fitted by ``python benchmarks/tactile_slip.py --train`` on the 37 labelled clips of
#: shared/data/tactile/gelsight (8 objects), ``smooth_frames`` 15; see docs/tactile.md:
#: 62 % in-sample, 38 % on objects it was not fitted on.
SLIP_MODEL = SlipModel(
    mean=(0.226267, 0.199464, 0.226633, 0.102573, 0.010125, 0.343221),
    scale=(0.327774, 0.156514, 0.258835, 0.16596, 0.0257771, 0.161762),
    weights=(0.284435, 0.533666, 0.210177, -0.669482, 0.159598, 0.819282),
    intercept=-4.59991,
)


def coherent_motion(earlier: PointTracks, later: PointTracks) -> tuple[float, float, int] | None:
    """Median displacement of the points tracked in both ``earlier`` and ``later``.

    Returns
    -------
    (magnitude_px, direction_deg, points) or None
        The length and direction (image coordinates, 0 = +x, 90 = +y) of the median
        displacement, and how many points it is over; None when fewer than
        :data:`MIN_COMMON_POINTS` points are in both.
    """
    _, a, b = np.intersect1d(earlier.ids, later.ids, assume_unique=True, return_indices=True)
    if len(a) < MIN_COMMON_POINTS:
        return None
    moved: NDArray[np.float64] = (later.current_xy[b] - earlier.current_xy[a]).astype(np.float64)
    dx, dy = np.median(moved, axis=0)
    return math.hypot(dx, dy), math.degrees(math.atan2(dy, dx)), len(a)


def image_change(earlier: NDArray[np.uint8], later: NDArray[np.uint8]) -> float:
    """Mean absolute grey-level change between two images averaged over blocks.

    Parameters
    ----------
    earlier, later : ndarray, shape (H, W), uint8
        Preprocessed tactile images of the same size.

    Returns
    -------
    float
        Grey levels: the mean of ``|later - earlier|`` after averaging both over
        ``8 x 8`` pixel blocks.
    """
    h, w = earlier.shape[:2]
    size = (max(1, w // _IMAGE_BLOCK_PX), max(1, h // _IMAGE_BLOCK_PX))
    a = cv2.resize(earlier, size, interpolation=cv2.INTER_AREA).astype(np.float64)
    b = cv2.resize(later, size, interpolation=cv2.INTER_AREA).astype(np.float64)
    return float(np.abs(b - a).mean())


def _direction_entropy(d: NDArray[np.float64]) -> float:
    length = np.hypot(d[:, 0], d[:, 1])
    moving = length > _MOVING_PX
    if moving.sum() < MIN_COMMON_POINTS:
        return 0.0
    angle = np.arctan2(d[moving, 1], d[moving, 0])
    counts, _ = np.histogram(
        angle, bins=_DIRECTION_BINS, range=(-math.pi, math.pi), weights=length[moving]
    )
    p = counts[counts > 0] / counts.sum()
    return float(-(p * np.log(p)).sum() / math.log(_DIRECTION_BINS))


def _affine_residual_px(p: NDArray[np.float64], q: NDArray[np.float64]) -> float:
    design = np.hstack([p - p.mean(axis=0), np.ones((len(p), 1))])
    solution, *_ = np.linalg.lstsq(design, q, rcond=None)
    residual = q - design @ solution
    return float(np.sqrt((residual**2).sum(axis=1).mean()))


def _contact(tracks: PointTracks, contact_px: float) -> NDArray[np.bool_]:
    d = tracks.displacement_px.astype(np.float64)
    return np.asarray(np.hypot(d[:, 0], d[:, 1]) > contact_px)


def _rim_motion(
    xy: NDArray[np.float64], d: NDArray[np.float64], in_contact: NDArray[np.bool_], mean_px: float
) -> float:
    if in_contact.sum() < 2 * MIN_COMMON_POINTS:
        return 0.0
    centre = xy[in_contact].mean(axis=0)
    r = np.hypot(*(xy - centre).T)
    inner_radius = float(np.median(r[in_contact]))
    rim = in_contact & (r > inner_radius)
    core = in_contact & (r <= inner_radius)
    if rim.sum() < MIN_COMMON_POINTS or core.sum() < MIN_COMMON_POINTS:
        return 0.0
    relative = np.median(d[rim], axis=0) - np.median(d[core], axis=0)
    return float(np.hypot(*relative) / (mean_px + _MOTION_FLOOR_PX))


def marker_field_features(
    earlier: PointTracks,
    later: PointTracks,
    *,
    grey_change: float,
    contact_px: float = 1.0,
) -> NDArray[np.float64] | None:
    """The slip features of a window, in :data:`FEATURE_NAMES` order.

    Parameters
    ----------
    earlier, later : PointTracks
        The markers at the window's first and last frame (same reference).
    grey_change : float
        :func:`image_change` between the window's first and last image, grey levels.
    contact_px : float
        A marker displaced from the reference by more than this is in the contact.

    Returns
    -------
    ndarray, shape (6,), float64, or None
        None when fewer than :data:`MIN_COMMON_POINTS` markers are in both.
    """
    _, a, b = np.intersect1d(earlier.ids, later.ids, assume_unique=True, return_indices=True)
    if len(a) < MIN_COMMON_POINTS:
        return None
    p = earlier.current_xy[a].astype(np.float64)
    q = later.current_xy[b].astype(np.float64)
    d = q - p
    mean_px = float(np.hypot(d[:, 0], d[:, 1]).mean())
    inhomogeneity = _affine_residual_px(p, q) / (mean_px + _MOTION_FLOOR_PX)
    before, after = _contact(earlier, contact_px), _contact(later, contact_px)
    rim = _rim_motion(q, d, after[b], mean_px)
    contact_shrink = max(0.0, float(before.mean() - after.mean()))
    fade = math.log((1.0 + grey_change) / (1.0 + mean_px))
    return np.array(
        [math.log1p(mean_px), inhomogeneity, _direction_entropy(d), rim, contact_shrink, fade]
    )


def trailing_mean(features: NDArray[np.float64], frames: int) -> NDArray[np.float64]:
    """Each row replaced by the mean of it and up to ``frames - 1`` rows before it.

    Parameters
    ----------
    features : ndarray, shape (N, F), float64
        One feature vector per judged frame, oldest first.
    frames : int
        The averaging length (>= 1); the first rows average what there is.

    Examples
    --------
    >>> trailing_mean(np.array([[0.0], [2.0], [4.0], [6.0]]), 2).ravel().tolist()
    [0.0, 1.0, 3.0, 5.0]
    """
    total = np.cumsum(np.vstack([np.zeros((1, features.shape[1])), features]), axis=0)
    end = np.arange(1, len(features) + 1)
    start = np.maximum(0, end - frames)
    return np.asarray((total[end] - total[start]) / (end - start)[:, None], dtype=np.float64)


def slip_probability(features: NDArray[np.float64], model: SlipModel = SLIP_MODEL) -> float:
    """The logistic model's slip probability of one feature vector."""
    z = (features - np.asarray(model.mean)) / np.asarray(model.scale)
    logit = model.intercept + float(np.dot(np.asarray(model.weights), z))
    return 1.0 / (1.0 + math.exp(-max(-500.0, min(500.0, logit))))


@dataclass(frozen=True)
class _Window:
    tracks: PointTracks
    image: NDArray[np.uint8]


class TactileSlipDetector:
    """Per-frame slip probabilities of a tactile stream (see the module docstring).

    Parameters
    ----------
    params : TactileParams
        Preprocessing, Lucas-Kanade settings and ``slip`` (warm-up, window, threshold).
    model : SlipModel
        The logistic model (default: the shipped :data:`SLIP_MODEL`).
    """

    def __init__(
        self, params: TactileParams = TactileParams(), *, model: SlipModel = SLIP_MODEL
    ) -> None:
        self.params = params
        self.model = model
        self._tracker = TactileTracker(params, methods=("lk",))
        self.reset()

    def reset(self) -> None:
        """Start a new stream."""
        self._tracker.reset()
        self._seen = 0
        self._no_reference: str | None = None
        self._history: deque[_Window] = deque(maxlen=self.params.slip.window_frames + 1)
        self._recent: deque[NDArray[np.float64]] = deque(maxlen=self.params.slip.smooth_frames)
        #: The last judged frame's own features, before averaging (None when the frame
        #: was not judged), for fitting the model.
        self.last_features: NDArray[np.float64] | None = None

    def update(self, frame: Frame) -> SlipEvent:
        """Score ``frame``; ``magnitude_px`` is the slip probability in [0, 1]."""
        slip = self.params.slip
        self._seen += 1
        self.last_features = None
        if self._seen <= slip.warmup_frames:
            return SlipEvent.invalid(frame.index, frame.stamp_s, "warm-up")
        if self._no_reference is not None:
            return SlipEvent.invalid(frame.index, frame.stamp_s, self._no_reference)
        analysis = self._tracker.analyse(frame)
        if analysis.lk is None:
            return SlipEvent.invalid(
                frame.index, frame.stamp_s, analysis.event.reason or "no points"
            )
        if not self._history and len(analysis.lk) < MIN_COMMON_POINTS:
            self._no_reference = (
                f"no markers on the reference frame {frame.index} "
                f"({len(analysis.lk)} found, {MIN_COMMON_POINTS} needed)"
            )
            return SlipEvent.invalid(frame.index, frame.stamp_s, self._no_reference)
        self._history.append(_Window(analysis.lk, analysis.image))
        if len(self._history) <= slip.window_frames:
            return SlipEvent.invalid(
                frame.index, frame.stamp_s, f"fewer than {slip.window_frames} frames in the window"
            )
        first, last = self._history[0], self._history[-1]
        features = marker_field_features(
            first.tracks,
            last.tracks,
            grey_change=image_change(first.image, last.image),
            contact_px=slip.contact_px,
        )
        motion = coherent_motion(first.tracks, last.tracks)
        if features is None or motion is None:
            return SlipEvent.invalid(frame.index, frame.stamp_s, "too few markers")
        self.last_features = features
        self._recent.append(features)
        probability = slip_probability(np.mean(self._recent, axis=0), self.model)
        fired = probability > slip.threshold_px
        return SlipEvent(
            frame=frame.index,
            stamp_s=frame.stamp_s,
            slip=fired,
            magnitude_px=probability,
            direction_deg=motion[1],
            layer=slip.window_frames if fired else None,
            valid=True,
        )


@dataclass(frozen=True)
class SequenceVerdict:
    """A whole sequence's slip verdict from its per-frame events.

    Parameters
    ----------
    name : str
        The sequence, as the caller names it (a folder, a topic).
    slip : bool
        True when any judged frame slipped.
    probability : float or None
        The largest slip probability of a judged frame; None when none was judged.
    frame : int or None
        The frame index of that largest probability.
    judged_frames : int
        How many frames were valid.
    reason : str or None
        One line naming the sequence when no frame was judged, with the first reason
        its frames gave after the warm-up (``"glass_box/e1: no frame judged: fewer than 5 frames in
        the window (4 frames)"``); None otherwise.
    """

    name: str
    slip: bool
    probability: float | None
    frame: int | None
    judged_frames: int
    reason: str | None = None


def judge_sequence(events: Iterable[SlipEvent], *, name: str) -> SequenceVerdict:
    """The verdict of a sequence: the maximum over its judged frames.

    The sequence slips when any judged frame slipped; its probability is the largest
    judged frame's. A sequence with no judged frame (shorter than the warm-up and the
    window, or a reference frame without markers) is no error: its verdict says so in
    ``reason``, one line that names it.

    Parameters
    ----------
    events : iterable of SlipEvent
        :meth:`TactileSlipDetector.update`'s events for the sequence's frames, in order.
    name : str
        What to call the sequence in ``reason``.

    Returns
    -------
    SequenceVerdict
    """
    frames = 0
    first_reason: str | None = None
    best: SlipEvent | None = None
    judged = 0
    fired = False
    for event in events:
        frames += 1
        if not event.valid or event.magnitude_px is None:
            reason = event.reason or "not valid"
            if first_reason is None or first_reason == "warm-up":
                first_reason = reason
            continue
        judged += 1
        fired = fired or event.slip
        if best is None or best.magnitude_px is None or event.magnitude_px > best.magnitude_px:
            best = event
    if best is None:
        reason = first_reason or "no frames"
        return SequenceVerdict(
            name=name,
            slip=False,
            probability=None,
            frame=None,
            judged_frames=0,
            reason=f"{name}: no frame judged: {reason} ({frames} frames)",
        )
    return SequenceVerdict(
        name=name,
        slip=fired,
        probability=best.magnitude_px,
        frame=best.frame,
        judged_frames=judged,
    )
