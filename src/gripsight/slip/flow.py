"""Dense optical flow between two masked grey frames (S0 §2.3.1–2.3.2)."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.config import FlowParams
from gripsight.errors import InputError

__all__ = ["to_grey", "compute_flow", "endpoint_error"]


def to_grey(colour: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """RGB ``(H, W, 3)`` uint8 to grey ``(H, W)`` uint8."""
    return np.asarray(cv2.cvtColor(colour, cv2.COLOR_RGB2GRAY), dtype=np.uint8)


DIS_PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}


def compute_flow(
    previous: NDArray[np.uint8],
    current: NDArray[np.uint8],
    *,
    params: FlowParams = FlowParams(),
) -> NDArray[np.float32]:
    """Flow that carries ``previous`` onto ``current``.

    Parameters
    ----------
    previous, current : ndarray, shape (H, W), uint8
        Grey frames (already masked, where a mask applies).
    params : FlowParams
        S0 §2.3.1 Farneback values: pyramid scale 0.5, 3 levels, window 15, 3 iterations,
        poly_n 5, poly_sigma 1.2; or ``method="dis"`` with a DIS preset.
        (``params.scale`` is applied by the caller, which resizes the frames.)

    Returns
    -------
    ndarray, shape (H, W, 2), float32
        ``[..., 0]`` = dx, ``[..., 1]`` = dy in pixels: the point at ``(x, y)`` in
        ``previous`` is at ``(x + dx, y + dy)`` in ``current``.

    References
    ----------
    S0 §2.3.1; G. Farnebäck, "Two-frame motion estimation based on polynomial
    expansion", SCIA 2003.
    """
    if previous.shape != current.shape or previous.ndim != 2:
        raise InputError(
            f"current: expected a grey image of shape {previous.shape} like previous, "
            f"got {current.shape}"
        )
    if params.method == "dis":
        dis = cv2.DISOpticalFlow.create(DIS_PRESETS[params.dis_preset])
        flow_out = dis.calc(previous, current, None)  # type: ignore[call-overload]
        return np.asarray(flow_out, dtype=np.float32)
    flow = cv2.calcOpticalFlowFarneback(
        previous,
        current,
        None,
        pyr_scale=params.pyr_scale,
        levels=params.levels,
        winsize=params.winsize_px,
        iterations=params.iterations,
        poly_n=params.poly_n,
        poly_sigma=params.poly_sigma,
        flags=0,
    )
    return np.asarray(flow, dtype=np.float32)


def endpoint_error(
    flow: NDArray[np.float32],
    truth: NDArray[np.float32],
    valid: NDArray[np.bool_] | None = None,
) -> float:
    """Mean end-point error in pixels between ``flow`` and ``truth`` (over ``valid``)."""
    err = np.hypot(flow[..., 0] - truth[..., 0], flow[..., 1] - truth[..., 1])
    if valid is not None:
        err = err[valid]
    return float(err.mean())
