"""Rigid registration: seeded motions recovered, scipy agreement, guards, RANSAC, algebra."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gripsight.errors import InputError
from gripsight.motion.registration import (
    RigidMotion,
    estimate_rigid_motion,
    ransac_rigid_motion,
)

METHODS = ["svd", "horn"]


def _random_motion(rng, max_angle_deg=30.0, max_shift_m=0.02):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = np.deg2rad(rng.uniform(0.0, max_angle_deg))
    shift = rng.normal(size=3)
    shift *= rng.uniform(0.0, max_shift_m) / np.linalg.norm(shift)
    return Rotation.from_rotvec(angle * axis).as_matrix(), shift


def _cloud(rng, n, spread_m=0.05):
    return rng.uniform(-spread_m / 2, spread_m / 2, size=(n, 3)) + [0.01, -0.005, 0.02]


def _rotation_error_deg(estimated, truth):
    return np.rad2deg(Rotation.from_matrix(estimated @ truth.T).magnitude())


def _weighted_centred(points, weights):
    return points - (weights / weights.sum()) @ points


@pytest.mark.parametrize("seed", range(20))
def test_matches_scipy_align_vectors_and_recovers_the_motion(seed):
    rng = np.random.default_rng(seed)
    rotation = Rotation.random(random_state=seed).as_matrix()
    translation = rng.uniform(-0.5, 0.5, size=3)
    p = rng.normal(scale=0.05, size=(int(rng.integers(3, 30)), 3))
    q = p @ rotation.T + translation
    reference, _ = Rotation.align_vectors(q - q.mean(axis=0), p - p.mean(axis=0))
    for method in METHODS:
        motion = estimate_rigid_motion(p, q, method=method)
        np.testing.assert_allclose(motion.rotation, reference.as_matrix(), atol=1e-9)
        np.testing.assert_allclose(motion.rotation, rotation, atol=1e-9)
        np.testing.assert_allclose(motion.translation_m, translation, atol=1e-9)
        assert motion.residual_rms_m < 1e-9
        assert motion.points == len(p)
        assert np.linalg.det(motion.rotation) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_zero_weight_outlier_is_ignored(method):
    rng = np.random.default_rng(7)
    rotation, translation = _random_motion(rng)
    p = _cloud(rng, 8)
    q = p @ rotation.T + translation
    q[3] += [0.05, -0.02, 0.03]  # a gross outlier
    weights = np.ones(8)
    weights[3] = 0.0
    motion = estimate_rigid_motion(p, q, method=method, weights=weights)
    np.testing.assert_allclose(motion.rotation, rotation, atol=1e-9)
    np.testing.assert_allclose(motion.translation_m, translation, atol=1e-9)
    assert motion.residual_rms_m < 1e-9
    assert motion.points == 7
    unweighted = estimate_rigid_motion(p, q, method=method)
    assert _rotation_error_deg(unweighted.rotation, rotation) > 0.1


@pytest.mark.parametrize("method", METHODS)
def test_weighted_fit_matches_scipy_with_weights(method):
    rng = np.random.default_rng(11)
    rotation, translation = _random_motion(rng)
    p = _cloud(rng, 12)
    q = p @ rotation.T + translation + rng.normal(scale=1e-3, size=p.shape)
    weights = rng.uniform(0.1, 3.0, size=12)
    reference, _ = Rotation.align_vectors(
        _weighted_centred(q, weights), _weighted_centred(p, weights), weights=weights
    )
    motion = estimate_rigid_motion(p, q, method=method, weights=weights)
    np.testing.assert_allclose(motion.rotation, reference.as_matrix(), atol=1e-9)
    w = weights / weights.sum()
    np.testing.assert_allclose(motion.translation_m, w @ q - motion.rotation @ (w @ p), atol=1e-12)
    residual = np.linalg.norm(motion.apply(p) - q, axis=1)
    assert motion.residual_rms_m == pytest.approx(np.sqrt(w @ residual**2), rel=1e-12)
    # Scaling all weights changes nothing.
    scaled = estimate_rigid_motion(p, q, method=method, weights=10.0 * weights)
    np.testing.assert_allclose(scaled.rotation, motion.rotation, atol=1e-12)


def _naive_svd_rotation(p, q):
    u, _, vt = np.linalg.svd((p - p.mean(axis=0)).T @ (q - q.mean(axis=0)))
    return vt.T @ u.T


def test_reflection_guard_on_a_mirrored_set():
    rng = np.random.default_rng(3)
    p = _cloud(rng, 6)
    q = p * [-1.0, 1.0, 1.0]  # a mirror image: the best orthogonal matrix is a reflection
    assert np.linalg.det(_naive_svd_rotation(p, q)) < 0.0
    reference, _ = Rotation.align_vectors(q - q.mean(axis=0), p - p.mean(axis=0))
    for method in METHODS:
        motion = estimate_rigid_motion(p, q, method=method)
        assert np.linalg.det(motion.rotation) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(motion.rotation, reference.as_matrix(), atol=1e-9)


def test_reflection_guard_on_noisy_nearly_coplanar_points():
    rng = np.random.default_rng(5)
    flipped = 0
    for _ in range(200):
        rotation, translation = _random_motion(rng)
        p = _cloud(rng, 5) * [1.0, 1.0, 1e-4]  # 5 cm by 5 cm by 5 um
        q = p @ rotation.T + translation + rng.normal(scale=5e-4, size=p.shape)
        if np.linalg.det(_naive_svd_rotation(p, q)) < 0.0:
            flipped += 1
        svd = estimate_rigid_motion(p, q, method="svd")
        horn = estimate_rigid_motion(p, q, method="horn")
        assert np.linalg.det(svd.rotation) == pytest.approx(1.0, abs=1e-12)
        assert np.linalg.det(horn.rotation) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(svd.rotation, horn.rotation, atol=1e-9)
    assert flipped > 0  # the guard was needed in some of these cases


@pytest.mark.parametrize("method", METHODS)
def test_identical_point_sets_give_the_identity(method):
    p = _cloud(np.random.default_rng(1), 4)
    motion = estimate_rigid_motion(p, p.copy(), method=method)
    np.testing.assert_allclose(motion.rotation, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(motion.translation_m, np.zeros(3), atol=1e-12)
    assert motion.residual_rms_m < 1e-12


def test_does_not_write_into_its_inputs_and_result_is_read_only():
    p = _cloud(np.random.default_rng(2), 5)
    q = p + 0.01
    weights = np.ones(5)
    before = (p.copy(), q.copy(), weights.copy())
    motion = estimate_rigid_motion(p, q, weights=weights)
    for array, original in zip((p, q, weights), before, strict=True):
        np.testing.assert_array_equal(array, original)
    with pytest.raises(ValueError):
        motion.rotation[0, 0] = 2.0
    with pytest.raises(AttributeError):
        motion.points = 3  # type: ignore[misc]


TRIANGLE = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.04, 0.01]])


@pytest.mark.parametrize(
    ("points_from", "points_to", "weights", "match"),
    [
        (TRIANGLE[:2], TRIANGLE[:2], None, r"points_from: expected at least 3 points, got 2"),
        (
            np.array([[0.0, 0, 0], [0.01, 0.01, 0], [0.03, 0.03, 0]]),
            TRIANGLE,
            None,
            r"points_from: expected at least 3 non-collinear points, got 3 collinear",
        ),
        (
            TRIANGLE,
            np.array([[0.0, 0, 0], [0.0, 0, 0.02], [0.0, 0, 0.05]]),
            None,
            r"points_to: expected at least 3 non-collinear points, got 3 collinear",
        ),
        (
            TRIANGLE[[0, 0, 1, 1]],
            TRIANGLE[[0, 0, 1, 1]],
            None,
            r"points_from: expected at least 3 non-collinear points, got 4 collinear",
        ),
        (
            TRIANGLE[[2, 2, 2]],
            TRIANGLE,
            None,
            r"points_from: expected at least 3 non-collinear points, got 3 coincident",
        ),
        (
            np.vstack([TRIANGLE, [[np.nan, 0.0, 0.0]]]),
            np.vstack([TRIANGLE, [[0.0, 0.0, 0.0]]]),
            None,
            r"points_from: expected finite values, got \[nan, 0.0, 0.0\] in row 3",
        ),
        (
            TRIANGLE,
            np.vstack([TRIANGLE[:2], [[np.inf, 0.0, 0.0]]]),
            None,
            r"points_to: expected finite values, got \[inf, 0.0, 0.0\] in row 2",
        ),
        (TRIANGLE, TRIANGLE[:, :2], None, r"points_to: expected shape \(N, 3\), got \(3, 2\)"),
        (
            TRIANGLE,
            np.vstack([TRIANGLE, TRIANGLE[:1]]),
            None,
            r"points_to: expected shape \(3, 3\) like points_from, got \(4, 3\)",
        ),
        (TRIANGLE, TRIANGLE, [1.0, -1.0, 1.0], r"weights: expected finite values >= 0, got -1"),
        (TRIANGLE, TRIANGLE, [1.0, np.nan, 1.0], r"weights: expected finite values >= 0"),
        (TRIANGLE, TRIANGLE, [1.0, 1.0], r"weights: expected shape \(3,\) like points_from"),
        (TRIANGLE, TRIANGLE, [0.0, 0.0, 0.0], r"weights: expected a positive sum, got 0"),
        (
            TRIANGLE,
            TRIANGLE,
            [1.0, 0.0, 1.0],
            r"points_from: expected at least 3 points with positive weight, got 2",
        ),
    ],
)
def test_bad_inputs_are_refused(points_from, points_to, weights, match):
    for method in METHODS:
        with pytest.raises(InputError, match=match):
            estimate_rigid_motion(points_from, points_to, method=method, weights=weights)


def test_unknown_method_is_refused():
    with pytest.raises(InputError, match=r"method: expected one of \('svd', 'horn'\), got 'qr'"):
        estimate_rigid_motion(TRIANGLE, TRIANGLE, method="qr")  # type: ignore[arg-type]


def _noise_errors(n, noise_m, trials=100, seed=0):
    rng = np.random.default_rng(seed)
    rotation_deg, translation_m = [], []
    for _ in range(trials):
        rotation, translation = _random_motion(rng)
        p = _cloud(rng, n)
        q = p @ rotation.T + translation + rng.normal(scale=noise_m, size=p.shape)
        svd = estimate_rigid_motion(p, q, method="svd")
        horn = estimate_rigid_motion(p, q, method="horn")
        np.testing.assert_allclose(svd.rotation, horn.rotation, atol=1e-9)
        np.testing.assert_allclose(svd.translation_m, horn.translation_m, atol=1e-9)
        rotation_deg.append(_rotation_error_deg(svd.rotation, rotation))
        translation_m.append(np.linalg.norm(svd.translation_m - translation))
    return np.median(rotation_deg), np.median(translation_m)


@pytest.mark.parametrize(("n", "max_deg", "max_m"), [(3, 10.0, 3e-3), (10, 3.0, 1.5e-3)])
def test_error_grows_with_noise_and_solvers_agree(n, max_deg, max_m):
    clean, small, large = (_noise_errors(n, noise) for noise in (0.0, 1e-4, 1e-3))
    assert clean[0] < 1e-9 and clean[1] < 1e-9
    assert clean[0] < small[0] < large[0]
    assert clean[1] < small[1] < large[1]
    # 1 mm of noise on points spread over 5 cm: median a few degrees, about a millimetre.
    assert large[0] < max_deg
    assert large[1] < max_m


def test_more_points_give_smaller_errors():
    three = _noise_errors(3, 1e-3)
    ten = _noise_errors(10, 1e-3)
    assert ten[0] < three[0]
    assert ten[1] < three[1]


@pytest.mark.parametrize("method", METHODS)
def test_ransac_recovers_the_motion_with_30_percent_gross_outliers(method):
    rng = np.random.default_rng(21)
    rotation, translation = _random_motion(rng)
    n = 40
    p = _cloud(rng, n)
    q = p @ rotation.T + translation + rng.normal(scale=1e-4, size=p.shape)
    outliers = rng.choice(n, size=12, replace=False)
    q[outliers] += rng.uniform(0.01, 0.03, size=(12, 3)) * rng.choice([-1.0, 1.0], size=(12, 3))
    motion, inliers = ransac_rigid_motion(p, q, threshold_m=1e-3, method=method, seed=0)
    expected = np.ones(n, dtype=bool)
    expected[outliers] = False
    np.testing.assert_array_equal(inliers, expected)
    assert motion.points == n - 12
    assert _rotation_error_deg(motion.rotation, rotation) < 0.05
    assert np.linalg.norm(motion.translation_m - translation) < 1e-4
    refit = estimate_rigid_motion(p[inliers], q[inliers], method=method)
    np.testing.assert_allclose(motion.rotation, refit.rotation, atol=1e-12)
    assert motion.residual_rms_m == pytest.approx(refit.residual_rms_m, rel=1e-9)
    # The plain least-squares fit is pulled off by the outliers.
    plain = estimate_rigid_motion(p, q, method=method)
    assert np.linalg.norm(plain.translation_m - translation) > 1e-3


def test_ransac_is_reproducible_with_a_seed():
    rng = np.random.default_rng(4)
    rotation, translation = _random_motion(rng)
    p = _cloud(rng, 10)
    q = p @ rotation.T + translation
    q[:3] += 0.02
    first = ransac_rigid_motion(p, q, threshold_m=1e-3, seed=9)
    second = ransac_rigid_motion(p, q, threshold_m=1e-3, seed=9)
    np.testing.assert_array_equal(first[1], second[1])
    np.testing.assert_array_equal(first[0].rotation, second[0].rotation)


def test_ransac_refuses_when_no_motion_has_enough_inliers():
    rng = np.random.default_rng(8)
    p = _cloud(rng, 10)
    q = _cloud(rng, 10)  # no relation between the states
    with pytest.raises(InputError, match=r"no rigid motion agrees with at least 8 of 10 points"):
        ransac_rigid_motion(p, q, threshold_m=1e-4, min_inliers=8)


def test_ransac_refuses_bad_inputs():
    with pytest.raises(InputError, match=r"points_from: expected at least 3 points, got 2"):
        ransac_rigid_motion(TRIANGLE[:2], TRIANGLE[:2], threshold_m=1e-3)
    with pytest.raises(InputError, match=r"threshold_m: expected a finite value > 0, got 0"):
        ransac_rigid_motion(TRIANGLE, TRIANGLE, threshold_m=0.0)
    with pytest.raises(InputError, match=r"min_inliers: expected an integer from 3 to 3, got 4"):
        ransac_rigid_motion(TRIANGLE, TRIANGLE, threshold_m=1e-3, min_inliers=4)
    with pytest.raises(InputError, match=r"iterations: expected an integer >= 1, got 0"):
        ransac_rigid_motion(TRIANGLE, TRIANGLE, threshold_m=1e-3, iterations=0)
    collinear = np.array([[0.0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [0.04, 0, 0]])
    with pytest.raises(InputError, match=r"no rigid motion agrees .* samples were collinear"):
        ransac_rigid_motion(collinear, collinear, threshold_m=1e-3)


def _motion(seed):
    rotation, translation = _random_motion(np.random.default_rng(seed), 180.0, 0.5)
    return RigidMotion(rotation=rotation, translation_m=translation)


def test_composition_and_inverse_follow_matrix_algebra():
    a, b, c = _motion(1), _motion(2), _motion(3)
    np.testing.assert_allclose((a @ b).as_matrix(), a.as_matrix() @ b.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(a.compose(b).as_matrix(), (a @ b).as_matrix(), atol=0.0)
    np.testing.assert_allclose(((a @ b) @ c).as_matrix(), (a @ (b @ c)).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(a.inverse().as_matrix(), np.linalg.inv(a.as_matrix()), atol=1e-12)
    np.testing.assert_allclose((a @ a.inverse()).as_matrix(), np.eye(4), atol=1e-12)
    np.testing.assert_allclose((RigidMotion.identity() @ a).as_matrix(), a.as_matrix(), atol=0.0)
    points = _cloud(np.random.default_rng(4), 6)
    homogeneous = np.hstack([points, np.ones((6, 1))])
    expected = (a.as_matrix() @ b.as_matrix() @ homogeneous.T).T[:, :3]
    np.testing.assert_allclose((a @ b).apply(points), expected, atol=1e-12)
    np.testing.assert_allclose(a.apply(b.apply(points)), expected, atol=1e-12)
    assert np.isnan((a @ b).residual_rms_m) and (a @ b).points == 0


def test_inverse_keeps_the_fit_quality():
    rng = np.random.default_rng(6)
    rotation, translation = _random_motion(rng)
    p = _cloud(rng, 6)
    q = p @ rotation.T + translation + rng.normal(scale=1e-3, size=p.shape)
    forward = estimate_rigid_motion(p, q)
    backward = estimate_rigid_motion(q, p)
    np.testing.assert_allclose(forward.inverse().as_matrix(), backward.as_matrix(), atol=1e-12)
    assert forward.inverse().residual_rms_m == pytest.approx(backward.residual_rms_m, rel=1e-9)
    assert forward.inverse().points == 6


@pytest.mark.parametrize("sequence", ["xyz", "zyx", "XYZ", "ZYX"])
def test_euler_deg_matches_scipy(sequence):
    angles = np.array([12.5, -20.0, 33.0])
    rotation = Rotation.from_euler(sequence, angles, degrees=True).as_matrix()
    motion = RigidMotion(rotation=rotation, translation_m=np.zeros(3))
    np.testing.assert_allclose(motion.euler_deg(sequence), angles, atol=1e-9)
    reference = Rotation.from_matrix(_motion(5).rotation).as_euler(sequence, degrees=True)
    np.testing.assert_allclose(_motion(5).euler_deg(sequence), reference, atol=1e-12)


def test_euler_deg_of_a_fitted_motion_about_x():
    # S3's continuous-track test: 60 mm along X with 60 degrees about X.
    rotation = Rotation.from_euler("x", 60.0, degrees=True).as_matrix()
    p = np.array([[0.0, 0.03, 0.0], [0.0, -0.02, 0.03], [0.0, -0.02, -0.03]])
    q = p @ rotation.T + [0.06, 0.0, 0.0]
    motion = estimate_rigid_motion(p, q, method="horn")
    np.testing.assert_allclose(motion.euler_deg("xyz"), [60.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(motion.translation_m, [0.06, 0.0, 0.0], atol=1e-12)


def test_rigid_motion_refuses_bad_fields():
    with pytest.raises(InputError, match=r"rotation: expected shape \(3, 3\), got \(2, 2\)"):
        RigidMotion(rotation=np.eye(2), translation_m=np.zeros(3))
    with pytest.raises(InputError, match=r"translation_m: expected shape \(3,\), got \(4,\)"):
        RigidMotion(rotation=np.eye(3), translation_m=np.zeros(4))
    with pytest.raises(InputError, match=r"rotation: expected a proper rotation .* det -1"):
        RigidMotion(rotation=np.diag([1.0, 1.0, -1.0]), translation_m=np.zeros(3))
    with pytest.raises(InputError, match=r"rotation: expected a proper rotation"):
        RigidMotion(rotation=2.0 * np.eye(3), translation_m=np.zeros(3))
    with pytest.raises(InputError, match=r"sequence: expected three of x, y, z"):
        RigidMotion.identity().euler_deg("xq")
    with pytest.raises(InputError, match=r"points: expected shape \(N, 3\), got \(3,\)"):
        RigidMotion.identity().apply(np.zeros(3))
