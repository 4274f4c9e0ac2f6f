"""The records detectors emit, one per frame."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, ClassVar

__all__ = ["SlipEvent"]


@dataclass(frozen=True)
class SlipEvent:
    """The slip detector's verdict on one frame.

    Parameters
    ----------
    frame : int
        Frame index in its source.
    stamp_s : float
        Frame time in seconds.
    slip : bool
        True when a temporal layer fired with a non-horizontal direction.
    magnitude_px : float or None
        The majority magnitude (see :class:`~gripsight.slip.voting.Vote`) of the decisive
        layer: the largest among the layers whose direction is not horizontal. ``slip``
        is ``magnitude_px > threshold_px``. None when the frame is not valid.
    direction_deg : float or None
        Mean flow direction of that layer, image coordinates: 0 = +x right, 90 = +y down.
    layer : int or None
        Temporal distance in frames of the layer that fired; None when none fired.
    valid : bool
        False when the frame cannot be judged; ``reason`` says why.
    reason : str or None
        ``"first frame"``, ``"no depth"``, ``"no object pixels"``, ...
    """

    FIELDS: ClassVar[tuple[str, ...]] = (
        "frame",
        "stamp_s",
        "slip",
        "magnitude_px",
        "direction_deg",
        "layer",
        "valid",
        "reason",
    )

    frame: int
    stamp_s: float
    slip: bool
    magnitude_px: float | None
    direction_deg: float | None
    layer: int | None
    valid: bool
    reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The event as a JSON-ready dict with the keys in :attr:`FIELDS` order."""
        return asdict(self)

    @classmethod
    def invalid(cls, frame: int, stamp_s: float, reason: str) -> SlipEvent:
        """A frame that cannot be judged."""
        return cls(frame, stamp_s, False, None, None, None, False, reason)
