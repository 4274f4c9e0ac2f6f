"""Synthetic pin arrays with exactly known motion, for the tactile tests."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from gripsight.frames import Frame
from gripsight.synthetic.tactile import (
    move_points,
    pin_centres,
    render_pin_array,
    rigid_affine,
)

SIZE = (240, 320)
CENTRE = (159.5, 119.5)


def pins(**kwargs: float) -> NDArray[np.float64]:
    return pin_centres(size_px=SIZE, pitch_px=20.0, margin_px=10.0, **kwargs)


def render(
    points: NDArray[np.float64],
    *,
    marker: str = "bright",
    noise: float = 1.0,
    seed: int = 0,
    gain: float = 1.0,
) -> NDArray[np.uint8]:
    return render_pin_array(
        points,
        size_px=SIZE,
        radius_px=4.0,
        marker=marker,  # type: ignore[arg-type]
        noise_std=noise,
        seed=seed,
        brightness_gain=gain,
    )


def frame(image: NDArray[np.uint8], index: int, fps: float = 10.0) -> Frame:
    return Frame(image, None, index / fps, index)


def motion_frames(
    affines: list[NDArray[np.float64]], *, marker: str = "bright", noise: float = 1.0
) -> list[Frame]:
    """One frame per affine of the pin centres (the first is the reference)."""
    base = pins()
    return [
        frame(render(move_points(base, a), marker=marker, noise=noise, seed=i), i)
        for i, a in enumerate(affines)
    ]


@pytest.fixture
def affine():  # noqa: ANN201 - a helper handed to tests
    def make(dx: float = 0.0, dy: float = 0.0, angle: float = 0.0) -> NDArray[np.float64]:
        return rigid_affine(dx_px=dx, dy_px=dy, angle_deg=angle, centre_xy=CENTRE)

    return make
