"""Rigid motion of an in-hand object from corresponding points in two states.

S3 follows three contact points on the object from one state to the next and recovers the
rotation ``R`` and translation ``t`` with ``q ≈ R p + t`` (state n-1 to state n) by least
squares, using either the singular value decomposition of the cross-covariance of the
centred point sets (Kabsch, Umeyama) or Horn's unit quaternion: the eigenvector of the
largest eigenvalue of a 4x4 symmetric matrix built from the same cross-covariance. Both
give the same optimal proper rotation; the translation maps one centroid onto the other.
The Euler angles and displacements S3 reports come from :meth:`RigidMotion.euler_deg`
and :attr:`RigidMotion.translation_m`, and a continuous track is the composition of the
motions between adjacent states (:meth:`RigidMotion.compose`).

:func:`ransac_rigid_motion` adds what a slip sensor that loses contact needs: it fits
minimal samples of three correspondences and keeps the motion most points agree with.

References
----------
S3, "Calculating of R and T" and "Detection of object's continuous track".
B. K. P. Horn, "Closed-form solution of absolute orientation using unit quaternions",
J. Opt. Soc. Am. A 4(4), 629-642, 1987.
W. Kabsch, "A solution for the best rotation to relate two sets of vectors",
Acta Cryst. A32, 922-923, 1976.
S. Umeyama, "Least-squares estimation of transformation parameters between two point
patterns", IEEE TPAMI 13(4), 376-380, 1991.
M. A. Fischler and R. C. Bolles, "Random sample consensus", Comm. ACM 24(6), 381-395, 1981.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from gripsight.config import VisionMotionParams
from gripsight.errors import InputError

__all__ = ["RigidMotion", "estimate_rigid_motion", "ransac_rigid_motion"]

Method = Literal["svd", "horn"]
Points = NDArray[np.float64]

_METHODS: tuple[str, ...] = ("svd", "horn")
# Significant singular values of the centred points: above 1e-9 times the largest plus
# 1e-12 m (the weights are normalised to sum 1, so singular values are in metres).
_RANK_RTOL = 1e-9
_RANK_ATOL_M = 1e-12
# A rotation given to RigidMotion must be orthonormal to this (max |R^T R - I|).
_ORTHONORMAL_ATOL = 1e-6
# RANSAC: rounds of refitting on the inliers of the refitted motion, at most.
_REFINE_ROUNDS = 10
_DEFAULTS = VisionMotionParams()  # the one place RANSAC's defaults are set


@dataclass(frozen=True, eq=False, kw_only=True)
class RigidMotion:
    """A rigid motion ``q = R p + t`` from an earlier state to a later one.

    Attributes
    ----------
    rotation : ndarray, shape (3, 3), float64
        Proper rotation ``R`` (orthonormal, determinant +1); read-only.
    translation_m : ndarray, shape (3,), float64
        Translation ``t`` in metres; read-only.
    residual_rms_m : float
        Weighted RMS of ``|R p + t - q|`` over the points the motion was fitted to, metres;
        0 for :meth:`identity`, NaN for a composition (not measured on any points).
    points : int
        Number of points the motion was fitted to (0 when not fitted).

    Notes
    -----
    :meth:`as_matrix` is the ``earlier2later`` transform of the ``a2b`` convention.
    ``a @ b`` is ``a.compose(b)``: first ``b``, then ``a``.

    References
    ----------
    S3, "Analysis model of motion changes": the motion between adjacent states is a
    rotation matrix and a translation vector.

    Examples
    --------
    >>> import numpy as np
    >>> turn = RigidMotion(
    ...     rotation=np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]), translation_m=np.zeros(3)
    ... )
    >>> turn.apply(np.array([[1.0, 0.0, 0.0]])).round(12).tolist()
    [[0.0, 1.0, 0.0]]
    >>> turn.euler_deg().round(6).tolist()
    [0.0, 0.0, 90.0]
    """

    rotation: NDArray[np.float64]
    translation_m: NDArray[np.float64]
    residual_rms_m: float = 0.0
    points: int = 0

    def __post_init__(self) -> None:
        rotation = _as_float_array(self.rotation, "rotation")
        translation = _as_float_array(self.translation_m, "translation_m")
        if rotation.shape != (3, 3):
            raise InputError(f"rotation: expected shape (3, 3), got {rotation.shape}")
        if translation.shape != (3,):
            raise InputError(f"translation_m: expected shape (3,), got {translation.shape}")
        if not np.isfinite(rotation).all():
            raise InputError("rotation: expected finite values, got NaN or inf")
        if not np.isfinite(translation).all():
            raise InputError(f"translation_m: expected finite values, got {translation}")
        deviation = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
        determinant = float(np.linalg.det(rotation))
        if deviation > _ORTHONORMAL_ATOL or determinant <= 0.0:
            raise InputError(
                "rotation: expected a proper rotation (R^T R = I within "
                f"{_ORTHONORMAL_ATOL:g}, det +1), got max |R^T R - I| {deviation:.3g}, "
                f"det {determinant:.6g}"
            )
        residual = float(self.residual_rms_m)
        if residual < 0.0:
            raise InputError(f"residual_rms_m: expected >= 0 or NaN, got {residual}")
        if isinstance(self.points, bool) or not isinstance(self.points, int | np.integer):
            raise InputError(f"points: expected an integer, got {self.points!r}")
        if self.points < 0:
            raise InputError(f"points: expected >= 0, got {self.points}")
        rotation = rotation.copy()
        translation = translation.copy()
        rotation.flags.writeable = False
        translation.flags.writeable = False
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "translation_m", translation)
        object.__setattr__(self, "residual_rms_m", residual)
        object.__setattr__(self, "points", int(self.points))

    @classmethod
    def identity(cls) -> RigidMotion:
        """No motion: ``R = I``, ``t = 0``, residual 0, fitted to no points.

        Returns
        -------
        RigidMotion

        References
        ----------
        S3, "Detection of object's continuous track": the track starts at the first state.
        """
        return cls(rotation=np.eye(3), translation_m=np.zeros(3), residual_rms_m=0.0, points=0)

    def as_matrix(self) -> NDArray[np.float64]:
        """The homogeneous ``earlier2later`` transform.

        Returns
        -------
        ndarray, shape (4, 4), float64
            ``[[R, t], [0, 0, 0, 1]]``, mapping homogeneous points of the earlier state to
            the later one; a new, writeable array.

        References
        ----------
        S3, "Analysis model of motion changes".
        """
        matrix = np.eye(4)
        matrix[:3, :3] = self.rotation
        matrix[:3, 3] = self.translation_m
        return matrix

    def apply(self, points: ArrayLike) -> NDArray[np.float64]:
        """Move points of the earlier state to the later one: ``R p + t``.

        Parameters
        ----------
        points : array_like, shape (N, 3)
            Points in metres, one a row.

        Returns
        -------
        ndarray, shape (N, 3), float64

        References
        ----------
        S3, "Analysis model of motion changes".
        """
        array = _points(points, "points")
        moved: NDArray[np.float64] = array @ self.rotation.T + self.translation_m
        return moved

    def compose(self, other: RigidMotion) -> RigidMotion:
        """This motion after ``other``: ``p -> R_self (R_other p + t_other) + t_self``.

        Parameters
        ----------
        other : RigidMotion
            The motion applied first.

        Returns
        -------
        RigidMotion
            With ``residual_rms_m`` NaN and ``points`` 0: the composition was not fitted.

        References
        ----------
        S3, "Detection of object's continuous track": the pose at state n is the product of
        the motions between the adjacent states before it.
        """
        if not isinstance(other, RigidMotion):
            raise InputError(f"other: expected a RigidMotion, got {type(other).__name__}")
        rotation = self.rotation @ other.rotation
        translation = self.rotation @ other.translation_m + self.translation_m
        return RigidMotion(
            rotation=rotation, translation_m=translation, residual_rms_m=float("nan"), points=0
        )

    def __matmul__(self, other: object) -> RigidMotion:
        if not isinstance(other, RigidMotion):
            return NotImplemented
        return self.compose(other)

    def inverse(self) -> RigidMotion:
        """The motion back from the later state to the earlier: ``R^T (q - t)``.

        Returns
        -------
        RigidMotion
            Same ``residual_rms_m`` and ``points`` (a rigid motion keeps distances, so the
            inverse fits the same points exactly as well).

        References
        ----------
        S3, "Analysis model of motion changes".
        """
        rotation = self.rotation.T
        return RigidMotion(
            rotation=rotation,
            translation_m=-(rotation @ self.translation_m),
            residual_rms_m=self.residual_rms_m,
            points=self.points,
        )

    def euler_deg(self, sequence: str = "xyz") -> NDArray[np.float64]:
        """Euler angles of the rotation, degrees.

        Parameters
        ----------
        sequence : str
            Axis sequence as :meth:`scipy.spatial.transform.Rotation.as_euler` reads it:
            lower case extrinsic (``"xyz"``), upper case intrinsic (``"ZYX"``).

        Returns
        -------
        ndarray, shape (3,), float64
            Angles in degrees, in the order of ``sequence``.

        References
        ----------
        S3, "Analysis model of motion changes": rotations around X, Y and Z from ``R``.
        """
        try:
            angles = Rotation.from_matrix(self.rotation).as_euler(sequence, degrees=True)
        except (ValueError, TypeError) as err:
            raise InputError(
                "sequence: expected three of x, y, z (extrinsic) or X, Y, Z (intrinsic), "
                f"got {sequence!r} ({err})"
            ) from err
        return np.asarray(angles, dtype=np.float64)


def _point_pair(
    points_from: ArrayLike, points_to: ArrayLike, method: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Both point sets checked, as float64 ``(N, 3)`` of one shape; the method checked."""
    if method not in _METHODS:
        raise InputError(f"method: expected one of {_METHODS}, got {method!r}")
    source = _points(points_from, "points_from")
    target = _points(points_to, "points_to")
    if target.shape != source.shape:
        raise InputError(
            f"points_to: expected shape {source.shape} like points_from, got {target.shape}"
        )
    return source, target


def estimate_rigid_motion(
    points_from: ArrayLike,
    points_to: ArrayLike,
    *,
    method: Method = "svd",
    weights: ArrayLike | None = None,
) -> RigidMotion:
    """Least-squares rigid motion (no scale) with ``points_to ≈ R points_from + t``.

    Minimises ``sum_i w_i |R p_i + t - q_i|^2`` over proper rotations ``R`` and
    translations ``t``. The translation maps the weighted centroid of ``points_from`` onto
    that of ``points_to``; the rotation comes from the weighted cross-covariance
    ``H = sum_i w_i (p_i - p̄)(q_i - q̄)^T`` of the centred points.

    Parameters
    ----------
    points_from : array_like, shape (N, 3)
        Points in the earlier state, metres.
    points_to : array_like, shape (N, 3)
        The same points in the later state, metres, row for row.
    method : {"svd", "horn"}
        ``"svd"``: ``H = U S V^T``, ``R = V diag(1, 1, d) U^T`` with ``d = det(V U^T)``, so
        a reflection is never returned. ``"horn"``: the unit quaternion that is the
        eigenvector of the largest eigenvalue of Horn's 4x4 symmetric matrix of ``H``.
    weights : array_like, shape (N,), optional
        Non-negative weight of each correspondence; points of weight 0 are ignored. Equal
        weights when omitted.

    Returns
    -------
    RigidMotion
        With ``residual_rms_m`` the weighted RMS of ``|R p + t - q|`` and ``points`` the
        number of points of positive weight.

    Raises
    ------
    InputError
        Shapes other than (N, 3) and (N,), non-finite values, negative weights or a zero
        sum of weights, fewer than 3 points of positive weight, or either point set
        collinear or coincident (the rotation about their line is then undetermined).

    References
    ----------
    S3, "Calculating of R and T"; Horn 1987 (J. Opt. Soc. Am. A 4(4), 629-642) §4-5;
    Kabsch 1976; Umeyama 1991 (IEEE TPAMI 13(4), 376-380), Eq. 39-41.

    Examples
    --------
    >>> import numpy as np
    >>> p = np.array([[0.0, 0.0, 0.0], [0.04, 0.0, 0.0], [0.0, 0.05, 0.0]])
    >>> motion = estimate_rigid_motion(p, p + [0.01, 0.0, 0.0], method="horn")
    >>> motion.translation_m.round(12).tolist()
    [0.01, 0.0, 0.0]
    """
    source, target = _point_pair(points_from, points_to, method)
    n = source.shape[0]
    if weights is None:
        w = np.full(n, 1.0 / n) if n else np.zeros(0)
    else:
        w = _as_float_array(weights, "weights")
        if w.shape != (n,):
            raise InputError(f"weights: expected shape ({n},) like points_from, got {w.shape}")
        bad = np.flatnonzero(~np.isfinite(w) | (w < 0.0))
        if bad.size:
            raise InputError(
                f"weights: expected finite values >= 0, got {w[bad[0]]} at index {bad[0]}"
            )
        total = float(w.sum())
        if not total > 0.0:
            raise InputError(f"weights: expected a positive sum, got {total}")
        w = w / total
    used = int(np.count_nonzero(w > 0.0))
    if used < 3:
        which = "points" if weights is None else "points with positive weight"
        raise InputError(f"points_from: expected at least 3 {which}, got {used}")
    for name, points in (("points_from", source), ("points_to", target)):
        rank = _affine_rank(points, w)
        if rank < 2:
            shape = "coincident" if rank == 0 else "collinear"
            raise InputError(
                f"{name}: expected at least 3 non-collinear points, got {used} {shape}"
            )
    rotation, translation, residual = _fit(source, target, w, method)
    return RigidMotion(
        rotation=rotation, translation_m=translation, residual_rms_m=residual, points=used
    )


def ransac_rigid_motion(
    points_from: ArrayLike,
    points_to: ArrayLike,
    *,
    threshold_m: float | ArrayLike,
    iterations: int = _DEFAULTS.ransac_iterations,
    min_inliers: int = 3,
    method: Method = "svd",
    seed: int = _DEFAULTS.seed,
) -> tuple[RigidMotion, NDArray[np.bool_]]:
    """Rigid motion that most correspondences agree with, and which ones do.

    Each iteration draws 3 correspondences (a draw that is collinear or coincident in either
    state is skipped), fits them exactly and counts the inliers, the points with ``|R p + t
    - q| <= threshold_m`` (each point's own threshold when ``threshold_m`` is an array, e.g.
    one that grows with a depth camera's noise). The hypothesis with the most inliers (then
    the lowest RMS distance over them) is refitted on its inliers by least squares; the
    refit is repeated on the inliers of the refitted motion until they no longer change (at
    most 10 rounds).

    Parameters
    ----------
    points_from : array_like, shape (N, 3)
        Points in the earlier state, metres.
    points_to : array_like, shape (N, 3)
        The same points in the later state, metres, row for row.
    threshold_m : float or array_like, shape (N,)
        Largest distance of an inlier from its predicted position, metres, for every
        point or for each; finite and > 0.
    iterations : int
        Number of samples drawn, skipped ones included; >= 1. The default is
        :class:`~gripsight.config.VisionMotionParams`' ``ransac_iterations``.
    min_inliers : int
        Fewest inliers a motion needs; from 3 to N.
    method : {"svd", "horn"}
        Solver for the samples and the refit, as in :func:`estimate_rigid_motion`.
    seed : int
        Seed of :func:`numpy.random.default_rng` drawing the samples (default
        :class:`~gripsight.config.VisionMotionParams`' ``seed``).

    Returns
    -------
    motion : RigidMotion
        Fitted to the inliers (equal weights); ``points`` is their number.
    inliers : ndarray, shape (N,), bool
        The points the motion was fitted to.

    Raises
    ------
    InputError
        Shapes other than (N, 3), non-finite values, fewer than 3 points, bad tunables, or
        no sample giving at least ``min_inliers`` inliers.

    References
    ----------
    S3, "Calculating of R and T" (the least-squares fit); Fischler and Bolles 1981
    (Comm. ACM 24(6), 381-395) for the sampling.
    """
    source, target = _point_pair(points_from, points_to, method)
    n = source.shape[0]
    if n < 3:
        raise InputError(f"points_from: expected at least 3 points, got {n}")
    threshold = _as_float_array(threshold_m, "threshold_m")
    if threshold.ndim not in (0, 1) or (threshold.ndim == 1 and threshold.shape != (n,)):
        raise InputError(
            f"threshold_m: expected a number or shape ({n},) like points_from, "
            f"got shape {threshold.shape}"
        )
    bad_threshold = np.flatnonzero(~(np.isfinite(threshold) & (threshold > 0.0)).reshape(-1))
    if bad_threshold.size and threshold.ndim == 0:
        raise InputError(f"threshold_m: expected a finite value > 0, got {threshold_m!r}")
    if bad_threshold.size:
        i = int(bad_threshold[0])
        raise InputError(
            f"threshold_m: expected finite values > 0, got {float(threshold[i])} at index {i}"
        )
    if isinstance(iterations, bool) or not isinstance(iterations, int | np.integer):
        raise InputError(f"iterations: expected an integer >= 1, got {iterations!r}")
    if iterations < 1:
        raise InputError(f"iterations: expected an integer >= 1, got {iterations}")
    if isinstance(min_inliers, bool) or not isinstance(min_inliers, int | np.integer):
        raise InputError(f"min_inliers: expected an integer from 3 to {n}, got {min_inliers!r}")
    if not 3 <= min_inliers <= n:
        raise InputError(f"min_inliers: expected an integer from 3 to {n}, got {min_inliers}")

    rng = np.random.default_rng(seed)
    sample_w = np.full(3, 1.0 / 3.0)
    best_mask: NDArray[np.bool_] | None = None
    best_count = 0
    best_rms = np.inf
    skipped = 0
    for _ in range(int(iterations)):
        picks = rng.choice(n, size=3, replace=False)
        p, q = source[picks], target[picks]
        if _affine_rank(p, sample_w) < 2 or _affine_rank(q, sample_w) < 2:
            skipped += 1
            continue
        rotation, translation, _ = _fit(p, q, sample_w, method)
        distance = np.linalg.norm(source @ rotation.T + translation - target, axis=1)
        mask = distance <= threshold
        count = int(np.count_nonzero(mask))
        if count < min_inliers:
            continue
        rms = float(np.sqrt(np.mean(distance[mask] ** 2)))
        if count > best_count or (count == best_count and rms < best_rms):
            best_mask, best_count, best_rms = mask, count, rms
    if best_mask is None:
        detail = f"; {skipped} of {iterations} samples were collinear" if skipped else ""
        within = (
            f"{float(threshold):g} m"
            if threshold.ndim == 0
            else f"{threshold.min():g}-{threshold.max():g} m"
        )
        raise InputError(
            f"points_from: no rigid motion agrees with at least {min_inliers} of {n} points "
            f"within {within}{detail}"
        )

    mask = best_mask
    rotation, translation, residual = _fit_subset(source, target, mask, method)
    for _ in range(_REFINE_ROUNDS):
        distance = np.linalg.norm(source @ rotation.T + translation - target, axis=1)
        grown = distance <= threshold
        count = int(np.count_nonzero(grown))
        if np.array_equal(grown, mask) or count < min_inliers:
            break
        uniform = np.full(count, 1.0 / count)
        if _affine_rank(source[grown], uniform) < 2 or _affine_rank(target[grown], uniform) < 2:
            break
        mask = grown
        rotation, translation, residual = _fit_subset(source, target, mask, method)
    motion = RigidMotion(
        rotation=rotation,
        translation_m=translation,
        residual_rms_m=residual,
        points=int(np.count_nonzero(mask)),
    )
    return motion, mask.copy()


def _fit_subset(
    source: Points, target: Points, mask: NDArray[np.bool_], method: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Equal-weight least-squares fit on the rows where ``mask`` is true."""
    count = int(np.count_nonzero(mask))
    return _fit(source[mask], target[mask], np.full(count, 1.0 / count), method)


def _fit(
    source: Points, target: Points, w: NDArray[np.float64], method: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Rotation, translation and weighted RMS residual; ``w`` sums to 1, inputs checked."""
    centroid_from = w @ source
    centroid_to = w @ target
    covariance = (source - centroid_from).T @ ((target - centroid_to) * w[:, None])
    if method == "svd":
        rotation = _rotation_svd(covariance)
    else:
        rotation = _rotation_horn(covariance)
    translation = centroid_to - rotation @ centroid_from
    residual = source @ rotation.T + translation - target
    rms = float(np.sqrt(w @ np.einsum("ij,ij->i", residual, residual)))
    return rotation, translation, rms


def _rotation_svd(covariance: NDArray[np.float64]) -> NDArray[np.float64]:
    """Kabsch/Umeyama: ``R = V diag(1, 1, det(V U^T)) U^T`` for ``H = U S V^T``."""
    u, _, vt = np.linalg.svd(covariance)
    d = 1.0 if np.linalg.det(u) * np.linalg.det(vt) > 0.0 else -1.0
    rotation: NDArray[np.float64] = (vt.T * np.array([1.0, 1.0, d])) @ u.T
    return rotation


def _rotation_horn(covariance: NDArray[np.float64]) -> NDArray[np.float64]:
    """Horn 1987 §4: the unit quaternion maximising ``q^T N q`` for ``N`` built from ``H``."""
    (sxx, sxy, sxz), (syx, syy, syz), (szx, szy, szz) = covariance
    n = np.array(
        [
            [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
            [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
            [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
            [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
        ]
    )
    _, vectors = np.linalg.eigh(n)
    w, x, y, z = vectors[:, -1]  # Horn's order is scalar first; scipy's is scalar last
    rotation: NDArray[np.float64] = Rotation.from_quat([x, y, z, w]).as_matrix()
    return rotation


def _affine_rank(points: Points, w: NDArray[np.float64]) -> int:
    """Number of significant singular values of the weighted, centred points (0 to 3)."""
    centred = (points - w @ points) * np.sqrt(w)[:, None]
    singular = np.linalg.svd(centred, compute_uv=False)
    tolerance = _RANK_RTOL * float(singular[0]) + _RANK_ATOL_M
    return int(np.count_nonzero(singular > tolerance))


def _as_float_array(value: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name}: expected numbers, got {type(value).__name__} ({err})") from err


def _points(value: ArrayLike, name: str) -> Points:
    """Checked (N, 3) finite float64 points."""
    array = _as_float_array(value, name)
    if array.ndim != 2 or array.shape[1] != 3:
        raise InputError(f"{name}: expected shape (N, 3), got {array.shape}")
    rows = np.flatnonzero(~np.isfinite(array).all(axis=1))
    if rows.size:
        raise InputError(
            f"{name}: expected finite values, got {array[rows[0]].tolist()} in row {rows[0]}"
        )
    return array
