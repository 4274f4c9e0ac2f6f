"""gripsight: is the object in the gripper still held, is it slipping, how does it move.

The package tree is the pipeline: :mod:`gripsight.sources` give
:class:`~gripsight.frames.Frame` objects, detectors such as
:class:`gripsight.slip.SlipDetector` turn them into events
(:mod:`gripsight.events`), and :mod:`gripsight.sinks` write those out.
"""

from __future__ import annotations

from gripsight.config import Config, load_config
from gripsight.errors import ConfigError, GripsightError, InputError, SourceError
from gripsight.events import SlipEvent
from gripsight.frames import Frame, GripperState, Intrinsics
from gripsight.sources import open_source

__version__ = "0.1.0"

__all__ = [
    "Config",
    "ConfigError",
    "Frame",
    "GripperState",
    "GripsightError",
    "InputError",
    "Intrinsics",
    "SlipEvent",
    "SourceError",
    "load_config",
    "open_source",
    "__version__",
]
