"""Slip detection from an RGB-D camera (S0), one pure function per stage.

Stages, in pipeline order: :mod:`~gripsight.slip.background` (depth and finger masks),
:mod:`~gripsight.slip.masks` (morphology, ellipse), :mod:`~gripsight.slip.flow`
(Farneback), :mod:`~gripsight.slip.voting` (majority vote, direction),
:mod:`~gripsight.slip.temporal` (Butterworth), :mod:`~gripsight.slip.stabilise`
(external cameras), and :mod:`~gripsight.slip.detector` which joins them.
"""

from __future__ import annotations

from gripsight.slip.detector import SlipAnalysis, SlipDetector, analyse_layer, find_object

__all__ = ["SlipAnalysis", "SlipDetector", "analyse_layer", "find_object"]
