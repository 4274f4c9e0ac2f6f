"""Generated scenes with exact ground truth, like ``skimage.data``: for tests, examples,
benchmarks and the demo, never for choosing defaults.

Procedural scenes, each a frame source through the one adapter
:class:`~gripsight.synthetic.source.SceneSource`:

- :mod:`~gripsight.synthetic.grasp`: a wrist camera's RGB-D grasp with known slip
  (``demo_scene()`` is the built-in sample of ``gripsight demo``);
- :mod:`~gripsight.synthetic.head`: a head camera watching the gripper, with ``held``;
- :mod:`~gripsight.synthetic.tactile`: pin arrays and TacTip-like skins with a known
  displacement and a robot trajectory;
- :mod:`~gripsight.synthetic.rigid`: a textured plate under a known rigid motion.

Physically simulated grasps (PyBullet) are :mod:`gripsight.synthetic.physics`, written to disk in
the sequence format by ``gripsight simulate``.
"""

from gripsight.synthetic.source import SceneSource

__all__ = ["SceneSource"]
