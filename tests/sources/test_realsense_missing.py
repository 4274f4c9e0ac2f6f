"""Without pyrealsense2's native libraries, the RealSense commands say what to install."""

from __future__ import annotations

import subprocess
import sys

import pytest


def _pyrealsense2_error() -> ImportError | None:
    try:
        import pyrealsense2  # noqa: F401
    except ImportError as err:
        return err
    return None


ERROR = _pyrealsense2_error()


@pytest.mark.skipif(ERROR is None, reason="pyrealsense2 loads here: nothing is missing")
def test_live_camera_without_pyrealsense2_is_one_line_naming_what_to_install() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "gripsight", "slip", "--realsense", "--quiet"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("gripsight: error: ")
    assert "Traceback" not in proc.stderr
    if isinstance(ERROR, ModuleNotFoundError):
        assert "pip install 'gripsight[realsense]'" in lines[0]
    else:
        assert "libusb" in lines[0] and "apt-get install libusb-1.0-0" in lines[0]
