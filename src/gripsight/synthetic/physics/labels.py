"""Labels read from the physics: the object's pose in the palm, slip, its onset, held.

Pure functions over the per-frame poses and contacts a simulation records
(:mod:`gripsight.synthetic.physics.world`), so they are tested without a simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gripsight.errors import InputError

__all__ = ["LabelParams", "TrialLabels", "label_trial"]


@dataclass(frozen=True)
class LabelParams:
    """When the physics counts as slip.

    Parameters
    ----------
    slip_m, slip_deg : float
        The object slips once it has moved more than this far, or turned more than this
        much, relative to the palm since the lift started (2 mm, 2°).
    moving_mps, moving_dps : float
        A frame is labelled ``slipping`` (from the onset on) while the object moves
        relative to the palm faster than this: 5 mm/s or 5°/s.
    """

    slip_m: float = 0.002
    slip_deg: float = 2.0
    moving_mps: float = 0.005
    moving_dps: float = 5.0

    def __post_init__(self) -> None:
        for name in ("slip_m", "slip_deg", "moving_mps", "moving_dps"):
            value = getattr(self, name)
            if not value > 0:
                raise InputError(f"simulate.labels.{name}: expected > 0, got {value}")


@dataclass(frozen=True)
class TrialLabels:
    """What the physics says about one trial, frame by frame.

    Attributes
    ----------
    object2palm : ndarray, shape (N, 4, 4)
        The object's pose in the palm's frame at every frame.
    displacement_m, rotation_deg : ndarray, shape (N,)
        How far it has moved and turned in the palm since the lift started (0 before).
    slipping, held : ndarray, shape (N,), bool
        Per-frame labels: moving in the palm (from the onset on); both fingers touch it.
    lift_frame : int
        The first frame at or after the lift's start.
    slip : bool
        It moved more than :attr:`LabelParams.slip_m` or turned more than
        :attr:`LabelParams.slip_deg` after the lift started.
    onset_frame : int or None
        The first frame at which it had (None without slip).
    held_at_end : bool
    """

    object2palm: NDArray[np.float64]
    displacement_m: NDArray[np.float64]
    rotation_deg: NDArray[np.float64]
    slipping: NDArray[np.bool_]
    held: NDArray[np.bool_]
    lift_frame: int
    slip: bool
    onset_frame: int | None
    held_at_end: bool


def label_trial(
    times_s: NDArray[np.floating],
    palm2world: NDArray[np.floating],
    object2world: NDArray[np.floating],
    finger_contacts: NDArray[np.bool_],
    *,
    lift_start_s: float,
    params: LabelParams | None = None,
) -> TrialLabels:
    """Label a trial from its recorded poses and contacts.

    Parameters
    ----------
    times_s : ndarray, shape (N,)
        Frame times in seconds, increasing.
    palm2world, object2world : ndarray, shape (N, 4, 4)
        Poses of the palm and of the object at each frame.
    finger_contacts : ndarray, shape (N, 2), bool
        Whether the left and the right finger touch the object.
    lift_start_s : float
        When the lift starts; motion before it (the fingers closing) is not slip.
    params : LabelParams, optional

    Returns
    -------
    TrialLabels

    Examples
    --------
    >>> n = 5
    >>> palm = np.repeat(np.eye(4)[None], n, axis=0)
    >>> obj = palm.copy()
    >>> obj[3:, 2, 3] = -0.01   # drops 10 mm at frame 3
    >>> labels = label_trial(np.arange(n) / 30, palm, obj, np.ones((n, 2), bool),
    ...                      lift_start_s=0.04)
    >>> labels.slip, labels.onset_frame
    (True, 3)
    """
    params = params if params is not None else LabelParams()
    times = np.asarray(times_s, dtype=np.float64)
    n = times.shape[0]
    palm = np.asarray(palm2world, dtype=np.float64)
    obj = np.asarray(object2world, dtype=np.float64)
    contacts = np.asarray(finger_contacts, dtype=bool)
    if times.ndim != 1 or n < 2:
        raise InputError(f"times_s: expected shape (N,) with N >= 2, got {times.shape}")
    if np.any(np.diff(times) <= 0):
        raise InputError("times_s: expected strictly increasing times")
    for name, value in (("palm2world", palm), ("object2world", obj)):
        if value.shape != (n, 4, 4):
            raise InputError(f"{name}: expected shape ({n}, 4, 4), got {value.shape}")
    if contacts.shape != (n, 2):
        raise InputError(f"finger_contacts: expected shape ({n}, 2), got {contacts.shape}")

    object2palm = np.linalg.inv(palm) @ obj
    after = np.nonzero(times >= lift_start_s - 1e-9)[0]
    lift_frame = int(after[0]) if after.size else n - 1
    reference = object2palm[lift_frame]
    displacement = np.linalg.norm(object2palm[:, :3, 3] - reference[:3, 3], axis=1)
    relative = Rotation.from_matrix(reference[:3, :3].T @ object2palm[:, :3, :3])
    rotation = np.degrees(relative.magnitude())
    displacement[:lift_frame] = 0.0
    rotation[:lift_frame] = 0.0
    over = (displacement > params.slip_m) | (rotation > params.slip_deg)
    slip = bool(over.any())
    onset = int(np.argmax(over)) if slip else None

    # Motion between consecutive frames, as speeds.
    dt = np.diff(times)
    step_m = np.linalg.norm(np.diff(object2palm[:, :3, 3], axis=0), axis=1)
    steps = Rotation.from_matrix(
        np.einsum("nji,njk->nik", object2palm[:-1, :3, :3], object2palm[1:, :3, :3])
    )
    step_deg = np.degrees(steps.magnitude())
    moving = np.zeros(n, dtype=bool)
    moving[1:] = (step_m / dt > params.moving_mps) | (step_deg / dt > params.moving_dps)
    slipping = np.zeros(n, dtype=bool)
    if onset is not None:
        slipping[onset:] = moving[onset:]
        slipping[onset] = True
    held = contacts[:, 0] & contacts[:, 1]
    return TrialLabels(
        object2palm=object2palm,
        displacement_m=displacement,
        rotation_deg=rotation,
        slipping=slipping,
        held=held,
        lift_frame=lift_frame,
        slip=slip,
        onset_frame=onset,
        held_at_end=bool(held[-1]),
    )
