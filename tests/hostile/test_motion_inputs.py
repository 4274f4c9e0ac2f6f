"""`gripsight motion` on hostile inputs: one line naming the input, the right exit status,
before any work."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from gripsight.errors import UsageError
from gripsight.motion.plot import check_plot_path

_SENSOR = """[[sensor]]
name = "{name}"
position_m = [{x}, {y}, {z}]
x_axis = [1.0, 0.0, 0.0]
y_axis = [0.0, 0.0, 1.0]
"""
_GOOD = ((0.0, 0.034, 0.012), (0.0, 0.034, -0.012), (0.0, -0.034, 0.0))
_COLLINEAR = ((0.0, 0.0, 0.0), (0.0, 0.01, 0.0), (0.0, 0.02, 0.0))
_COINCIDENT = ((0.0, 0.01, 0.0),) * 3


def _motion(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gripsight", "motion", *args],
        capture_output=True, text=True, timeout=120,
    )


def _write_case(folder: Path, positions: tuple[tuple[float, float, float], ...]) -> tuple[str, str]:
    geometry = folder / "sensors.toml"
    geometry.write_text("".join(
        _SENSOR.format(name=f"s{i}", x=x, y=y, z=z) for i, (x, y, z) in enumerate(positions)
    ))
    readings = folder / "readings.csv"
    rows = "".join(f"1,s{i},0.001,0.0\n" for i in range(len(positions)))
    readings.write_text("state,sensor,dx_m,dy_m\n" + rows)
    return str(readings), str(geometry)


def _one_line(result: subprocess.CompletedProcess[str]) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    assert lines[0].startswith("gripsight: error: ")
    return lines[0]


@pytest.mark.parametrize(
    ("positions", "problem"),
    [(_COLLINEAR, "lie on one line"), (_COINCIDENT, "all the same point")],
)
def test_degenerate_sensor_geometry_is_a_configuration_error(
    tmp_path: Path, positions: tuple[tuple[float, float, float], ...], problem: str
) -> None:
    readings, geometry = _write_case(tmp_path, positions)
    result = _motion(readings, "--geometry", geometry)
    assert result.returncode == 2
    line = _one_line(result)
    assert geometry in line and problem in line and "position_m" in line


def test_two_sensors_are_too_few(tmp_path: Path) -> None:
    readings, geometry = _write_case(tmp_path, _GOOD[:2])
    result = _motion(readings, "--geometry", geometry)
    assert result.returncode == 2
    assert "expected at least 3 sensors" in _one_line(result)


def test_plot_suffix_matplotlib_cannot_write_is_refused_before_any_work(tmp_path: Path) -> None:
    readings, geometry = _write_case(tmp_path, _GOOD)
    out = tmp_path / "track.csv"
    plot = tmp_path / "track.xyz"
    result = _motion(readings, "--geometry", geometry, "--out", str(out), "--plot", str(plot))
    assert result.returncode == 2
    line = _one_line(result)
    assert str(plot) in line and ".xyz" in line and ".png" in line
    assert not out.exists() and not plot.exists()  # nothing was computed or written
    assert result.stdout == ""
    # The same check guards the RGB-D path before the sequence is opened.
    rgbd = _motion("--rgbd", str(tmp_path / "missing"), "--plot", str(plot))
    assert rgbd.returncode == 2 and ".xyz" in _one_line(rgbd)


def test_plot_path_that_is_a_folder_is_refused(tmp_path: Path) -> None:
    readings, geometry = _write_case(tmp_path, _GOOD)
    folder = tmp_path / "pictures.png"
    folder.mkdir()
    result = _motion(readings, "--geometry", geometry, "--plot", str(folder))
    assert result.returncode == 2
    line = _one_line(result)
    assert str(folder) in line and "folder" in line
    assert list(folder.iterdir()) == []


def test_a_good_plot_is_written(tmp_path: Path) -> None:
    readings, geometry = _write_case(tmp_path, _GOOD)
    plot = tmp_path / "track.svg"
    result = _motion(readings, "--geometry", geometry, "--plot", str(plot))
    assert result.returncode == 0, result.stderr
    assert plot.read_text().lstrip().startswith("<?xml")


def test_library_plot_errors_name_no_command_line_flag(tmp_path: Path) -> None:
    for path in (tmp_path / "a.xyz", tmp_path, tmp_path / "noext"):
        with pytest.raises(UsageError) as caught:
            check_plot_path(path)
        assert "--" not in str(caught.value)
    source = Path(check_plot_path.__code__.co_filename).read_text()
    assert "--plot" not in source
