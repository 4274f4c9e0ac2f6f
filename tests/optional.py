"""Optional parts the tests need: skip with a reason that says what to install.

``pytest.importorskip`` skips only on ``ModuleNotFoundError``; a package that is installed
but whose native library cannot load (pyrealsense2 without libusb) raises a plain
``ImportError``, which pytest turns into a collection error. :func:`require` skips on both
and names what to install.
"""

from __future__ import annotations

import importlib
from types import ModuleType

import pytest

__all__ = ["require"]

#: What to install for each optional module the tests use.
HINTS = {
    "pyrealsense2": "pip install 'gripsight[realsense]'; it needs libusb "
    "(Debian/Ubuntu: apt-get install libusb-1.0-0)",
    "rosbags": "pip install 'gripsight[rosbag]'",
    "rerun": "pip install 'gripsight[rerun]'",
    "optuna": "pip install 'gripsight[tune]'",
    "distributed": "pip install 'gripsight[dask]'",
    "matplotlib": "pip install 'gripsight[report]'",
    "pybullet": "pip install 'gripsight[simulate]'",
}


def require(name: str, *, reason: str | None = None) -> ModuleType:
    """Import module ``name`` or skip the calling test module with what to install."""
    try:
        return importlib.import_module(name)
    except ImportError as err:
        top = name.split(".")[0]
        hint = reason or HINTS.get(top, f"pip install {top}")
        pytest.skip(f"{name} cannot be imported ({err}); {hint}", allow_module_level=True)
