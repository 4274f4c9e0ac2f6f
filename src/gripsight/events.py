"""The records detectors emit, one per frame."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, ClassVar, Literal

__all__ = [
    "SlipEvent",
    "GraspEvent",
    "GraspState",
    "WatchEvent",
    "TactileMethod",
    "TACTILE_METHODS",
    "TactileEvent",
]


@dataclass(frozen=True, kw_only=True)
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
    displacement_mm : float or None
        The wrist-camera detector's score (``slip.method = "reference"``): how far the
        object has moved against the gripper since the grasp settled, in millimetres
        (``slip`` is ``displacement_mm > slip.reference.threshold_mm``). None for S0's
        temporal layers and on a frame that is not valid.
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
        "displacement_mm",
    )

    frame: int
    stamp_s: float
    slip: bool
    magnitude_px: float | None
    direction_deg: float | None
    layer: int | None
    valid: bool
    reason: str | None = None
    displacement_mm: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The event as a JSON-ready dict with the keys in :attr:`FIELDS` order."""
        return asdict(self)

    @classmethod
    def invalid(cls, frame: int, stamp_s: float, reason: str) -> SlipEvent:
        """A frame that cannot be judged."""
        return cls(
            frame=frame,
            stamp_s=stamp_s,
            slip=False,
            magnitude_px=None,
            direction_deg=None,
            layer=None,
            valid=False,
            reason=reason,
        )


@dataclass(frozen=True, kw_only=True)
class GraspEvent:
    """The grasp monitor's verdict on one frame.

    Parameters
    ----------
    frame : int
        Frame index in its source.
    stamp_s : float
        Frame time in seconds.
    held : bool
        The monitor's verdict after its hysteresis: contact between the gripper and an
        object between its fingers, by ``grasp.contact_rule`` (a contact length in metres
        by default; S2 Algorithm 1's ``min_contact_points`` under ``--paper``), or, where
        the frame has the gripper's finger readings, the fingers stopped between open
        and closed (``grasp.closure.mode``). False on a frame that is not valid.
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
        ``"no gripper pixels"``; on a valid frame None, or ``"gripper colour off
        calibration"`` when the gripper no longer looks like its calibration, or one of
        the camera's reasons prefixed ``"camera: "`` where the gripper's finger readings
        decided a frame the camera could not judge (``grasp.closure.mode``).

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


#: ``holding``: held, not slipping. ``slipping``: held and the slip detector fired.
#: ``lost``: not held any more after having been held. ``empty``: not held, and not
#: held before either. ``unknown``: the grasp monitor could not judge the frame.
GraspState = Literal["holding", "slipping", "lost", "empty", "unknown"]


@dataclass(frozen=True, kw_only=True)
class WatchEvent:
    """The joined verdict on one frame.

    Parameters
    ----------
    frame : int
    stamp_s : float
    state : {"holding", "slipping", "lost", "empty", "unknown"}
        See :data:`GraspState`.
    held : bool or None
        The grasp monitor's verdict (S2); None when the frame could not be judged.
    slip : bool
        Slipping: the slip detector's verdict on the held object (a wrist camera's; an
        external camera's S0 verdict only with ``slip.watch_external``), or a grip that
        gave way by the finger readings (``reason`` then says so); False when not held.
    direction_deg : float or None
        Slip direction in image coordinates (0 = +x right, 90 = +y down) when slipping.
    magnitude_px : float or None
        The slip detector's decisive magnitude, when it judged the frame.
    contact_points : int
        Contact points between the fingers (S2).
    reason : str or None
        Why the state is ``unknown``, why the slip detector did not judge a held frame
        (``"first frame"``, ...), or that the finger readings say the grip gave way.
    """

    FIELDS: ClassVar[tuple[str, ...]] = (
        "frame",
        "stamp_s",
        "state",
        "held",
        "slip",
        "direction_deg",
        "magnitude_px",
        "contact_points",
        "reason",
    )

    frame: int
    stamp_s: float
    state: GraspState
    held: bool | None
    slip: bool
    direction_deg: float | None
    magnitude_px: float | None
    contact_points: int
    reason: str | None = None

    @property
    def valid(self) -> bool:
        """False when the frame could not be judged (the state is ``unknown``)."""
        return self.state != "unknown"

    def to_dict(self) -> dict[str, Any]:
        """The event as a JSON-ready dict with the keys in :attr:`FIELDS` order."""
        return asdict(self)


#: The tactile trackers (S1 §2.4): Lucas-Kanade corners, blobs, mean brightness.
TactileMethod = Literal["lk", "blob", "brightness"]
TACTILE_METHODS: tuple[TactileMethod, ...] = ("lk", "blob", "brightness")

_TACTILE_COLUMNS: dict[str, tuple[str, ...]] = {
    "lk": (
        "dx_px",
        "dy_px",
        "median_dx_px",
        "median_dy_px",
        "points",
        "fit_dx_px",
        "fit_dy_px",
        "rotation_deg",
        "scale",
    ),
    "blob": ("dx_px", "dy_px", "points", "fit_dx_px", "fit_dy_px", "rotation_deg", "scale"),
    "brightness": ("brightness",),
}


@dataclass(frozen=True, kw_only=True)
class TactileEvent:
    """What the tactile trackers measured on one frame, against the reference frame.

    Parameters
    ----------
    frame : int
    stamp_s : float
    valid : bool
        False before the reference frame and on frames where no tracker could measure.
    reason : str or None
        ``"before the reference frame"``, ``"no points"``, ...
    lk_dx_px, lk_dy_px : float or None
        Lucas-Kanade: mean displacement of the tracked corners (S1 §2.4.1), pixels.
    lk_median_dx_px, lk_median_dy_px : float or None
        Their median displacement.
    lk_points : int or None
        Corners still tracked.
    blob_dx_px, blob_dy_px : float or None
        Blobs: median displacement of the matched markers (S1 §2.4.2), pixels.
    blob_points : int or None
        Markers matched.
    brightness : float or None
        Mean grey level in the marker region (S1 §2.4.3, the press depth proxy).
    lk_fit_dx_px, lk_fit_dy_px, lk_rotation_deg, lk_scale : float or None
        A similarity fitted to the LK field (RANSAC): its shift at the points' centroid,
        its rotation (positive turning +x towards +y) and its scale (above 1 where the
        field spreads, as in a deeper press).
    blob_fit_dx_px, blob_fit_dy_px, blob_rotation_deg, blob_scale : float or None
        The same for the matched blobs.

    A tracker that was not run leaves its fields None.
    """

    FIELDS: ClassVar[tuple[str, ...]] = (
        "frame",
        "stamp_s",
        "valid",
        "reason",
        "lk_dx_px",
        "lk_dy_px",
        "lk_median_dx_px",
        "lk_median_dy_px",
        "lk_points",
        "blob_dx_px",
        "blob_dy_px",
        "blob_points",
        "brightness",
        "lk_fit_dx_px",
        "lk_fit_dy_px",
        "lk_rotation_deg",
        "lk_scale",
        "blob_fit_dx_px",
        "blob_fit_dy_px",
        "blob_rotation_deg",
        "blob_scale",
    )

    frame: int
    stamp_s: float
    valid: bool
    reason: str | None = None
    lk_dx_px: float | None = None
    lk_dy_px: float | None = None
    lk_median_dx_px: float | None = None
    lk_median_dy_px: float | None = None
    lk_points: int | None = None
    blob_dx_px: float | None = None
    blob_dy_px: float | None = None
    blob_points: int | None = None
    brightness: float | None = None
    lk_fit_dx_px: float | None = None
    lk_fit_dy_px: float | None = None
    lk_rotation_deg: float | None = None
    lk_scale: float | None = None
    blob_fit_dx_px: float | None = None
    blob_fit_dy_px: float | None = None
    blob_rotation_deg: float | None = None
    blob_scale: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The event as a JSON-ready dict with the keys in :attr:`FIELDS` order."""
        return asdict(self)

    @staticmethod
    def columns(methods: tuple[TactileMethod, ...]) -> tuple[str, ...]:
        """The table columns for ``methods``: unprefixed for one method, else prefixed.

        Examples
        --------
        >>> TactileEvent.columns(("lk",))[:4]
        ('frame', 'stamp_s', 'dx_px', 'dy_px')
        >>> TactileEvent.columns(("lk", "brightness"))[-1]
        'brightness'
        """
        return ("frame", "stamp_s", *TactileEvent._names(methods).values())

    @staticmethod
    def _names(methods: tuple[TactileMethod, ...]) -> dict[str, str]:
        """Field name -> column name for ``methods``."""
        out: dict[str, str] = {}
        for method in methods:
            for column in _TACTILE_COLUMNS[method]:
                key = column if method == "brightness" else f"{method}_{column}"
                out[key] = column if len(methods) == 1 or method == "brightness" else key
        return out

    def row(self, methods: tuple[TactileMethod, ...]) -> dict[str, Any]:
        """The event's values under :meth:`columns` names."""
        data = self.to_dict()
        out: dict[str, Any] = {"frame": self.frame, "stamp_s": self.stamp_s}
        for key, column in TactileEvent._names(methods).items():
            out[column] = data[key]
        return out
