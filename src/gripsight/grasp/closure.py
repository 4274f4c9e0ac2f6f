"""Held or not from the gripper's own finger readings: the fingers stopped on something.

A parallel gripper closing on an object stops where the object blocks it: its closure
stays between open and closed while the object is between the fingers, and runs on to
closed when the object leaves them (dropped, or slid out) under a force-controlled grasp.
:func:`fingers_on_object` reads that from two consecutive ``gripper.csv`` readings
(:class:`~gripsight.frames.GripperState`); :class:`~gripsight.grasp.monitor.GraspMonitor`
uses it beside the camera (``grasp.closure.mode``).

What it cannot tell: *what* the fingers stopped on (the object, the table, another
obstacle), and a loss under a position-controlled grasp that holds its width after the
object left. The camera's verdict is computed beside it and reported on every frame.

This is *gripsight*'s, not S2's: S2 judges from the RGB-D frame alone.
"""

from __future__ import annotations

from gripsight.config import ClosureParams
from gripsight.frames import GripperState

__all__ = ["GiveWay", "closure_of", "fingers_on_object"]

_DEFAULT = ClosureParams()


def closure_of(gripper: GripperState) -> float:
    """The gripper's closure: the mean of its two fingers', in ``[0, 1]`` (1 closed;
    :attr:`GripperState.closure <gripsight.frames.GripperState.closure>`)."""
    return gripper.closure


def fingers_on_object(
    closure: float,
    stamp_s: float,
    previous: tuple[float, float] | None,
    *,
    params: ClosureParams = _DEFAULT,
) -> bool:
    """Whether the fingers stand stopped on something between them.

    Parameters
    ----------
    closure : float
        This frame's closure (:func:`closure_of`), 0 open, 1 closed.
    stamp_s : float
        This frame's time, seconds.
    previous : (float, float) or None
        The previous reading's ``(stamp_s, closure)``; None on the first reading (the
        fingers are then taken as still).
    params : ClosureParams

    Returns
    -------
    bool
        True when the closure lies strictly between ``params.open_below`` and
        ``params.closed_above`` and either has changed by at most
        ``params.still_change`` since the previous reading, or changes at a rate
        between ``-params.max_opening_per_s`` and ``params.max_closing_per_s``
        (closure units per second).

    Examples
    --------
    >>> fingers_on_object(0.6, 1.0, (0.967, 0.6))     # stopped half closed
    True
    >>> fingers_on_object(0.64, 1.0, (0.967, 0.6))    # still closing (1.2 per second)
    False
    >>> fingers_on_object(1.0, 1.0, (0.967, 1.0))     # closed on nothing
    False
    """
    if not params.open_below < closure < params.closed_above:
        return False
    if previous is None:
        return True
    stamp_then, closure_then = previous
    change = closure - closure_then
    dt_s = stamp_s - stamp_then
    if abs(change) <= params.still_change or dt_s <= 0.0:  # still, or no rate to read
        return True
    rate_per_s = change / dt_s
    return -params.max_opening_per_s <= rate_per_s <= params.max_closing_per_s


class GiveWay:
    """Whether a held grip gave way: the closure moved from where the fingers settled.

    A force-limited grip on an object that stays put holds its closure. When the
    squeeze loosens the fingers open a little, and an object sliding or turning between
    the pads lets them close further. Feed one reading per frame with the held verdict;
    :meth:`update` is True from the first reading more than ``give_way_change`` from the
    settled closure until the closure has been still (``still_change``) for
    ``settle_readings`` readings again, which then is the settled closure. Nothing is
    judged before the first settling. A frame without a reading, two frames in a row not
    held, or a frame not held with the fingers opening (a release) start again; one frame
    not held with the fingers closing, between held ones, does not (fingers closing fast
    on a sliding object read as not stopped on anything).

    Parameters
    ----------
    params : ClosureParams

    Examples
    --------
    >>> give_way = GiveWay()  # settled after 10 still readings
    >>> readings = [0.5] * 11 + [0.49, 0.48] + [0.48] * 11
    >>> flags = [give_way.update(c, True) for c in readings]
    >>> flags.index(True), flags.count(True), flags[-1]
    (11, 11, False)
    """

    def __init__(self, params: ClosureParams = _DEFAULT) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Forget the grip."""
        self._settled: float | None = None
        self._previous: float | None = None
        self._still = 0
        self._gave_way = False
        self._released = False

    def update(self, closure: float | None, held: bool) -> bool:
        """Judge one frame's reading (``closure`` None: the frame has none).

        One frame not held with the fingers closing, between held ones (the readings read
        fingers closing fast as not stopped on anything: a grip that gave way catching
        the object again), keeps the settled closure, and its reading counts; a second in
        a row, or one with the fingers opening (a release), starts again.
        """
        p = self.params
        if closure is None or p.give_way_change <= 0:
            self.reset()
            return False
        if not held:
            opening = self._previous is not None and closure < self._previous
            if self._released or opening:
                # A release (opening), or a second frame not held: another grip.
                self.reset()
                return False
            self._released = True
        else:
            self._released = False
        still = self._previous is not None and abs(closure - self._previous) <= p.still_change
        self._still = self._still + 1 if still else 0
        self._previous = closure
        if self._settled is not None and abs(closure - self._settled) > p.give_way_change:
            self._gave_way = True
        if self._still >= p.settle_readings:
            # Still for long enough: this is where the fingers stand now.
            if self._settled is None or self._gave_way:
                self._settled = closure
            self._gave_way = False
        return self._gave_way and held
