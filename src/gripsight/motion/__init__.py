"""Rigid in-hand motion (S3): registration, slip sensors, tracks, and the RGB-D path.

``registration`` (SVD and Horn's unit quaternion, RANSAC), ``sensors`` (geometry,
readings, calibration), ``track`` (state-to-state motions and the continuous track),
``vision`` (the object's motion from an RGB-D camera), ``plot``.
"""

from gripsight.motion.registration import RigidMotion, estimate_rigid_motion, ransac_rigid_motion

__all__ = ["RigidMotion", "estimate_rigid_motion", "ransac_rigid_motion"]
