"""The data that flows through gripsight: shapes, dtypes and units in one place.

Conventions used everywhere in the package:

- colour images are ``(H, W, 3)`` ``uint8`` in **RGB** order (OpenCV's BGR is converted
  where frames enter and leave);
- depth images are ``(H, W)`` ``float32`` in **metres**, ``NaN`` where the camera has no
  reading; ``None`` when the camera has no depth at all;
- optical flow is ``(H, W, 2)`` ``float32`` in pixels, ``[..., 0]`` = dx (right),
  ``[..., 1]`` = dy (down);
- image angles are in degrees, 0 = +x (right), 90 = +y (down);
- finger closure is in ``[0, 1]``: 0 fully open, 1 fully closed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from gripsight.errors import InputError

__all__ = [
    "CameraPlacement",
    "Intrinsics",
    "GripperState",
    "Frame",
    "ColourImage",
    "DepthImage",
]

ColourImage = NDArray[np.uint8]
DepthImage = NDArray[np.float32]

#: ``eye-in-hand``: camera fixed to the gripper (a wrist camera); ``external``: camera fixed
#: to the robot's head or the room, so the gripper moves in the image.
CameraPlacement = Literal["eye-in-hand", "external"]


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera intrinsics in pixels.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point in pixels.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise InputError(
                f"intrinsics: expected positive width and height, got {self.width}x{self.height}"
            )
        if self.fx <= 0 or self.fy <= 0:
            raise InputError(
                f"intrinsics: expected positive fx and fy, got fx={self.fx}, fy={self.fy}"
            )


@dataclass(frozen=True)
class GripperState:
    """What the gripper reports at one frame.

    Parameters
    ----------
    left_closure, right_closure : float
        Closure of each finger in ``[0, 1]`` (0 open, 1 closed).
    object_mass_kg : float or None
        Estimated mass of the held object, when the robot reports one (S0 §2.2 uses it to
        correct the closure readout for grasp force).
    """

    left_closure: float
    right_closure: float
    object_mass_kg: float | None = None

    @property
    def closure(self) -> float:
        """The mean of the two fingers' closures, in ``[0, 1]`` (1 closed)."""
        return 0.5 * (self.left_closure + self.right_closure)

    def __post_init__(self) -> None:
        for name in ("left_closure", "right_closure"):
            value = getattr(self, name)
            if not (0.0 <= value <= 1.0):
                raise InputError(f"gripper: expected {name} in [0, 1], got {value}")
        if self.object_mass_kg is not None and self.object_mass_kg < 0:
            raise InputError(
                f"gripper: expected object_mass_kg >= 0, got {self.object_mass_kg}"
            )


@dataclass(frozen=True, eq=False)
class Frame:
    """One camera frame with everything known at its time.

    Parameters
    ----------
    colour : ndarray, shape (H, W, 3), uint8
        Colour image in RGB order.
    depth : ndarray, shape (H, W), float32, or None
        Depth in metres, NaN where there is no reading; None when the camera has no depth.
    stamp_s : float
        Time of the frame in seconds (from the start of the recording or an epoch).
    index : int
        Frame number within its source, from 0.
    gripper : GripperState or None
        Gripper readings at this frame, when known.
    """

    colour: ColourImage
    depth: DepthImage | None
    stamp_s: float
    index: int
    gripper: GripperState | None = None
    labels: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        colour = self.colour
        if not isinstance(colour, np.ndarray) or colour.dtype != np.uint8:
            got = getattr(colour, "dtype", type(colour).__name__)
            raise InputError(f"colour: expected uint8 array, got {got}")
        if colour.ndim != 3 or colour.shape[2] != 3:
            raise InputError(f"colour: expected shape (H, W, 3), got {colour.shape}")
        depth = self.depth
        if depth is not None:
            if not isinstance(depth, np.ndarray) or depth.dtype != np.float32:
                got = getattr(depth, "dtype", type(depth).__name__)
                raise InputError(f"depth: expected float32 array in metres, got {got}")
            if depth.shape != colour.shape[:2]:
                raise InputError(
                    f"depth: expected shape {colour.shape[:2]} like colour, got {depth.shape}"
                )

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return int(self.colour.shape[0])

    @property
    def width(self) -> int:
        """Image width in pixels."""
        return int(self.colour.shape[1])
