"""Grasp-status monitoring from an RGB-D head camera (S2), one pure function per stage.

Stages, in pipeline order: :mod:`~gripsight.grasp.segment` (RGB to Lab, the gripper's
colour range and its calibration), :mod:`~gripsight.grasp.edges` (depth edges with
missing-depth borders, raw contact points), :mod:`~gripsight.grasp.contacts` (contours
from the image bottom, the isolated gripper, objects between the fingers, contact points)
and :mod:`~gripsight.grasp.monitor`, which joins them (:func:`assess_grasp`,
:class:`GraspMonitor`); :mod:`~gripsight.grasp.draw` makes pictures. Calibration folders
and files are read by :mod:`gripsight.sources.calibration` and written by
:mod:`gripsight.sinks.calibration`.
"""

from __future__ import annotations

from gripsight.events import GraspEvent
from gripsight.grasp.draw import draw_grasp
from gripsight.grasp.monitor import GraspAnalysis, GraspMonitor, GraspStatus, assess_grasp
from gripsight.grasp.segment import SeparationReport, calibrate_lab_range, separation_report

__all__ = [
    "GraspAnalysis",
    "GraspEvent",
    "GraspMonitor",
    "GraspStatus",
    "SeparationReport",
    "assess_grasp",
    "calibrate_lab_range",
    "draw_grasp",
    "separation_report",
]
