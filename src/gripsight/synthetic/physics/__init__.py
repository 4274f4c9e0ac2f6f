"""Labelled, physically simulated grasps (PyBullet): ``gripsight simulate``.

- :mod:`~gripsight.synthetic.physics.scenario`: what a trial is (object, squeeze, lift,
  distractors), drawn from a seed;
- :mod:`~gripsight.synthetic.physics.world`: the PyBullet scene, its physics and its cameras (the
  one module that imports :mod:`pybullet`, from the ``simulate`` extra);
- :mod:`~gripsight.synthetic.physics.depth`: the depth-sensor model;
- :mod:`~gripsight.synthetic.physics.textures`: generated textures;
- :mod:`~gripsight.synthetic.physics.labels`: slip, onset and held, read from the physics;
- :mod:`~gripsight.synthetic.physics.worlds`: the randomised looks of worlds A and B;
- :mod:`~gripsight.synthetic.physics.generate`: trials written as a dataset in the sequence format.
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
    "WORLD_NAMES": "scenario",
    "TrialLook": "worlds",
    "draw_look": "worlds",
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
    "WORLD_NAMES",
    "TrialLook",
    "draw_look",
]

if TYPE_CHECKING:
    from gripsight.synthetic.physics.depth import DepthSensorParams, apply_depth_model
    from gripsight.synthetic.physics.generate import (
        SimulationParams,
        TrialResult,
        simulate_dataset,
        simulate_trial,
    )
    from gripsight.synthetic.physics.labels import LabelParams, TrialLabels, label_trial
    from gripsight.synthetic.physics.scenario import (
        TRIAL_KINDS,
        WORLD_NAMES,
        TrialSpec,
        draw_trial,
    )
    from gripsight.synthetic.physics.worlds import TrialLook, draw_look


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module 'gripsight.synthetic.physics' has no attribute {name!r}")
    return getattr(importlib.import_module(f"gripsight.synthetic.physics.{_HOMES[name]}"), name)
