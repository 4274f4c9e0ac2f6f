"""Background removal by depth and by finger closure (S0 §2.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from gripsight.config import BackgroundParams, CalibrationPairs, FingerParams
from gripsight.errors import InputError
from gripsight.frames import GripperState

__all__ = ["remove_background", "FingerModel", "mask_outside_fingers"]


def remove_background(
    depth_m: NDArray[np.float32], *, params: BackgroundParams = BackgroundParams()
) -> NDArray[np.bool_]:
    """Keep the pixels nearer than ``params.max_depth_m``.

    Parameters
    ----------
    depth_m : ndarray, shape (H, W), float32
        Depth in metres, NaN for no reading.
    params : BackgroundParams
        ``max_depth_m`` (S0: 0.30 m) and ``no_reading_as_near``: a RealSense reports no
        reading for pixels nearer than its minimum range, and S0 counts them as near.

    Returns
    -------
    ndarray, shape (H, W), bool
        True where the pixel may belong to the grasped object.

    References
    ----------
    S0 §2.2, "Object Recognition".

    Examples
    --------
    >>> import numpy as np
    >>> d = np.array([[0.2, 0.5, np.nan]], dtype=np.float32)
    >>> remove_background(d).tolist()
    [[True, False, True]]
    """
    if depth_m.ndim != 2:
        raise InputError(f"depth_m: expected shape (H, W), got {depth_m.shape}")
    with np.errstate(invalid="ignore"):
        measured = depth_m > 0  # False for NaN: no reading
        near = measured & (depth_m < params.max_depth_m)
    if params.no_reading_as_near:
        near |= ~measured
    return near


def _spline(pairs: CalibrationPairs, name: str) -> CubicSpline | None:
    if not pairs:
        return None
    arr = np.asarray(pairs, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 2:
        raise InputError(
            f"{name}: expected at least two [closure, x_px] pairs, got {list(map(list, pairs))}"
        )
    if np.any(np.diff(arr[:, 0]) <= 0):
        raise InputError(f"{name}: expected strictly increasing closures, got {arr[:, 0].tolist()}")
    # Two points make a straight line; CubicSpline needs the natural boundary for that.
    return CubicSpline(arr[:, 0], arr[:, 1], bc_type="natural")


@dataclass(frozen=True)
class FingerModel:
    """Maps finger closure to the horizontal pixel position of each finger's contact point.

    Built once from :class:`~gripsight.config.FingerParams` (a cubic spline per finger,
    S0 §2.2); :meth:`positions_px` is then cheap per frame.
    """

    left: CubicSpline | None
    right: CubicSpline | None
    closure_per_kg: float = 0.0

    @classmethod
    def from_params(cls, params: FingerParams) -> FingerModel:
        """Fit the splines of ``params``; an empty calibration leaves that finger out."""
        return cls(
            left=_spline(params.left_closure_to_x_px, "slip.fingers.left_closure_to_x_px"),
            right=_spline(params.right_closure_to_x_px, "slip.fingers.right_closure_to_x_px"),
            closure_per_kg=params.closure_per_kg,
        )

    @property
    def calibrated(self) -> bool:
        """True when at least one finger has a calibration."""
        return self.left is not None or self.right is not None

    def positions_px(self, gripper: GripperState) -> tuple[float | None, float | None]:
        """Contact x of the left and right finger in pixels (None where uncalibrated).

        With ``closure_per_kg`` set and a mass reported, each closure is first reduced by
        ``closure_per_kg * object_mass_kg`` (S0's weight correction).
        """
        correction = 0.0
        if gripper.object_mass_kg is not None:
            correction = self.closure_per_kg * gripper.object_mass_kg
        left = right = None
        if self.left is not None:
            left = float(self.left(np.clip(gripper.left_closure - correction, 0.0, 1.0)))
        if self.right is not None:
            right = float(self.right(np.clip(gripper.right_closure - correction, 0.0, 1.0)))
        return left, right


def mask_outside_fingers(
    mask: NDArray[np.bool_], left_x_px: float | None, right_x_px: float | None
) -> NDArray[np.bool_]:
    """Remove what lies left of the left finger and right of the right finger.

    Parameters
    ----------
    mask : ndarray, shape (H, W), bool
    left_x_px, right_x_px : float or None
        Contact x of each finger in pixels; None leaves that side as it is.

    Returns
    -------
    ndarray, shape (H, W), bool
        A new mask.

    References
    ----------
    S0 §2.2.
    """
    out = mask.copy()
    width = mask.shape[1]
    if left_x_px is not None:
        out[:, : int(np.clip(np.ceil(left_x_px), 0, width))] = False
    if right_x_px is not None:
        out[:, int(np.clip(np.floor(right_x_px) + 1, 0, width)) :] = False
    return out
