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

from gripsight.simulate.depth import DepthSensorParams, apply_depth_model
from gripsight.simulate.generate import (
    SimulationParams,
    TrialResult,
    simulate_dataset,
    simulate_trial,
)
from gripsight.simulate.labels import LabelParams, TrialLabels, label_trial
from gripsight.simulate.scenario import TRIAL_KINDS, TrialSpec, draw_trial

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
