"""gripsight: is the object in the gripper still held, is it slipping, how does it move."""

from __future__ import annotations

__version__ = "0.1.0"
