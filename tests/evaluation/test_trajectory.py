import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation
from scipy.stats import spearmanr

from gripsight.errors import InputError
from gripsight.evaluation.trajectory import (
    S1_EULER_SEQUENCE,
    S1_FRAME_ROTATION,
    Correlation,
    Trajectory,
    correlate_signals,
    normalise_signal,
    read_trajectory,
    resample_signal,
    trajectory_signals,
    write_trajectory,
)

HEADER = "stamp_s,x_m,y_m,z_m,qx,qy,qz,qw"
IDENTITY_ROW = "0,0,0,1"


def stamps(n: int, rate_hz: float = 10.0) -> NDArray[np.float64]:
    return np.arange(n, dtype=np.float64) / rate_hz


def about_robot_x(angles_deg: NDArray[np.float64]) -> Trajectory:
    quaternions = Rotation.from_euler("x", angles_deg[:, np.newaxis], degrees=True).as_quat()
    return Trajectory(stamps(len(angles_deg)), np.zeros((len(angles_deg), 3)), quaternions)


def random_trajectory(seed: int, n: int = 25) -> Trajectory:
    rng = np.random.default_rng(seed)
    return Trajectory(
        stamps_s=np.cumsum(rng.uniform(0.05, 0.15, n)),
        positions_m=rng.normal(0.0, 0.3, (n, 3)),
        quaternions_xyzw=Rotation.random(n, random_state=seed).as_quat(),
    )


def wrapped_deg(angle_deg: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray((angle_deg + 180.0) % 360.0 - 180.0, dtype=np.float64)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "trajectory.csv"
    path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------- frames


def test_s1_frame_rotation_is_eq_4() -> None:
    expected = Rotation.from_euler("x", 180, degrees=True) * Rotation.from_euler(
        "z", -90, degrees=True
    )
    np.testing.assert_allclose(S1_FRAME_ROTATION, expected.as_matrix(), atol=1e-12)
    assert np.linalg.det(S1_FRAME_ROTATION) == pytest.approx(1.0)
    assert S1_EULER_SEQUENCE == "zxy"


def test_rotation_about_robot_x_is_ry_in_pillow_frame() -> None:
    angles_deg = np.linspace(-12.0, 12.0, 41)  # S1 movement 1: about 12° either way
    signals = trajectory_signals(about_robot_x(angles_deg))
    np.testing.assert_allclose(signals["ry_deg"], angles_deg, atol=1e-9)
    np.testing.assert_allclose(signals["rx_deg"], 0.0, atol=1e-9)
    np.testing.assert_allclose(signals["rz_deg"], 0.0, atol=1e-9)


def test_robot_z_translation_is_negated_tz() -> None:
    n = 30
    z_m = 0.2 + 0.003 * np.sin(np.linspace(0.0, 4.0 * np.pi, n))  # S1 movement 2: ±3 mm
    positions_m = np.column_stack([np.full(n, 0.075), np.full(n, -0.01), z_m])
    quaternions = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    signals = trajectory_signals(Trajectory(stamps(n), positions_m, quaternions))
    np.testing.assert_allclose(signals["tz_m"], -z_m, atol=1e-15)
    np.testing.assert_allclose(signals["ty_m"], 0.075)  # robot x -> pillow y
    np.testing.assert_allclose(signals["tx_m"], -0.01)  # robot y -> pillow x
    np.testing.assert_allclose(signals["rx_deg"], 0.0, atol=1e-12)


def test_orientation_is_conjugated_by_frame_rotation() -> None:
    trajectory = random_trajectory(7)
    signals = trajectory_signals(trajectory)
    rebuilt = Rotation.from_euler(
        "zxy",
        np.column_stack([signals["rz_deg"], signals["rx_deg"], signals["ry_deg"]]),
        degrees=True,
    )
    frame = Rotation.from_matrix(S1_FRAME_ROTATION)
    expected = frame * Rotation.from_quat(trajectory.quaternions_xyzw) * frame.inv()
    np.testing.assert_allclose(rebuilt.as_matrix(), expected.as_matrix(), atol=1e-9)


def test_small_rotations_agree_with_s1_angle_vector_mapping() -> None:
    # S1 applied Eq. 4 to the Euler angle vectors; for small angles that is the same.
    rng = np.random.default_rng(11)
    robot_deg = rng.uniform(-0.5, 0.5, (20, 3))  # zxy order: z, x, y
    quaternions = Rotation.from_euler("zxy", robot_deg, degrees=True).as_quat()
    signals = trajectory_signals(Trajectory(stamps(20), np.zeros((20, 3)), quaternions))
    robot_xyz = robot_deg[:, [1, 2, 0]]
    s1_xyz = robot_xyz @ S1_FRAME_ROTATION.T
    ours = np.column_stack([signals["rx_deg"], signals["ry_deg"], signals["rz_deg"]])
    np.testing.assert_allclose(ours, s1_xyz, atol=1e-2)
    assert np.abs(ours).max() > 0.1


@pytest.mark.parametrize("sequence", ["zxy", "xyz", "ZXY", "YXZ"])
def test_identity_frame_matches_scipy_as_euler(sequence: str) -> None:
    trajectory = random_trajectory(3)
    signals = trajectory_signals(trajectory, euler_sequence=sequence, frame_rotation=np.eye(3))
    direct = Rotation.from_quat(trajectory.quaternions_xyzw).as_euler(sequence, degrees=True)
    for slot, letter in enumerate(sequence.lower()):
        np.testing.assert_allclose(
            wrapped_deg(signals[f"r{letter}_deg"] - direct[:, slot]), 0.0, atol=1e-9
        )
    np.testing.assert_array_equal(signals["tx_m"], trajectory.positions_m[:, 0])
    np.testing.assert_array_equal(signals["tz_m"], trajectory.positions_m[:, 2])


def test_angles_are_unwrapped_across_180() -> None:
    angles_deg = np.linspace(150.0, 215.0, 27)
    signals = trajectory_signals(about_robot_x(angles_deg))
    raw = Rotation.from_quat(about_robot_x(angles_deg).quaternions_xyzw)
    assert np.abs(np.diff(wrapped_deg(raw.as_euler("xyz", degrees=True)[:, 0]))).max() > 300
    np.testing.assert_allclose(signals["ry_deg"], angles_deg, atol=1e-9)
    assert np.abs(np.diff(signals["ry_deg"])).max() < 3.0


def test_signal_keys_and_shapes() -> None:
    signals = trajectory_signals(random_trajectory(5, n=9))
    assert set(signals) == {"rx_deg", "ry_deg", "rz_deg", "tx_m", "ty_m", "tz_m"}
    assert all(v.shape == (9,) and v.dtype == np.float64 for v in signals.values())


@pytest.mark.parametrize("sequence", ["zxz", "zXy", "abc", "zx", "zxyx", ""])
def test_bad_euler_sequence_is_refused(sequence: str) -> None:
    with pytest.raises(InputError, match="euler_sequence: expected three distinct"):
        trajectory_signals(random_trajectory(1), euler_sequence=sequence)


@pytest.mark.parametrize(
    ("matrix", "match"),
    [
        (np.diag([1.0, 1.0, -1.0]), "determinant"),
        (S1_FRAME_ROTATION * -1.0, "determinant"),
        (np.eye(3) * 2.0, "orthonormal"),
        (np.eye(2), r"shape \(3, 3\)"),
    ],
)
def test_improper_frame_rotation_is_refused(matrix: NDArray[np.float64], match: str) -> None:
    with pytest.raises(InputError, match=f"frame_rotation: .*{match}"):
        trajectory_signals(random_trajectory(1), frame_rotation=matrix)


def test_trajectory_validates_shapes_and_values() -> None:
    q = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    with pytest.raises(InputError, match=r"positions_m: expected shape \(3, 3\)"):
        Trajectory(stamps(3), np.zeros((3, 2)), q)
    with pytest.raises(InputError, match=r"quaternions_xyzw: expected shape \(3, 4\)"):
        Trajectory(stamps(3), np.zeros((3, 3)), q[:, :3])
    with pytest.raises(InputError, match="positions_m: expected finite"):
        Trajectory(stamps(3), np.array([[0.0, 0.0, 0.0], [0.0, np.nan, 0.0], [0, 0, 0]]), q)
    with pytest.raises(InputError, match="unsorted or repeated time"):
        Trajectory(np.array([0.0, 0.2, 0.1]), np.zeros((3, 3)), q)
    with pytest.raises(InputError, match="unit quaternions"):
        Trajectory(stamps(3), np.zeros((3, 3)), q * 2.0)
    trajectory = Trajectory(stamps(3), np.zeros((3, 3)), q)
    assert len(trajectory) == 3
    with pytest.raises(ValueError, match="read-only"):
        trajectory.positions_m[0, 0] = 1.0


# --------------------------------------------------------------------------- files


def test_write_read_round_trip(tmp_path: Path) -> None:
    trajectory = random_trajectory(42)
    path = tmp_path / "trajectory.csv"
    write_trajectory(path, trajectory)
    assert path.read_text(encoding="utf-8").splitlines()[0] == HEADER
    back = read_trajectory(path)
    np.testing.assert_array_equal(back.stamps_s, trajectory.stamps_s)
    np.testing.assert_array_equal(back.positions_m, trajectory.positions_m)
    np.testing.assert_array_equal(back.quaternions_xyzw, trajectory.quaternions_xyzw)


def test_read_any_column_order_and_renormalise(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "qw,note,z_m,y_m,x_m,qz,qy,qx,stamp_s\n"
        "1.0005,start,0.3,0.2,0.1,0,0,0,0.0\n"
        "\n"
        "0.7071,,0.3,0.2,0.1,0,0,0.7071,0.1\n",
    )
    trajectory = read_trajectory(path)
    np.testing.assert_array_equal(trajectory.stamps_s, [0.0, 0.1])
    np.testing.assert_array_equal(trajectory.positions_m[0], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(np.linalg.norm(trajectory.quaternions_xyzw, axis=1), 1.0)
    np.testing.assert_allclose(trajectory.quaternions_xyzw[1], [0.5**0.5, 0, 0, 0.5**0.5])


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.csv"
    with pytest.raises(InputError, match=r"nope\.csv: no such trajectory CSV file"):
        read_trajectory(path)


def test_empty_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"trajectory\.csv: .*empty file"):
        read_trajectory(write(tmp_path, "\n\n"))


def test_missing_columns(tmp_path: Path) -> None:
    path = write(tmp_path, "stamp_s,x_m,y_m,z_m,qx,qw\n0,0,0,0,0,1\n0.1,0,0,0,0,1\n")
    with pytest.raises(
        InputError,
        match=r"trajectory\.csv: missing columns qy,qz: .*got stamp_s,x_m,y_m,z_m,qx,qw",
    ):
        read_trajectory(path)


def test_non_numeric_value(tmp_path: Path) -> None:
    path = write(tmp_path, f"{HEADER}\n0,0,0,0,{IDENTITY_ROW}\n0.1,0,abc,0,{IDENTITY_ROW}\n")
    with pytest.raises(
        InputError, match=r"trajectory\.csv: line 3: y_m: expected a number, got 'abc'"
    ):
        read_trajectory(path)


def test_non_finite_value(tmp_path: Path) -> None:
    path = write(tmp_path, f"{HEADER}\n0,0,0,nan,{IDENTITY_ROW}\n0.1,0,0,0,{IDENTITY_ROW}\n")
    with pytest.raises(InputError, match=r"line 2: z_m: expected a finite number, got 'nan'"):
        read_trajectory(path)


def test_short_row(tmp_path: Path) -> None:
    path = write(tmp_path, f"{HEADER}\n0,0,0,0,{IDENTITY_ROW}\n0.1,0,0\n")
    with pytest.raises(InputError, match=r"line 3: expected 8 values like the header, got 3"):
        read_trajectory(path)


def test_unsorted_time(tmp_path: Path) -> None:
    rows = [f"{t},0,0,0,{IDENTITY_ROW}" for t in (0.0, 0.2, 0.1)]
    path = write(tmp_path, HEADER + "\n" + "\n".join(rows) + "\n")
    with pytest.raises(
        InputError,
        match=r"trajectory\.csv: line 4: stamp_s: unsorted or repeated time: "
        r"expected a time after 0\.2 \(line 3\), got 0\.1",
    ):
        read_trajectory(path)


def test_repeated_time(tmp_path: Path) -> None:
    rows = [f"{t},0,0,0,{IDENTITY_ROW}" for t in (0.0, 0.1, 0.1)]
    path = write(tmp_path, HEADER + "\n" + "\n".join(rows) + "\n")
    with pytest.raises(InputError, match=r"line 4: stamp_s: unsorted or repeated time"):
        read_trajectory(path)


def test_non_unit_quaternion(tmp_path: Path) -> None:
    path = write(tmp_path, f"{HEADER}\n0,0,0,0,{IDENTITY_ROW}\n0.1,0,0,0,0,0,0,1.01\n")
    with pytest.raises(
        InputError, match=r"trajectory\.csv: line 3: .*unit quaternion.*got norm 1\.01"
    ):
        read_trajectory(path)
    assert read_trajectory(path, unit_tolerance=0.02).quaternions_xyzw[1, 3] == 1.0


def test_fewer_than_two_rows(tmp_path: Path) -> None:
    path = write(tmp_path, f"{HEADER}\n0,0,0,0,{IDENTITY_ROW}\n")
    with pytest.raises(InputError, match=r"trajectory\.csv: expected at least 2 .*got 1"):
        read_trajectory(path)


# --------------------------------------------------------------------------- resampling


def test_resample_matches_np_interp_and_is_nan_outside() -> None:
    rng = np.random.default_rng(5)
    t_s = np.cumsum(rng.uniform(0.05, 0.15, 40))
    values = rng.normal(size=40)
    at_s = np.sort(rng.uniform(t_s[0] - 0.5, t_s[-1] + 0.5, 200))
    out = resample_signal(t_s, values, at_s)
    inside = (at_s >= t_s[0]) & (at_s <= t_s[-1])
    assert inside.sum() > 100 and (~inside).sum() > 0
    np.testing.assert_allclose(out[inside], np.interp(at_s[inside], t_s, values), atol=1e-12)
    assert np.isnan(out[~inside]).all()
    ends = resample_signal(t_s, values, [t_s[0], t_s[-1]])
    np.testing.assert_allclose(ends, [values[0], values[-1]], atol=1e-12)


def test_resample_refuses_bad_input() -> None:
    with pytest.raises(InputError, match="stamps_s: expected strictly increasing"):
        resample_signal([0.0, 0.0, 1.0], [1.0, 2.0, 3.0], [0.5])
    with pytest.raises(InputError, match=r"values: expected shape \(3,\)"):
        resample_signal([0.0, 0.5, 1.0], [1.0, 2.0], [0.5])
    with pytest.raises(InputError, match="at least 2 samples"):
        resample_signal([0.0], [1.0], [0.0])


# --------------------------------------------------------------------------- normalising


def test_normalise() -> None:
    out = normalise_signal([3.0, -1.0, np.nan, 1.0])
    np.testing.assert_allclose(out, [1.0, 0.0, np.nan, 0.5])
    constant = normalise_signal([2.0, 2.0, np.nan])
    np.testing.assert_array_equal(constant, [0.0, 0.0, np.nan])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(normalise_signal([np.nan, np.nan])).all()
    with pytest.raises(InputError, match="values: expected finite numbers or NaN"):
        normalise_signal([0.0, np.inf])


# --------------------------------------------------------------------------- correlation


def smooth_signal(seed: int, n: int) -> NDArray[np.float64]:
    rng = np.random.default_rng(seed)
    t_s = np.arange(n) / 10.0
    periods_s = np.array([7.3, 11.9, 4.1, 17.0])
    phases = rng.uniform(0.0, 2.0 * np.pi, periods_s.size)
    return np.asarray(np.sin(2.0 * np.pi * t_s[:, None] / periods_s + phases).sum(axis=1))


def test_spearman_equals_scipy() -> None:
    rng = np.random.default_rng(21)
    truth = rng.normal(size=120)
    estimate = truth + rng.normal(scale=0.8, size=120)
    estimate[[4, 50]] = np.nan
    result = correlate_signals(estimate, truth, sample_rate_hz=10.0, max_lag_s=0.0)
    keep = np.isfinite(estimate)
    expected = spearmanr(estimate[keep], truth[keep])
    assert result.rho == pytest.approx(float(expected.statistic), abs=1e-12)
    assert result.p_value == pytest.approx(float(expected.pvalue), rel=1e-9)
    assert result.samples == 118
    assert result.best_lag_s == 0.0 and result.rho_at_best_lag == result.rho


def test_delay_of_two_seconds_is_recovered() -> None:
    # S1 §3: the brightness lags the robot's z by about 2 s (20 samples at 10 Hz).
    n, delay = 300, 20
    base = smooth_signal(2024, n + delay)
    truth = base[delay:]
    estimate = base[:n]  # estimate[t] = truth[t - 20]
    result = correlate_signals(estimate, truth, sample_rate_hz=10.0, max_lag_s=3.0)
    assert result.best_lag_s == 2.0
    assert result.rho_at_best_lag == pytest.approx(1.0)
    assert result.rho_at_best_lag > result.rho + 0.1
    assert result.samples == n and result.samples_at_best_lag == n - delay
    swapped = correlate_signals(truth, estimate, sample_rate_hz=10.0)
    assert swapped.best_lag_s == -2.0
    short = correlate_signals(estimate, truth, sample_rate_hz=10.0, max_lag_s=1.0)
    assert abs(short.best_lag_s) <= 1.0


def test_best_lag_is_agreement_not_anticorrelation() -> None:
    # a sine against itself: half a period away it anti-correlates perfectly; that is no lag
    t_s = np.arange(200) / 10.0
    wave = np.sin(2.0 * np.pi * t_s / 6.0)
    result = correlate_signals(wave, wave, sample_rate_hz=10.0, max_lag_s=3.0)
    assert result.best_lag_s == 0.0 and result.rho_at_best_lag == pytest.approx(1.0)
    flipped = correlate_signals(-wave, wave, sample_rate_hz=10.0, max_lag_s=3.0)
    assert abs(flipped.best_lag_s) == pytest.approx(3.0)


def test_min_overlap_limits_lags() -> None:
    n, delay = 100, 20  # the 2 s lag keeps 80 of the 100 pairs
    base = smooth_signal(8, n + delay)
    estimate, truth = base[:n], base[delay:]
    loose = correlate_signals(estimate, truth, sample_rate_hz=10.0, min_overlap=0.5)
    assert loose.best_lag_s == 2.0 and loose.samples_at_best_lag == 80
    strict = correlate_signals(estimate, truth, sample_rate_hz=10.0, min_overlap=0.85)
    assert strict.samples_at_best_lag >= 85 and strict.best_lag_s < 2.0


def test_monotone_nonlinear_transform_gives_rho_one() -> None:
    truth = smooth_signal(99, 200)
    estimate = np.exp(3.0 * truth) + truth**3
    result = correlate_signals(estimate, truth, sample_rate_hz=10.0)
    assert result.rho == pytest.approx(1.0)
    assert result.best_lag_s == 0.0


def test_undefined_correlation_is_nan_without_warning() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        constant = correlate_signals(np.ones(50), np.arange(50.0), sample_rate_hz=10.0)
        few = correlate_signals(
            [1.0, 2.0, np.nan, 4.0], [1.0, 2.0, 3.0, np.nan], sample_rate_hz=10.0
        )
    assert math.isnan(constant.rho) and math.isnan(constant.p_value)
    assert math.isnan(constant.best_lag_s) and constant.samples_at_best_lag == 0
    assert constant.samples == 50
    assert math.isnan(few.rho) and few.samples == 2


def test_correlate_refuses_bad_input() -> None:
    with pytest.raises(InputError, match=r"truth: expected shape \(3,\) like estimate"):
        correlate_signals([1.0, 2.0, 3.0], [1.0, 2.0], sample_rate_hz=10.0)
    with pytest.raises(InputError, match="sample_rate_hz: expected a finite number > 0"):
        correlate_signals([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], sample_rate_hz=0.0)
    with pytest.raises(InputError, match="max_lag_s: expected a finite number >= 0"):
        correlate_signals([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], sample_rate_hz=10.0, max_lag_s=-1)
    with pytest.raises(InputError, match=r"estimate: expected shape \(N,\)"):
        correlate_signals(np.zeros((3, 2)), np.zeros((3, 2)), sample_rate_hz=10.0)


def test_correlation_to_dict() -> None:
    c = Correlation(0.5, 0.01, 30, 2.0, 0.9, 10)
    assert c.to_dict() == {
        "rho": 0.5,
        "p_value": 0.01,
        "samples": 30,
        "best_lag_s": 2.0,
        "rho_at_best_lag": 0.9,
        "samples_at_best_lag": 10,
    }
