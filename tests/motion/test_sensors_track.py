"""Slip-sensor geometry, readings and the S3 track, from simulated sensor readings."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gripsight.config import ConfigError, MotionParams
from gripsight.errors import InputError
from gripsight.motion.sensors import SlipSensor, calibrate_scales, simulate_readings
from gripsight.motion.track import compose_track, sensor_track, state_motion, track_rows
from gripsight.sinks.sensors import write_geometry, write_readings
from gripsight.sources.sensors import read_calibration_run, read_geometry, read_readings

PAPER = MotionParams(refine=False)


def gripper_sensors(scale: tuple[float, float] = (1.0, 1.0)) -> tuple[SlipSensor, ...]:
    """A parallel gripper: two sensors on the left finger, one on the right (S3 Fig. 6)."""
    x, z = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    return (
        SlipSensor.make("left_top", (0.0, 0.034, 0.012), x, z, scale),
        SlipSensor.make("left_bottom", (0.0, 0.034, -0.012), x, z, scale),
        SlipSensor.make("right", (0.0, -0.034, 0.0), x, z, scale),
    )


def s3_scenario(states: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """S3's continuous track: 60 mm along X while turning 60 deg about X, in equal steps."""
    step_r = Rotation.from_euler("x", 60.0 / states, degrees=True).as_matrix()
    step_t = np.array([0.060 / states, 0.0, 0.0])
    return [step_r] * states, [step_t] * states


def test_geometry_round_trip_and_errors(tmp_path: Path) -> None:
    sensors = gripper_sensors((1.1, 0.9))
    write_geometry(tmp_path / "s.toml", sensors)
    back = read_geometry(tmp_path / "s.toml")
    assert [s.name for s in back] == ["left_top", "left_bottom", "right"]
    assert np.allclose(back[0].scale, [1.1, 0.9]) and np.allclose(
        back[2].position_m, [0, -0.034, 0]
    )
    (tmp_path / "bad.toml").write_text(
        '[[sensor]]\nname = "a"\nposition_m = [0, 0, 0]\nx_axis = [1, 0, 0]\ny_axis = [1, 0, 0]\n'
    )
    with pytest.raises(ConfigError, match="perpendicular"):
        read_geometry(tmp_path / "bad.toml")
    (tmp_path / "bad.toml").write_text('[[sensor]]\nname = "a"\nx_axis = [1, 0, 0]\n')
    with pytest.raises(ConfigError, match="missing position_m, y_axis"):
        read_geometry(tmp_path / "bad.toml")
    (tmp_path / "bad.toml").write_text('title = "x"\n')
    with pytest.raises(ConfigError, match="unknown key title"):
        read_geometry(tmp_path / "bad.toml")
    with pytest.raises(ConfigError, match="unit vector"):
        SlipSensor.make("b", (0, 0, 0), (2, 0, 0), (0, 1, 0))


def test_both_reading_forms_agree(tmp_path: Path) -> None:
    sensors = gripper_sensors()
    (tmp_path / "xy.csv").write_text(
        "state,sensor,dx_m,dy_m\n1,left_top,0.001,0.002\n1,left_bottom,0.001,-0.001\n"
        "1,right,0.0,0.003\n"
    )
    lines = ["state,sensor,displacement_m,direction_deg"]
    for name, (dx, dy) in (
        ("left_top", (0.001, 0.002)),
        ("left_bottom", (0.001, -0.001)),
        ("right", (0.0, 0.003)),
    ):
        lines.append(
            f"1,{name},{float(np.hypot(dx, dy))!r},{float(np.degrees(np.arctan2(dy, dx)))!r}"
        )
    (tmp_path / "polar.csv").write_text("\n".join(lines) + "\n")
    a = read_readings(tmp_path / "xy.csv", sensors)
    b = read_readings(tmp_path / "polar.csv", sensors)
    assert a.shape == (1, 3, 2) and np.allclose(a, b, atol=1e-15)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("state,sensor,dx\n1,right,0\n", "expected columns"),
        ("state,sensor,dx_m,dy_m\n1,thumb,0,0\n", "not in the geometry .known: left_top"),
        ("state,sensor,dx_m,dy_m\n0,right,0,0\n", "whole number >= 1"),
        ("state,sensor,dx_m,dy_m\n1,right,a,0\n", "line 2: dx_m: expected a number"),
        ("state,sensor,dx_m,dy_m\n1,right,0,0\n1,right,0,0\n", "given twice"),
        ("state,sensor,dx_m,dy_m\n1,right,0,0\n", "missing left_top, left_bottom"),
    ],
)
def test_bad_readings_are_refused(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "r.csv").write_text(text)
    with pytest.raises(InputError, match=match):
        read_readings(tmp_path / "r.csv", gripper_sensors())


def test_no_slip_gives_the_identity() -> None:
    sensors = gripper_sensors()
    for params in (PAPER, MotionParams()):
        motion = state_motion(sensors, np.zeros((3, 2)), params=params)
        assert np.allclose(motion.rotation, np.eye(3)) and np.allclose(motion.translation_m, 0)


def test_in_plane_motion_is_exact_for_both_solvers() -> None:
    # a slide along x and z with a turn about the finger normal (y): nothing leaves the
    # sensors' planes, so S3's registration is exact too
    sensors = gripper_sensors()
    rotation = Rotation.from_euler("y", 3.0, degrees=True).as_matrix()
    t = np.array([0.002, 0.0, -0.001])
    readings = simulate_readings(sensors, [rotation], [t])[0]
    for method in ("svd", "horn"):
        for refine in (False, True):
            motion = state_motion(
                sensors, readings, params=MotionParams(method=method, refine=refine)
            )
            assert np.allclose(motion.rotation, rotation, atol=1e-3 if not refine else 1e-9)
            assert np.allclose(motion.translation_m, t, atol=1e-4 if not refine else 1e-9)


@pytest.mark.parametrize("states", [30, 60])
def test_s3_continuous_track_within_s3_error(states: int) -> None:
    sensors = gripper_sensors()
    rotations, translations = s3_scenario(states)
    readings = simulate_readings(sensors, rotations, translations)
    steps, poses = sensor_track(sensors, readings)
    last = track_rows(poses, steps)[-1]
    # S3: relative errors below 4.5 % for rotation and translation; the refined solve of
    # the sensors' own model is exact on ideal readings
    assert abs(last.rx_deg - 60.0) < 1e-6 and abs(last.tx_m - 0.060) < 1e-9
    assert abs(last.ry_deg) < 1e-6 and abs(last.rz_deg) < 1e-6


@pytest.mark.parametrize("states", [30, 60])
def test_s3_registration_alone_underestimates_turns_out_of_the_sensor_planes(states: int) -> None:
    # S3's registration counts the unseen motion along the fingers' normals as 0. Turning
    # about x moves the contacts along y (the normal) by z sin(theta), so the fitted turn
    # shrinks, whatever the step size: measured 54.85 deg of 60 here (-8.6 %), against
    # sum(y^2) / (sum(y^2) + sum(z^2)) = 0.923 to first order; the translation is right.
    sensors = gripper_sensors()
    rotations, translations = s3_scenario(states)
    readings = simulate_readings(sensors, rotations, translations)
    last = track_rows(*reversed(sensor_track(sensors, readings, params=PAPER)))[-1]
    p = np.stack([s.position_m for s in sensors])
    shrink = (p[:, 1] ** 2).sum() / ((p[:, 1] ** 2).sum() + (p[:, 2] ** 2).sum())
    assert 0.85 < last.rx_deg / 60.0 < shrink + 0.01
    assert abs(last.tx_m - 0.060) / 0.060 < 0.045


def test_s3_track_with_noisy_readings() -> None:
    rng = np.random.default_rng(3)
    sensors = gripper_sensors()
    rotations, translations = s3_scenario(30)
    clean = simulate_readings(sensors, rotations, translations)
    noisy = clean + rng.normal(scale=2e-5, size=clean.shape)  # 0.02 mm per reading
    steps, poses = sensor_track(sensors, noisy)
    last = track_rows(poses, steps)[-1]
    assert abs(last.rx_deg - 60.0) / 60.0 < 0.045
    assert abs(last.tx_m - 0.060) / 0.060 < 0.045
    assert all(r.residual_m < 1e-4 for r in track_rows(poses, steps))


def test_track_rows_name_angles_by_axis() -> None:
    rotation = Rotation.from_euler("xyz", [10.0, 20.0, 30.0], degrees=True).as_matrix()
    from gripsight.motion.registration import RigidMotion

    step = RigidMotion(
        rotation=rotation, translation_m=np.array([0.01, 0.02, 0.03]), residual_rms_m=0.0, points=3
    )
    poses = compose_track([step])
    xyz = track_rows(poses, [step], euler_sequence="xyz")[1]
    assert (xyz.rx_deg, xyz.ry_deg, xyz.rz_deg) == pytest.approx((10.0, 20.0, 30.0))
    zyx = track_rows(poses, [step], euler_sequence="ZYX")[1]
    expected = Rotation.from_matrix(rotation).as_euler("ZYX", degrees=True)
    assert (zyx.rz_deg, zyx.ry_deg, zyx.rx_deg) == pytest.approx(tuple(expected))
    assert track_rows(poses, [step])[0].residual_m == 0.0
    with pytest.raises(InputError, match="three different axes"):
        track_rows(poses, [step], euler_sequence="zxz")


def test_calibration_recovers_scale_factors(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    sensors = gripper_sensors()
    true_gain = {"left_top": (0.9, 1.2), "left_bottom": (1.05, 0.95), "right": (1.1, 1.0)}
    lines = ["sensor,known_dx_m,known_dy_m,dx_m,dy_m"]
    for _ in range(5):  # S3 repeats each calibration move five times
        for known in ((0.005, 0.0), (0.0, 0.005), (0.010, 0.0), (0.0, 0.010)):
            for name, (gx, gy) in true_gain.items():
                read = (
                    known[0] * gx + rng.normal(scale=1e-5),
                    known[1] * gy + rng.normal(scale=1e-5),
                )
                lines.append(f"{name},{known[0]},{known[1]},{read[0]!r},{read[1]!r}")
    (tmp_path / "run.csv").write_text("\n".join(lines) + "\n")
    calibrated, report = calibrate_scales(
        sensors, read_calibration_run(tmp_path / "run.csv", sensors)
    )
    for sensor in calibrated:
        gx, gy = true_gain[sensor.name]
        assert sensor.scale == pytest.approx((1 / gx, 1 / gy), rel=0.01)
        assert report[sensor.name]["rms_error_after_m"] < report[sensor.name]["rms_error_before_m"]
    # calibrated readings of a simulated motion give the motion back
    raw_sensors = tuple(
        SlipSensor.make(s.name, s.position_m, s.x_axis, s.y_axis, (1 / g[0], 1 / g[1]))
        for s, g in zip(sensors, true_gain.values(), strict=True)
    )
    rotations, translations = s3_scenario(10)
    raw = simulate_readings(raw_sensors, rotations, translations)  # what the sensors report
    write_readings(tmp_path / "r.csv", sensors, raw)
    readings = read_readings(tmp_path / "r.csv", calibrated)
    last = track_rows(*reversed(sensor_track(calibrated, readings)))[-1]
    assert last.tx_m == pytest.approx(0.060, rel=0.02) and last.rx_deg == pytest.approx(
        60, rel=0.02
    )


def gripsight(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gripsight", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_motion_command(tmp_path: Path) -> None:
    sensors = gripper_sensors()
    write_geometry(tmp_path / "sensors.toml", sensors)
    rotations, translations = s3_scenario(20)
    write_readings(
        tmp_path / "readings.csv", sensors, simulate_readings(sensors, rotations, translations)
    )
    result = gripsight(
        "motion",
        tmp_path / "readings.csv",
        "--geometry",
        tmp_path / "sensors.toml",
        "--out",
        tmp_path / "track.csv",
        "--plot",
        tmp_path / "track.png",
    )
    assert result.returncode == 0, result.stderr
    header, *rows = (tmp_path / "track.csv").read_text().splitlines()
    assert header == "state,rx_deg,ry_deg,rz_deg,tx_m,ty_m,tz_m,residual_m"
    assert len(rows) == 21 and rows[0].startswith("0,0,0,0,0,0,0,0")
    last = [float(v) for v in rows[-1].split(",")]
    assert last[1] == pytest.approx(60.0, abs=1e-4) and last[4] == pytest.approx(0.060, abs=1e-7)
    assert (tmp_path / "track.png").stat().st_size > 10_000
    paper = gripsight(
        "motion",
        tmp_path / "readings.csv",
        "--geometry",
        tmp_path / "sensors.toml",
        "--out",
        tmp_path / "paper.csv",
        "--paper",
        "--method",
        "horn",
    )
    assert paper.returncode == 0, paper.stderr
    paper_last = [
        float(v) for v in (tmp_path / "paper.csv").read_text().splitlines()[-1].split(",")
    ]
    assert 0.85 * 60 < paper_last[1] < 0.93 * 60  # S3 as written: the bias shown above
    missing = gripsight("motion", tmp_path / "readings.csv")
    assert missing.returncode == 2 and "--geometry" in missing.stderr
    unknown = tmp_path / "u.csv"
    unknown.write_text("state,sensor,dx_m,dy_m\n1,thumb,0,0\n")
    bad = gripsight("motion", unknown, "--geometry", tmp_path / "sensors.toml")
    assert bad.returncode == 1 and "known: left_top, left_bottom, right" in bad.stderr


def test_motion_calibrate_command(tmp_path: Path) -> None:
    sensors = gripper_sensors()
    write_geometry(tmp_path / "sensors.toml", sensors)
    lines = ["sensor,known_dx_m,known_dy_m,dx_m,dy_m"]
    for known in ((0.005, 0.0), (0.0, 0.005)):
        for s in sensors:
            lines.append(f"{s.name},{known[0]},{known[1]},{known[0] * 0.8},{known[1] * 1.25}")
    (tmp_path / "run.csv").write_text("\n".join(lines) + "\n")
    result = gripsight(
        "motion",
        "calibrate",
        tmp_path / "run.csv",
        "--geometry",
        tmp_path / "sensors.toml",
        "-o",
        tmp_path / "calibrated.toml",
    )
    assert result.returncode == 0, result.stderr
    assert "scale x 1.2500  y 0.8000" in result.stdout
    calibrated = read_geometry(tmp_path / "calibrated.toml")
    assert all(s.scale == pytest.approx((1.25, 0.8)) for s in calibrated)
    usage = gripsight("motion", "calibrate", tmp_path / "run.csv")
    assert usage.returncode == 2 and "motion calibrate: expected" in usage.stderr
