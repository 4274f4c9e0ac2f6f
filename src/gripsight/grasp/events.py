"""The record the grasp monitor emits, one per frame."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, ClassVar

__all__ = ["GraspEvent"]


@dataclass(frozen=True)
class GraspEvent:
    """The grasp monitor's verdict on one frame.

    Parameters
    ----------
    frame : int
        Frame index in its source.
    stamp_s : float
        Frame time in seconds.
    held : bool
        True when at least ``min_contact_points`` contact points lie between the
        fingers (S2 Algorithm 1). False on a frame that is not valid.
    contact_points : int
        Contact points between the gripper and an object contained between its fingers,
        in pixels (S2 Algorithm 1's ``nContactPoints``). 0 when not valid.
    gripper_pixels : int
        Pixels of the isolated gripper: gripper-coloured and joined to a contour that
        starts at the image bottom. 0 when the frame has no depth.
    valid : bool
        False when the frame cannot be judged; ``reason`` says why.
    reason : str or None
        ``"no depth"``, ``"no depth readings"``, ``"no arm contour"``,
        ``"no gripper pixels"``; None on a valid frame.

    References
    ----------
    S2 §3, Algorithm 1.
    """

    FIELDS: ClassVar[tuple[str, ...]] = (
        "frame",
        "stamp_s",
        "held",
        "contact_points",
        "gripper_pixels",
        "valid",
        "reason",
    )

    frame: int
    stamp_s: float
    held: bool
    contact_points: int
    gripper_pixels: int
    valid: bool
    reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The event as a JSON-ready dict with the keys in :attr:`FIELDS` order."""
        return asdict(self)

    @classmethod
    def invalid(
        cls, frame: int, stamp_s: float, reason: str, *, gripper_pixels: int = 0
    ) -> GraspEvent:
        """A frame that cannot be judged."""
        return cls(frame, stamp_s, False, 0, gripper_pixels, False, reason)
