"""Robot ground truth for tactile motion tracking (S1 §2.2.2, §3).

S1 moves a mannequin head on the tactile pillow with a Franka Emika Panda arm and scores
each tactile estimate against the arm's end-effector trajectory:

1. the end-effector pose is recorded at 10 Hz in the robot frame ``F_R``, as positions
   and quaternions (:func:`read_trajectory`);
2. poses are expressed in the pillow frame ``F_P`` with the fixed rotation of S1 Eq. 4
   and the orientations turned into Euler angles with scipy in the ``zxy`` sequence
   (:func:`trajectory_signals`);
3. the ground truth is brought to the camera's frame times (:func:`resample_signal`),
   every signal is normalised (:func:`normalise_signal`) and compared with Spearman's
   rank correlation, here also over a range of time lags, since S1 §3 sees the pillow's
   brightness lag about 2 s behind the z translation (:func:`correlate_signals`).

A trajectory file is CSV with a header row naming at least the columns
``stamp_s,x_m,y_m,z_m,qx,qy,qz,qw`` in any order (other columns are ignored): time in
seconds, position in metres and the orientation quaternion in scipy's scalar-last
``(x, y, z, w)`` order.

References
----------
S1 §2.2.2: ground truth from the robot, Euler angles ``zxy``, frame rotation Eq. 4,
normalisation. S1 §3: Spearman's correlation; a lag of about 2 s from hysteresis.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline
from scipy.spatial.transform import Rotation
from scipy.stats import spearmanr

from gripsight.csvtable import Rows, cell_float, read_csv
from gripsight.errors import InputError, SourceError

__all__ = [
    "S1_FRAME_ROTATION",
    "S1_EULER_SEQUENCE",
    "TRAJECTORY_COLUMNS",
    "SIGNAL_NAMES",
    "Trajectory",
    "read_trajectory",
    "write_trajectory",
    "trajectory_signals",
    "resample_signal",
    "normalise_signal",
    "Correlation",
    "correlate_signals",
]

#: S1 §2.2.2 Eq. 4: ``R_P^R = Rot(x_R, 180°) · Rot(z_R, -90°)``, the rotation from the
#: robot frame ``F_R`` to the pillow frame ``F_P``: robot x -> pillow y, robot y ->
#: pillow x, robot z -> pillow -z (S1 §2.2.2: the z translation is multiplied by -1).
#: It is symmetric and its own inverse.
S1_FRAME_ROTATION: NDArray[np.float64] = np.array(
    [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]], dtype=np.float64
)
S1_FRAME_ROTATION.flags.writeable = False

#: S1 §2.2.2: "The zxy sequence was assumed for the robot arm"; lower case is scipy's
#: extrinsic convention.
S1_EULER_SEQUENCE = "zxy"

#: Columns a trajectory file must name, in the order :func:`write_trajectory` writes them.
TRAJECTORY_COLUMNS: tuple[str, ...] = ("stamp_s", "x_m", "y_m", "z_m", "qx", "qy", "qz", "qw")

#: Keys of :func:`trajectory_signals`: rotation about and translation along x, y, z of
#: the target frame.
SIGNAL_NAMES: tuple[str, ...] = ("rx_deg", "ry_deg", "rz_deg", "tx_m", "ty_m", "tz_m")

#: How far a :class:`Trajectory` quaternion's norm may differ from 1 before it is
#: normalised (*gripsight*; :func:`read_trajectory` takes its own tolerance).
_UNIT_NORM_TOLERANCE = 1e-6
#: A quaternion this close to unit norm counts as normalised already: 4 float64 epsilons,
#: more than the rounding a division by the norm leaves (*gripsight*).
_UNIT_ROUNDING = 4 * float(np.finfo(np.float64).eps)
#: How far ``frame_rotation`` may be from orthonormal with determinant +1 (*gripsight*).
_ROTATION_TOLERANCE = 1e-6
#: Slack when turning ``max_lag_s * sample_rate_hz`` into whole samples, so that 0.7 s at
#: 10 Hz is 7 samples despite float rounding (*gripsight*).
_LAG_ROUNDING = 1e-9
#: Spearman's correlation needs at least this many pairs.
_MIN_PAIRS = 3


# --------------------------------------------------------------------------- trajectory


@dataclass(frozen=True, eq=False)
class Trajectory:
    """An end-effector trajectory: time, position and orientation per sample.

    The arrays are stored as read-only float64 copies; quaternions are stored normalised
    (one that is already of unit norm to float64 precision is kept bit for bit, so a
    written and re-read trajectory is unchanged).

    Parameters
    ----------
    stamps_s : ndarray, shape (N,), float64
        Sample times in seconds, finite and strictly increasing.
    positions_m : ndarray, shape (N, 3), float64
        Positions ``(x, y, z)`` in metres, finite.
    quaternions_xyzw : ndarray, shape (N, 4), float64
        Unit orientation quaternions in scipy's scalar-last order ``(x, y, z, w)``, finite,
        norm within 1e-6 of 1.

    Raises
    ------
    InputError
        A shape does not match, a value is not finite, the times do not increase or a
        quaternion is not a unit quaternion.

    References
    ----------
    S1 §2.2.2: the Franka end-effector translations and quaternions, sampled at 10 Hz.
    """

    stamps_s: NDArray[np.float64]
    positions_m: NDArray[np.float64]
    quaternions_xyzw: NDArray[np.float64]

    def __post_init__(self) -> None:
        stamps_s = _frozen_float_array("stamps_s", self.stamps_s)
        positions_m = _frozen_float_array("positions_m", self.positions_m)
        quaternions = _frozen_float_array("quaternions_xyzw", self.quaternions_xyzw)
        if stamps_s.ndim != 1 or stamps_s.shape[0] < 1:
            raise InputError(f"stamps_s: expected shape (N,) with N >= 1, got {stamps_s.shape}")
        n = stamps_s.shape[0]
        if positions_m.shape != (n, 3):
            raise InputError(
                f"positions_m: expected shape ({n}, 3) like stamps_s, got {positions_m.shape}"
            )
        if quaternions.shape != (n, 4):
            raise InputError(
                f"quaternions_xyzw: expected shape ({n}, 4) like stamps_s, got {quaternions.shape}"
            )
        for name, array in (
            ("stamps_s", stamps_s),
            ("positions_m", positions_m),
            ("quaternions_xyzw", quaternions),
        ):
            bad = ~np.isfinite(array)
            if bad.any():
                where = tuple(int(i) for i in np.argwhere(bad)[0])
                raise InputError(
                    f"{name}: expected finite values, got {float(array[where])!r} "
                    f"at sample {where[0]}"
                )
        steps = np.diff(stamps_s)
        if (steps <= 0).any():
            index = int(np.argmax(steps <= 0)) + 1
            raise InputError(
                f"stamps_s: expected strictly increasing times, got unsorted or repeated time "
                f"{float(stamps_s[index])!r} after {float(stamps_s[index - 1])!r} at sample {index}"
            )
        norms = np.linalg.norm(quaternions, axis=1)
        off = np.abs(norms - 1.0) > _UNIT_NORM_TOLERANCE
        if off.any():
            index = int(np.argmax(off))
            raise InputError(
                f"quaternions_xyzw: expected unit quaternions (norm within "
                f"{_UNIT_NORM_TOLERANCE} of 1), got norm {norms[index]:.9g} at sample {index}"
            )
        quaternions = _normalised(quaternions)
        quaternions.flags.writeable = False
        object.__setattr__(self, "stamps_s", stamps_s)
        object.__setattr__(self, "positions_m", positions_m)
        object.__setattr__(self, "quaternions_xyzw", quaternions)

    def __len__(self) -> int:
        """Number of samples."""
        return int(self.stamps_s.shape[0])


def _normalised(quaternions: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quaternions divided by their norms, except those of unit norm to float64 precision."""
    norms = np.linalg.norm(quaternions, axis=1)
    off = np.abs(norms - 1.0) > _UNIT_ROUNDING
    out = np.array(quaternions, dtype=np.float64)
    out[off] = quaternions[off] / norms[off, np.newaxis]
    return out


def _frozen_float_array(name: str, value: object) -> NDArray[np.float64]:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(
            f"{name}: expected an array of numbers, got {type(value).__name__}"
        ) from err
    array.flags.writeable = False
    return array


# --------------------------------------------------------------------------- files


def read_trajectory(path: str | Path, *, unit_tolerance: float = 1e-3) -> Trajectory:
    """Read a trajectory CSV file.

    Parameters
    ----------
    path : str or Path
        CSV file with a header row naming at least ``stamp_s,x_m,y_m,z_m,qx,qy,qz,qw``
        (any order; other columns are ignored) and one row per sample. Blank lines are
        skipped.
    unit_tolerance : float
        How far a quaternion's norm may differ from 1; quaternions within it are
        normalised, others refused (*gripsight*: 1e-3 allows for values printed with a
        few digits).

    Returns
    -------
    Trajectory

    Raises
    ------
    InputError
        The file is missing, unreadable or empty, a column is missing, a value is not a
        finite number, there are fewer than two samples, the times are not strictly
        increasing or a quaternion is not of unit norm. The message names the file and,
        for a bad value, its line (the header is line 1) and column.

    References
    ----------
    S1 §2.2.2: the end-effector positions and quaternions recorded from the robot.
    """
    if not (isinstance(unit_tolerance, int | float) and 0 <= unit_tolerance < 1):
        raise InputError(f"unit_tolerance: expected a number in [0, 1), got {unit_tolerance!r}")
    header, rows = _read_rows(Path(path))
    columns = _column_indices(path, header)
    if len(rows) < 2:
        raise InputError(
            f"{path}: expected at least 2 sample rows after the header, got {len(rows)}"
        )
    values = np.empty((len(rows), len(TRAJECTORY_COLUMNS)), dtype=np.float64)
    for i, (line, cells) in enumerate(rows):
        if len(cells) != len(header):
            raise InputError(
                f"{path}: line {line}: expected {len(header)} values like the header, "
                f"got {len(cells)}"
            )
        for j, column in enumerate(TRAJECTORY_COLUMNS):
            values[i, j] = cell_float(path, line, column, cells[columns[column]])
    stamps_s = values[:, 0]
    for i in range(1, len(rows)):
        previous_s, stamp_s = float(stamps_s[i - 1]), float(stamps_s[i])
        if not stamp_s > previous_s:
            raise InputError(
                f"{path}: line {rows[i][0]}: stamp_s: unsorted or repeated time: expected "
                f"a time after {previous_s!r} (line {rows[i - 1][0]}), got {stamp_s!r}"
            )
    quaternions = values[:, 4:8]
    norms = np.linalg.norm(quaternions, axis=1)
    for i, norm in enumerate(norms):
        if abs(norm - 1.0) > unit_tolerance:
            raise InputError(
                f"{path}: line {rows[i][0]}: qx,qy,qz,qw: expected a unit quaternion (norm "
                f"within {unit_tolerance} of 1), got norm {norm:.6g}"
            )
    return Trajectory(
        stamps_s=stamps_s,
        positions_m=values[:, 1:4],
        quaternions_xyzw=_normalised(quaternions),
    )


def write_trajectory(path: str | Path, trajectory: Trajectory) -> None:
    """Write a trajectory as CSV that :func:`read_trajectory` reads back unchanged.

    Parameters
    ----------
    path : str or Path
        File to write (replaced when it exists); its folder must exist.
    trajectory : Trajectory
        Written with the header ``stamp_s,x_m,y_m,z_m,qx,qy,qz,qw``, every value as the
        shortest text that reads back to the same float64.

    Raises
    ------
    InputError
        ``trajectory`` is not a :class:`Trajectory`.
    SourceError
        The file cannot be written.

    References
    ----------
    S1 §2.2.2: the end-effector positions and quaternions recorded from the robot.
    """
    if not isinstance(trajectory, Trajectory):
        raise InputError(f"trajectory: expected Trajectory, got {type(trajectory).__name__}")
    table = np.column_stack(
        [trajectory.stamps_s, trajectory.positions_m, trajectory.quaternions_xyzw]
    )
    lines = [",".join(TRAJECTORY_COLUMNS)]
    lines.extend(",".join(repr(float(v)) for v in row) for row in table)
    try:
        Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as err:
        raise SourceError(f"{path}: cannot write: {err.strerror or err}") from err


def _read_rows(path: Path) -> tuple[list[str], Rows]:
    """Header cells and ``(line number, cells)`` of each non-blank row."""
    try:
        return read_csv(path, "trajectory CSV file")
    except InputError as err:
        if "empty file" in str(err):
            raise InputError(
                f"{path}: expected a header row naming {','.join(TRAJECTORY_COLUMNS)}, "
                f"got an empty file"
            ) from None
        raise


def _column_indices(path: str | Path, header: list[str]) -> dict[str, int]:
    missing = [column for column in TRAJECTORY_COLUMNS if column not in header]
    if missing:
        raise InputError(
            f"{path}: missing columns {','.join(missing)}: expected a header naming "
            f"{','.join(TRAJECTORY_COLUMNS)}, got {','.join(header)}"
        )
    repeated = [column for column in TRAJECTORY_COLUMNS if header.count(column) > 1]
    if repeated:
        raise InputError(
            f"{path}: expected each column once, got {','.join(repeated)} more than once"
        )
    return {column: header.index(column) for column in TRAJECTORY_COLUMNS}


# --------------------------------------------------------------------------- signals


def trajectory_signals(
    trajectory: Trajectory,
    *,
    euler_sequence: str = S1_EULER_SEQUENCE,
    frame_rotation: ArrayLike = S1_FRAME_ROTATION,
) -> dict[str, NDArray[np.float64]]:
    """The six motion signals of a trajectory, expressed in another frame.

    With ``C = frame_rotation``, each position becomes ``p' = C p`` and each orientation
    ``R' = C R C^T``: the same physical motion, written in the target frame. The
    orientation is then split into Euler angles with
    :meth:`scipy.spatial.transform.Rotation.as_euler` and unwrapped over time, so an
    angle that passes ±180° continues instead of jumping by 360°.

    S1 §2.2.2 applied Eq. 4 to the vector of Euler angles instead. For small rotations
    the angles are a rotation vector to first order and a rotation vector maps by ``C``,
    so the two agree to first order; here the rotation itself is transformed, which
    stays exact for large angles.

    Parameters
    ----------
    trajectory : Trajectory
        Poses in the source frame (S1: the robot frame ``F_R``).
    euler_sequence : str
        Three distinct axis letters as scipy writes them: lower case ``"zxy"`` is
        extrinsic (S1), upper case ``"ZXY"`` intrinsic. The angle about axis ``x``, ``y``
        or ``z`` becomes ``rx_deg``, ``ry_deg`` or ``rz_deg``, whatever its place in the
        sequence.
    frame_rotation : array_like, shape (3, 3)
        Proper rotation from the source to the target frame (orthonormal, determinant
        +1, within 1e-6). Default: S1 Eq. 4, robot ``F_R`` to pillow ``F_P``; the
        identity keeps the source frame.

    Returns
    -------
    dict of str to ndarray, each shape (N,), float64
        ``rx_deg, ry_deg, rz_deg``: Euler angles in degrees, unwrapped over time;
        ``tx_m, ty_m, tz_m``: positions in metres; one value per trajectory sample.

    Raises
    ------
    InputError
        ``trajectory`` is not a :class:`Trajectory`, the sequence is not three distinct
        letters of one case, or ``frame_rotation`` is not a proper 3x3 rotation.

    References
    ----------
    S1 §2.2.2: quaternions to Euler angles with scipy in the ``zxy`` sequence, frame
    rotation Eq. 4, robot z translation negated.

    Examples
    --------
    A rotation about the robot's x axis is a rotation about the pillow's y axis:

    >>> q = Rotation.from_euler("x", [[0.0], [10.0]], degrees=True).as_quat()
    >>> t = Trajectory(np.array([0.0, 0.1]), np.zeros((2, 3)), q)
    >>> np.round(trajectory_signals(t)["ry_deg"], 6).tolist()
    [0.0, 10.0]
    """
    if not isinstance(trajectory, Trajectory):
        raise InputError(f"trajectory: expected Trajectory, got {type(trajectory).__name__}")
    axes = _euler_axes(euler_sequence)
    rotation = _proper_rotation(frame_rotation)
    positions_m = trajectory.positions_m @ rotation.T
    frame = Rotation.from_matrix(rotation)
    orientations = frame * Rotation.from_quat(trajectory.quaternions_xyzw) * frame.inv()
    angles_deg = np.asarray(orientations.as_euler(euler_sequence, degrees=True), dtype=np.float64)
    angles_deg = np.unwrap(angles_deg, period=360.0, axis=0)
    signals: dict[str, NDArray[np.float64]] = {}
    for axis in "xyz":
        signals[f"r{axis}_deg"] = np.ascontiguousarray(angles_deg[:, axes.index(axis)])
    for i, axis in enumerate("xyz"):
        signals[f"t{axis}_m"] = np.ascontiguousarray(positions_m[:, i])
    return signals


def _euler_axes(sequence: object) -> str:
    """The lower-case axis letters of a valid scipy Tait-Bryan sequence."""
    if (
        not isinstance(sequence, str)
        or len(sequence) != 3
        or not (set(sequence) <= set("xyz") or set(sequence) <= set("XYZ"))
        or len(set(sequence)) != 3
    ):
        raise InputError(
            "euler_sequence: expected three distinct axis letters, all lower case "
            f"(extrinsic, e.g. 'zxy') or all upper case (intrinsic, e.g. 'ZXY'), "
            f"got {sequence!r}"
        )
    return sequence.lower()


def _proper_rotation(value: ArrayLike) -> NDArray[np.float64]:
    try:
        matrix = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(
            f"frame_rotation: expected a 3x3 array of numbers, got {type(value).__name__}"
        ) from err
    if matrix.shape != (3, 3):
        raise InputError(f"frame_rotation: expected shape (3, 3), got {matrix.shape}")
    if not np.isfinite(matrix).all():
        raise InputError(f"frame_rotation: expected finite values, got {matrix.tolist()}")
    error = float(np.max(np.abs(matrix @ matrix.T - np.eye(3))))
    if error > _ROTATION_TOLERANCE:
        raise InputError(
            f"frame_rotation: expected an orthonormal matrix (|C C^T - I| <= "
            f"{_ROTATION_TOLERANCE}), got deviation {error:.3g} for {matrix.tolist()}"
        )
    det = float(np.linalg.det(matrix))
    if abs(det - 1.0) > _ROTATION_TOLERANCE:
        raise InputError(
            f"frame_rotation: expected a proper rotation (determinant +1), got determinant "
            f"{det:.6g} for {matrix.tolist()}"
        )
    return matrix


# --------------------------------------------------------------------------- comparison


def resample_signal(
    stamps_s: ArrayLike, values: ArrayLike, at_stamps_s: ArrayLike
) -> NDArray[np.float64]:
    """A signal linearly interpolated at other times, NaN outside its time span.

    Parameters
    ----------
    stamps_s : array_like, shape (N,)
        Sample times in seconds, finite and strictly increasing, N >= 2.
    values : array_like, shape (N,)
        Finite signal values at ``stamps_s``.
    at_stamps_s : array_like, shape (M,)
        Times to evaluate at (S1: the camera frame times), in any order.

    Returns
    -------
    ndarray, shape (M,), float64
        Linear interpolation (a degree-1 spline from
        :func:`scipy.interpolate.make_interp_spline`); NaN at times before the first or
        after the last stamp (no extrapolation) and at NaN times.

    Raises
    ------
    InputError
        Shapes do not match, fewer than two samples, non-finite values or times that do
        not increase.

    References
    ----------
    S1 §2.2: the robot and the cameras are sampled at 10 Hz and synchronised with ROS;
    resampling puts the ground truth on the frame times.

    Examples
    --------
    >>> resample_signal([0.0, 1.0], [0.0, 2.0], [0.25, 1.5]).tolist()
    [0.5, nan]
    """
    stamps = _signal("stamps_s", stamps_s)
    signal = _signal("values", values)
    at = _signal("at_stamps_s", at_stamps_s)
    if stamps.shape[0] < 2:
        raise InputError(f"stamps_s: expected at least 2 samples, got {stamps.shape[0]}")
    if signal.shape != stamps.shape:
        raise InputError(f"values: expected shape {stamps.shape} like stamps_s, got {signal.shape}")
    for name, array in (("stamps_s", stamps), ("values", signal)):
        if not np.isfinite(array).all():
            index = int(np.argmax(~np.isfinite(array)))
            raise InputError(
                f"{name}: expected finite values, got {float(array[index])!r} at sample {index}"
            )
    steps = np.diff(stamps)
    if (steps <= 0).any():
        index = int(np.argmax(steps <= 0)) + 1
        raise InputError(
            f"stamps_s: expected strictly increasing times, got {float(stamps[index])!r} after "
            f"{float(stamps[index - 1])!r} at sample {index}"
        )
    spline = make_interp_spline(stamps, signal, k=1)
    out = np.full(at.shape, np.nan, dtype=np.float64)
    inside = (at >= stamps[0]) & (at <= stamps[-1])
    if inside.any():
        out[inside] = spline(at[inside])
    return out


def normalise_signal(values: ArrayLike) -> NDArray[np.float64]:
    """A signal scaled to ``[0, 1]`` by its minimum and maximum, NaN ignored.

    Parameters
    ----------
    values : array_like, shape (N,)
        Signal values; NaN marks a missing value. Infinite values are refused.

    Returns
    -------
    ndarray, shape (N,), float64
        ``(values - min) / (max - min)``; all zeros (NaN kept) for a constant signal, all
        NaN when every value is NaN.

    Raises
    ------
    InputError
        ``values`` is not one-dimensional or holds an infinite value.

    References
    ----------
    S1 §2.2.2: "All the values obtained were normalised before comparison".

    Examples
    --------
    >>> normalise_signal([2.0, 4.0, np.nan, 3.0]).tolist()
    [0.0, 1.0, nan, 0.5]
    """
    signal = _signal("values", values)
    if np.isinf(signal).any():
        index = int(np.argmax(np.isinf(signal)))
        raise InputError(
            f"values: expected finite numbers or NaN, got {float(signal[index])!r} "
            f"at sample {index}"
        )
    known = ~np.isnan(signal)
    out = np.full(signal.shape, np.nan, dtype=np.float64)
    if not known.any():
        return out
    low = float(signal[known].min())
    span = float(signal[known].max()) - low
    out[known] = (signal[known] - low) / span if span > 0 else 0.0
    return out


@dataclass(frozen=True)
class Correlation:
    """Spearman's rank correlation of an estimate with the ground truth, with lag search.

    Parameters
    ----------
    rho : float
        Spearman's rho at lag 0; NaN when undefined (fewer than 3 pairs, or a constant
        signal).
    p_value : float
        Two-sided p-value of ``rho`` from :func:`scipy.stats.spearmanr`; NaN with it.
    samples : int
        Finite pairs at lag 0.
    best_lag_s : float
        The lag in seconds with the largest ``|rho|``; positive when the estimate lags
        behind the truth. NaN when no lag gives a defined correlation.
    rho_at_best_lag : float
        Spearman's rho at ``best_lag_s``.
    samples_at_best_lag : int
        Finite pairs at ``best_lag_s`` (0 when there is none).

    References
    ----------
    S1 §3: Spearman's correlation; a lag of about 2 s between brightness and z.
    """

    rho: float
    p_value: float
    samples: int
    best_lag_s: float
    rho_at_best_lag: float
    samples_at_best_lag: int

    def to_dict(self) -> dict[str, Any]:
        """``{"rho", "p_value", "samples", "best_lag_s", "rho_at_best_lag",
        "samples_at_best_lag"}``."""
        return {
            "rho": self.rho,
            "p_value": self.p_value,
            "samples": self.samples,
            "best_lag_s": self.best_lag_s,
            "rho_at_best_lag": self.rho_at_best_lag,
            "samples_at_best_lag": self.samples_at_best_lag,
        }


def correlate_signals(
    estimate: ArrayLike,
    truth: ArrayLike,
    *,
    sample_rate_hz: float,
    max_lag_s: float = 3.0,
    min_overlap: float = 0.5,
) -> Correlation:
    """Spearman's correlation of an estimate with the truth, at lag 0 and the best lag.

    Both signals are sampled at the same times (the frame times, ``sample_rate_hz``
    apart). Only pairs where both values are finite count. At every whole-sample lag
    ``k`` in ``[-K, K]``, ``K = floor(max_lag_s * sample_rate_hz)``, ``estimate[t]`` is
    compared with ``truth[t - k]``: a positive lag means the estimate follows the truth
    late, as S1 §3 sees for the pillow's brightness (about 2 s, from the hysteresis of
    the silicone skin). A lag counts when it keeps at least ``min_overlap`` of the
    lag-0 pairs and at least 3 pairs; the best lag has the largest ``rho``, the best
    agreement (the smallest ``|k|`` on a tie, negative first). Not ``|rho|``: an
    oscillating motion anti-correlates with itself half a period away, which is not a
    lag. Negate an estimate that is expected to fall as the truth rises.

    Parameters
    ----------
    estimate, truth : array_like, shape (N,)
        The two signals, NaN where missing. Normalising them first
        (:func:`normalise_signal`) does not change a rank correlation.
    sample_rate_hz : float
        Samples per second, > 0 (S1 §2.2: 10 Hz).
    max_lag_s : float
        Largest lag searched either way, in seconds, >= 0 (*gripsight*: 3 s covers
        S1's 2 s).
    min_overlap : float
        Fraction of the lag-0 pairs a lag must keep, in ``[0, 1]`` (*gripsight*).

    Returns
    -------
    Correlation
        A constant signal or fewer than 3 pairs gives NaN, never a warning.

    Raises
    ------
    InputError
        The signals are not one-dimensional of one length, or a parameter is out of
        range.

    References
    ----------
    S1 §3: Spearman's correlation (robust to non-linearity); the 2 s lag of movement 2.

    Examples
    --------
    >>> c = correlate_signals([1.0, 2.0, 3.0, 4.0], [1.0, 4.0, 9.0, 16.0],
    ...                       sample_rate_hz=10.0, max_lag_s=0.0)
    >>> c.rho, c.samples, c.best_lag_s
    (1.0, 4, 0.0)
    """
    e = _signal("estimate", estimate)
    t = _signal("truth", truth)
    if e.shape != t.shape:
        raise InputError(f"truth: expected shape {e.shape} like estimate, got {t.shape}")
    _check_number("sample_rate_hz", sample_rate_hz, "> 0", lambda v: v > 0)
    _check_number("max_lag_s", max_lag_s, ">= 0", lambda v: v >= 0)
    _check_number("min_overlap", min_overlap, "in [0, 1]", lambda v: 0 <= v <= 1)
    rho, p_value, samples = _spearman(e, t)
    n = e.shape[0]
    max_lag = min(int(math.floor(max_lag_s * sample_rate_hz + _LAG_ROUNDING)), max(n - 1, 0))
    needed = max(_MIN_PAIRS, math.ceil(min_overlap * samples - _LAG_ROUNDING))
    best_lag = 0
    best_rho = math.nan
    best_samples = 0
    found = False
    lags = sorted(range(-max_lag, max_lag + 1), key=lambda k: (abs(k), k))
    for k in lags:
        if k >= 0:
            lag_rho, _, lag_samples = _spearman(e[k:], t[: n - k])
        else:
            lag_rho, _, lag_samples = _spearman(e[:k], t[-k:])
        if lag_samples < needed or math.isnan(lag_rho):
            continue
        if not found or lag_rho > best_rho:
            best_lag, best_rho, best_samples, found = k, lag_rho, lag_samples, True
    return Correlation(
        rho=rho,
        p_value=p_value,
        samples=samples,
        best_lag_s=best_lag / float(sample_rate_hz) if found else math.nan,
        rho_at_best_lag=best_rho,
        samples_at_best_lag=best_samples,
    )


def _spearman(a: NDArray[np.float64], b: NDArray[np.float64]) -> tuple[float, float, int]:
    """Spearman's rho, p-value and pair count over the finite pairs; NaN when undefined."""
    keep = np.isfinite(a) & np.isfinite(b)
    count = int(keep.sum())
    if count < _MIN_PAIRS:
        return math.nan, math.nan, count
    a, b = a[keep], b[keep]
    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return math.nan, math.nan, count
    result = spearmanr(a, b)
    return float(result.statistic), float(result.pvalue), count


def _signal(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(
            f"{name}: expected an array of numbers, got {type(value).__name__}"
        ) from err
    if array.ndim != 1:
        raise InputError(f"{name}: expected shape (N,), got {array.shape}")
    return array


def _check_number(name: str, value: object, expected: str, ok: Callable[[float], bool]) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float | np.floating | np.integer)
        or not math.isfinite(float(value))
        or not ok(float(value))
    ):
        raise InputError(f"{name}: expected a finite number {expected}, got {value!r}")
