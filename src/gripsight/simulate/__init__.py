"""Labelled, physically simulated grasps (PyBullet): ``gripsight simulate``.

- :mod:`~gripsight.simulate.scenario`: what a trial is (object, squeeze, lift,
  distractors), drawn from a seed;
- :mod:`~gripsight.simulate.world`: the PyBullet scene, its physics and its cameras (the
  one module that imports :mod:`pybullet`, from the ``simulate`` extra);
- :mod:`~gripsight.simulate.depth`: the depth-sensor model;
- :mod:`~gripsight.simulate.textures`: generated textures;
- :mod:`~gripsight.simulate.labels`: slip, onset and held, read from the physics;
- :mod:`~gripsight.simulate.generate`: trials written as a dataset in the sequence format.
"""

import importlib
from typing import TYPE_CHECKING, Any

#: Where each public name lives; imported on first use, so that the command line can read
#: ``TRIAL_KINDS`` without loading the physics and the depth model.
_HOMES = {
    "DepthSensorParams": "depth",
    "apply_depth_model": "depth",
    "SimulationParams": "generate",
    "TrialResult": "generate",
    "simulate_dataset": "generate",
    "simulate_trial": "generate",
    "LabelParams": "labels",
    "TrialLabels": "labels",
    "label_trial": "labels",
    "TRIAL_KINDS": "scenario",
    "TrialSpec": "scenario",
    "draw_trial": "scenario",
}

__all__ = [
    "DepthSensorParams",
    "apply_depth_model",
    "SimulationParams",
    "TrialResult",
    "simulate_dataset",
    "simulate_trial",
    "LabelParams",
    "TrialLabels",
    "label_trial",
    "TRIAL_KINDS",
    "TrialSpec",
    "draw_trial",
]

if TYPE_CHECKING:
    from gripsight.simulate.depth import DepthSensorParams, apply_depth_model
    from gripsight.simulate.generate import (
        SimulationParams,
        TrialResult,
        simulate_dataset,
        simulate_trial,
    )
    from gripsight.simulate.labels import LabelParams, TrialLabels, label_trial
    from gripsight.simulate.scenario import TRIAL_KINDS, TrialSpec, draw_trial


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module 'gripsight.simulate' has no attribute {name!r}")
    return getattr(importlib.import_module(f"gripsight.simulate.{_HOMES[name]}"), name)
