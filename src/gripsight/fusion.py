"""One record per frame from the slip detector and the grasp monitor watching one grasp.

A robot controller wants one answer per frame: is the object held, is it slipping, has it
been lost? :class:`Watcher` runs the S2 grasp monitor on each frame and, while the object
is held, the S0 slip detector on the object the monitor found between the fingers, and
joins them into a :class:`~gripsight.events.WatchEvent`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gripsight.config import Config
from gripsight.events import GraspState, WatchEvent
from gripsight.frames import CameraPlacement, Frame, Intrinsics
from gripsight.grasp.closure import GiveWay
from gripsight.grasp.monitor import GraspAnalysis, GraspMonitor, at_frame_size
from gripsight.slip.detector import SlipAnalysis, SlipDetector

__all__ = ["WatchAnalysis", "Watcher", "grasp_state"]


def grasp_state(held: bool | None, slip: bool, was_held: bool) -> GraspState:
    """The state of one frame from its verdicts.

    Parameters
    ----------
    held : bool or None
        The grasp monitor's verdict; None when it could not judge the frame.
    slip : bool
        The slip detector's verdict (ignored unless held).
    was_held : bool
        Whether an earlier frame of this grasp was held.

    Examples
    --------
    >>> grasp_state(True, False, False), grasp_state(True, True, True)
    ('holding', 'slipping')
    >>> grasp_state(False, False, True), grasp_state(False, False, False)
    ('lost', 'empty')
    """
    if held is None:
        return "unknown"
    if held:
        return "slipping" if slip else "holding"
    return "lost" if was_held else "empty"


@dataclass(frozen=True, eq=False)
class WatchAnalysis:
    """The joined event with what each detector saw (``slip`` is None when not run)."""

    event: WatchEvent
    grasp: GraspAnalysis
    slip: SlipAnalysis | None


class Watcher:
    """Grasp monitor and slip detector on the same frames, joined per frame.

    The slip detector sees every frame (so its layers have history) but judges only the
    object between the fingers while the monitor says it is held; when the object is not
    held its filters are reset. Where the frames carry finger readings, a held grip that
    gave way (:class:`~gripsight.grasp.closure.GiveWay`: the closure moved from where the
    fingers settled) is slipping too, with that as the event's ``reason``. On an external
    camera (a head camera) that is the only slip cue counted by default: the detector
    (S0's layers, stabilised) still runs and gives ``magnitude_px``, but its verdict
    counts only with ``config.slip.watch_external`` (``--paper``), as on head views it
    fired on stable lifts as often as on slips (docs/grasp.md).

    Parameters
    ----------
    config : Config
        ``config.grasp`` for the monitor, ``config.slip`` for the detector.
    camera : {"eye-in-hand", "external"}
        Passed to the slip detector (an external camera is stabilised on the gripper).
    intrinsics : Intrinsics or None
        The camera's, for the monitor's contact length in metres.
    """

    def __init__(
        self,
        config: Config = Config(),
        *,
        camera: CameraPlacement = "external",
        intrinsics: Intrinsics | None = None,
    ) -> None:
        self.config = config
        self._monitor = GraspMonitor(config.grasp, intrinsics=intrinsics)
        self._detector = SlipDetector(config.slip, camera=camera)
        self._give_way = GiveWay(config.grasp.closure)
        # An external camera's S0 verdict counts only where asked (slip.watch_external).
        self._detector_counts = camera == "eye-in-hand" or config.slip.watch_external
        self._was_held = False

    def reset(self) -> None:
        """Forget the grasp (call between grasps)."""
        self._monitor.reset()
        self._detector.reset()
        self._give_way.reset()
        self._was_held = False

    def update(self, frame: Frame) -> WatchEvent:
        """Judge ``frame``."""
        return self.analyse(frame).event

    def analyse(self, frame: Frame) -> WatchAnalysis:
        """Like :meth:`update`, also returning each detector's analysis."""
        grasp = self._monitor.analyse(frame)
        status = grasp.status
        held = status.held if status.valid else None
        slip: SlipAnalysis | None = None
        reason = status.reason
        if held and status.objects is not None:
            objects = at_frame_size(status.objects, status.pixel_step, frame.colour.shape)
            slip = self._detector.analyse(frame, object_mask=objects)
            reason = slip.event.reason
        else:
            # Keep the detector's history going, without judging what is not held.
            self._detector.analyse(frame, object_mask=_nothing(frame))
        detector_slip = bool(slip is not None and slip.event.slip and self._detector_counts)
        slipping = detector_slip
        closure = None if frame.gripper is None else frame.gripper.closure
        if self._give_way.update(closure, bool(held)) and not slipping:
            # The finger readings: the grip gave way while held.
            slipping = True
            reason = "the grip gave way (the finger readings moved while held)"
        event = WatchEvent(
            frame=frame.index,
            stamp_s=frame.stamp_s,
            state=grasp_state(held, slipping, self._was_held),
            held=held,
            slip=slipping,
            direction_deg=slip.event.direction_deg if detector_slip and slip is not None else None,
            magnitude_px=slip.event.magnitude_px if slip is not None else None,
            contact_points=status.contact_points,
            reason=reason,
        )
        self._was_held = self._was_held or bool(held)
        return WatchAnalysis(event, grasp, slip)


def _nothing(frame: Frame) -> NDArray[np.bool_]:
    return np.zeros(frame.colour.shape[:2], dtype=bool)
