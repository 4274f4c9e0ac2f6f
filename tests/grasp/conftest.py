"""Helpers for the grasp tests: small hand-made depth scenes and synthetic head views."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gripsight.synthetic.head import HeadScene, HeadView, render_head_view


def step_depth(
    near_m: float, far_m: float, shape: tuple[int, int] = (20, 30), column: int = 15
) -> NDArray[np.float32]:
    """Depth ``near_m`` left of ``column`` and ``far_m`` from it on."""
    depth = np.full(shape, near_m, dtype=np.float32)
    depth[:, column:] = far_m
    return depth


def view(frame: int = 0, **scene: object) -> HeadView:
    """Frame ``frame`` of a synthetic head-camera scene built from ``scene``."""
    return render_head_view(HeadScene(**scene), frame)  # type: ignore[arg-type]
