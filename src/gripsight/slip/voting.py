"""Pixel majority vote (S0 Algorithm 1) and flow direction (S0 Algorithm 2)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gripsight.config import SlipParams

__all__ = [
    "Vote",
    "vote_slip",
    "Direction",
    "flow_direction",
    "vote_and_direction",
    "sample_pixels",
    "is_horizontal",
]

_DEFAULTS = SlipParams()


@dataclass(frozen=True)
class Vote:
    """Result of the majority vote over one flow field.

    Parameters
    ----------
    magnitude_px : float
        The magnitude that the majority of voting pixels reach: the ``k``-th largest
        voting magnitude with ``k = max(1, floor(voters * majority))``. Slip is
        ``magnitude_px > threshold``, so this one number lets a threshold be changed
        afterwards without recomputing flow.
    voters : int
        Pixels inside the mask with magnitude above the floor (estimated from the sample
        when the vote ran on one, see ``slip.vote_pixels``).
    """

    magnitude_px: float
    voters: int

    def fires(self, threshold_px: float) -> bool:
        """True when the majority of the voters move more than ``threshold_px``."""
        return self.voters > 0 and self.magnitude_px > threshold_px


def vote_slip(
    magnitude_px: NDArray[np.float32],
    *,
    majority: float = _DEFAULTS.majority,
    min_magnitude_px: float = _DEFAULTS.min_magnitude_px,
) -> Vote:
    """Majority vote of the pixels whose flow magnitude is above ``min_magnitude_px``.

    Parameters
    ----------
    magnitude_px : ndarray, shape (N,), float32
        Flow magnitudes of the pixels inside the object mask.
    majority : float
        S0 Algorithm 1: 0.5. The fraction of voters that must exceed the threshold.
    min_magnitude_px : float
        Pixels at or below this do not vote. S0 Algorithm 1 drops zero-magnitude pixels
        (0.0), so an untextured region that shows no flow cannot outvote a moving one; a
        higher floor is S0 §4.2's proposal.

    Returns
    -------
    Vote

    References
    ----------
    S0 §2.3.3, Algorithm 1.

    Examples
    --------
    >>> import numpy as np
    >>> vote_slip(np.array([0, 0, 3, 3, 0.1], np.float32)).magnitude_px
    3.0
    """
    voters = magnitude_px[magnitude_px > min_magnitude_px]
    n = int(voters.size)
    if n == 0:
        return Vote(0.0, 0)
    k = max(1, int(n * majority))
    # k-th largest = element n-k of the ascending order.
    kth = float(np.partition(voters, n - k)[n - k])
    return Vote(kth, n)


@dataclass(frozen=True)
class Direction:
    """Mean flow direction of the strongest pixels.

    Parameters
    ----------
    direction_deg : float
        Image angle of the mean unit vector, 0 = +x right, 90 = +y down, in (-180, 180].
    coherence : float
        Length of the mean of unit vectors in [0, 1]: 1 when all point the same way.
    axis_deg : float
        The mean axis of motion, sign ignored, in [0, 180): half the angle of the mean of
        doubled-angle unit vectors. Flow that spreads left and right from a centre (a
        symmetric squeeze) has no mean direction but a clear horizontal axis.
    """

    direction_deg: float
    coherence: float
    axis_deg: float = 0.0


def flow_direction(
    dx_px: NDArray[np.float32],
    dy_px: NDArray[np.float32],
    magnitude_px: NDArray[np.float32],
    *,
    max_pixels: int = _DEFAULTS.direction_pixels,
) -> Direction | None:
    """Mean direction of the ``max_pixels`` largest flow vectors, as unit vectors.

    Averaging unit vectors rather than angles keeps directions near ±180° from cancelling
    into a wrong mean (S0 §2.3.4).

    Parameters
    ----------
    dx_px, dy_px, magnitude_px : ndarray, shape (N,), float32
        Flow components and magnitudes of the voting pixels.
    max_pixels : int
        S0 Algorithm 2: MAX_CALCULATIONS = 10,000.

    Returns
    -------
    Direction or None
        None when no pixel moves.

    References
    ----------
    S0 §2.3.4, Algorithm 2.
    """
    moving = magnitude_px > 0
    n = int(np.count_nonzero(moving))
    if n == 0:
        return None
    dx, dy, mag = dx_px[moving], dy_px[moving], magnitude_px[moving]
    if n > max_pixels:
        top = np.argpartition(mag, n - max_pixels)[n - max_pixels :]
        dx, dy, mag = dx[top], dy[top], mag[top]
    return _direction(dx / mag, dy / mag)


def _direction(cos: NDArray[np.floating[Any]], sin: NDArray[np.floating[Any]]) -> Direction:
    """Mean direction, coherence and axis of unit vectors ``(cos, sin)``."""
    ux, uy = float(np.mean(cos)), float(np.mean(sin))
    # Doubled angle: cos 2a = cos^2 - sin^2, sin 2a = 2 sin cos.
    ax, ay = float(np.mean(cos * cos - sin * sin)), float(np.mean(2.0 * sin * cos))
    axis = (float(np.degrees(np.arctan2(ay, ax))) / 2.0) % 180.0
    return Direction(float(np.degrees(np.arctan2(uy, ux))), float(np.hypot(ux, uy)), axis)


def sample_pixels(
    index: NDArray[np.intp], *, vote_pixels: int = _DEFAULTS.vote_pixels
) -> NDArray[np.intp]:
    """At most ``vote_pixels`` of the mask's pixels, on a regular stride, for the vote.

    Deterministic (no random draw): element ``floor(j * N / vote_pixels)`` of ``index``
    for ``j = 0 .. vote_pixels - 1``, evenly spread over the mask in row order. The vote's
    majority magnitude is a quantile of the mask's magnitudes and the direction a mean of
    unit vectors; both are estimated from such a sample with a small error (tested
    against the every-pixel vote), at a cost that no longer grows with the mask.

    Parameters
    ----------
    index : ndarray, shape (N,), intp
        Flat indices of the mask's pixels, ascending (``np.flatnonzero(mask)``).
    vote_pixels : int
        The most pixels kept (*gripsight*); 0 keeps every pixel, as S0.

    Returns
    -------
    ndarray, shape (min(N, vote_pixels),), intp
        ``index`` itself when it has no more than ``vote_pixels`` pixels or when
        ``vote_pixels`` is 0.

    Examples
    --------
    >>> import numpy as np
    >>> sample_pixels(np.arange(10), vote_pixels=4)
    array([0, 2, 5, 7])
    """
    n = int(index.size)
    if vote_pixels <= 0 or n <= vote_pixels:
        return index
    return index[(np.arange(vote_pixels, dtype=np.int64) * n) // vote_pixels]


def vote_and_direction(
    flow_px: NDArray[np.float32],
    *,
    majority: float = _DEFAULTS.majority,
    min_magnitude_px: float = _DEFAULTS.min_magnitude_px,
    max_pixels: int = _DEFAULTS.direction_pixels,
    population: int | None = None,
) -> tuple[Vote, Direction | None]:
    """:func:`vote_slip` and :func:`flow_direction` of the voting pixels, in one pass.

    Gives the same results as the two functions (to float32 rounding) at less cost: the
    squared magnitude is ranked, so square roots are taken only for the pixels that give
    the direction, and each array is gathered once.

    Parameters
    ----------
    flow_px : ndarray, shape (N, 2), float32
        ``(dx, dy)`` of the pixels inside the object mask, or of a sample of them
        (:func:`sample_pixels`).
    majority, min_magnitude_px : float
        As :func:`vote_slip`.
    max_pixels : int
        As :func:`flow_direction`: the direction of the ``max_pixels`` largest of the
        mask's pixels.
    population : int or None
        How many mask pixels ``flow_px`` was sampled from; None when it holds them all.
        A sample stands for its population: the direction takes the same fraction of
        the sample's largest magnitudes, ``ceil(max_pixels * N / population)``, and
        ``voters`` is scaled up to the population.

    Returns
    -------
    vote : Vote
    direction : Direction or None
        None when no pixel votes.
    """
    dx, dy = flow_px[:, 0], flow_px[:, 1]
    squared = dx * dx + dy * dy
    voting = squared > np.float32(min_magnitude_px) ** 2
    n = int(np.count_nonzero(voting))
    if n == 0:
        return Vote(0.0, 0), None
    voters = n
    if population is not None and population > squared.size:
        voters = max(1, round(n * population / squared.size))
        max_pixels = max(1, -(-max_pixels * squared.size // population))
    if n < squared.size:
        squared, flow_px = squared[voting], flow_px[voting]
    k = max(1, int(n * majority))
    kth = float(np.sqrt(np.partition(squared, n - k)[n - k]))
    if n > max_pixels:
        top = np.argpartition(squared, n - max_pixels)[n - max_pixels :]
        squared, flow_px = squared[top], flow_px[top]
    magnitude = np.sqrt(squared)
    cos, sin = flow_px[:, 0] / magnitude, flow_px[:, 1] / magnitude
    return Vote(kth, voters), _direction(cos, sin)


def is_horizontal(
    direction_deg: float, band_deg: float = _DEFAULTS.horizontal_band_deg
) -> bool:
    """True when ``direction_deg`` lies within ``±band_deg`` of the horizontal (either way).

    S0 §2.3.4: the gripper squeezes a compliant object sideways, so flow within ±25° of
    horizontal is not slip.

    Examples
    --------
    >>> is_horizontal(170.0), is_horizontal(90.0), is_horizontal(-20.0)
    (True, False, True)
    """
    folded = abs(((direction_deg + 90.0) % 180.0) - 90.0)
    return folded <= band_deg
