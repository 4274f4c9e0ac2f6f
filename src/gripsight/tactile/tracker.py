"""The tactile trackers joined: one frame in, one :class:`TactileEvent` out.

References
----------
S1 §2.3-2.4: preprocessing, Lucas-Kanade with Shi-Tomasi corners and SimpleBlobDetector
markers against the reference frame, mean pixel brightness.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gripsight.config import TactileParams
from gripsight.errors import InputError
from gripsight.events import TACTILE_METHODS, TactileEvent, TactileMethod
from gripsight.frames import Frame
from gripsight.tactile.blob import BlobTracker, MarkerMatches
from gripsight.tactile.lk import LKTracker, PointTracks, fit_similarity
from gripsight.tactile.preprocess import normalise_contrast, preprocess_tactile, region_mask

__all__ = ["TactileAnalysis", "TactileTracker", "mean_brightness", "check_methods"]


def mean_brightness(image: NDArray[np.uint8], mask: NDArray[np.bool_] | None = None) -> float:
    """Mean grey level of ``image`` inside ``mask`` (S1 §2.4.3: the press depth proxy)."""
    values = image[mask] if mask is not None else image
    return float(values.mean()) if values.size else float("nan")


def check_methods(methods: Iterable[str]) -> tuple[TactileMethod, ...]:
    """``methods`` as a tuple in the canonical order; InputError on an unknown one."""
    chosen = tuple(methods)
    unknown = [m for m in chosen if m not in TACTILE_METHODS]
    if unknown or not chosen:
        raise InputError(
            f"tactile methods: expected some of {', '.join(TACTILE_METHODS)}, "
            f"got {', '.join(chosen) or 'none'}"
        )
    return tuple(m for m in TACTILE_METHODS if m in chosen)


@dataclass(frozen=True, eq=False, kw_only=True)
class TactileAnalysis:
    """A frame's event with what produced it, for pictures and further analysis.

    Parameters
    ----------
    event : TactileEvent
    image : ndarray, shape (H, W), uint8
        The frame the trackers saw: preprocessed (grey or binary), and standardised
        when ``normalise`` is on.
    lk : PointTracks or None
        The Lucas-Kanade points, when that tracker ran on this frame.
    blob : MarkerMatches or None
        The matched markers, when that tracker ran on this frame.
    """

    event: TactileEvent
    image: NDArray[np.uint8]
    lk: PointTracks | None
    blob: MarkerMatches | None


def _fit_values(
    method: str, reference_xy: NDArray[np.float32], current_xy: NDArray[np.float32], gate: float
) -> dict[str, float]:
    fit = fit_similarity(reference_xy, current_xy, threshold_px=gate)
    if fit is None:
        return {}
    dx, dy, angle, scale = fit
    return {
        f"{method}_fit_dx_px": dx,
        f"{method}_fit_dy_px": dy,
        f"{method}_rotation_deg": angle,
        f"{method}_scale": scale,
    }


class TactileTracker:
    """Measures each frame of a tactile stream against its reference frame.

    Parameters
    ----------
    params : TactileParams
        Preprocessing, tracker settings and ``reference_frame`` (the index of the frame
        displacements are measured from; earlier frames are reported invalid).
    methods : iterable of {"lk", "blob", "brightness"}
        The trackers to run (default all three).

    Examples
    --------
    >>> import numpy as np
    >>> from gripsight.frames import Frame
    >>> rng = np.random.default_rng(1)
    >>> image = np.repeat((rng.random((60, 80, 1)) * 255).astype(np.uint8), 3, axis=2)
    >>> tracker = TactileTracker(methods=["lk", "brightness"])
    >>> _ = tracker.update(Frame(image, None, 0.0, 0))
    >>> event = tracker.update(Frame(np.roll(image, 3, axis=1), None, 0.1, 1))
    >>> round(event.lk_median_dx_px, 1)
    3.0
    """

    def __init__(
        self,
        params: TactileParams = TactileParams(),
        *,
        methods: Iterable[str] = TACTILE_METHODS,
    ) -> None:
        self.params = params
        self.methods = check_methods(methods)
        self.reset()

    def reset(self) -> None:
        """Forget the reference frame; the next stream starts afresh."""
        self._mask: NDArray[np.bool_] | None = None
        self._shape: tuple[int, int] | None = None
        self._lk: LKTracker | None = None
        self._blob: BlobTracker | None = None
        self._reference_index: int | None = None
        #: Why frames of the current size cannot be measured (a region that does not
        #: fit them), after a size change.
        self._unusable: str | None = None

    @property
    def reference_index(self) -> int | None:
        """The index of the reference frame, once seen."""
        return self._reference_index

    def _prepare(self, shape: tuple[int, int]) -> None:
        self._shape = shape
        # the whole image: no mask, so that no frame is masked or copied for nothing
        region = self.params.preprocess.region
        self._mask = None if region.shape == "none" else region_mask(shape, region)
        mask = self._mask
        self._lk = LKTracker(self.params.lk, mask=mask) if "lk" in self.methods else None
        self._blob = BlobTracker(self.params.blob, mask=mask) if "blob" in self.methods else None

    def analyse(self, frame: Frame) -> TactileAnalysis:
        """Measure ``frame`` and return its event with the points behind it.

        A frame of another size than the one before cannot be measured against the
        reference: tracking starts again with it as the new reference frame, and its
        event is not valid (``reason`` says the size changed).
        """
        shape = (int(frame.colour.shape[0]), int(frame.colour.shape[1]))
        restarted: str | None = None
        if self._shape is None:
            self._prepare(shape)
        elif shape != self._shape:
            restarted = (
                f"frame size changed from {self._shape[1]}x{self._shape[0]} to "
                f"{shape[1]}x{shape[0]}: new reference frame"
            )
            self.reset()
            try:
                self._prepare(shape)
            except InputError as err:  # the region does not fit frames of this size
                self._shape, self._unusable = shape, f"{restarted}; {err}"
        if self._unusable is not None:
            grey = np.zeros(shape, dtype=np.uint8)
            event = TactileEvent(
                frame=frame.index, stamp_s=frame.stamp_s, valid=False, reason=self._unusable
            )
            return TactileAnalysis(event=event, image=grey, lk=None, blob=None)
        analysis = self._measure(frame)
        if restarted is None:
            return analysis
        event = dataclasses.replace(analysis.event, valid=False, reason=restarted)
        return dataclasses.replace(analysis, event=event)

    def _measure(self, frame: Frame) -> TactileAnalysis:
        preprocess = self.params.preprocess
        image = preprocess_tactile(frame.colour, params=preprocess, mask=self._mask)
        brightness = mean_brightness(image, self._mask) if "brightness" in self.methods else None
        if preprocess.normalise and not preprocess.binary:
            image = normalise_contrast(image, self._mask)
        if self._reference_index is None:
            if frame.index < self.params.reference_frame:
                event = TactileEvent(
                    frame=frame.index,
                    stamp_s=frame.stamp_s,
                    valid=False,
                    reason="before the reference frame",
                    brightness=brightness,
                )
                return TactileAnalysis(event=event, image=image, lk=None, blob=None)
            self._reference_index = frame.index
            lk = self._lk.set_reference(image) if self._lk is not None else None
            blob = self._blob.set_reference(image) if self._blob is not None else None
        else:
            lk = self._lk.update(image) if self._lk is not None else None
            blob = self._blob.update(image) if self._blob is not None else None
        return TactileAnalysis(
            event=self._event(frame, lk, blob, brightness), image=image, lk=lk, blob=blob
        )

    def update(self, frame: Frame) -> TactileEvent:
        """Measure ``frame`` against the reference frame."""
        return self.analyse(frame).event

    def _gate(self) -> float:
        """RANSAC inlier distance of the fitted similarity: a third of the pitch."""
        if self._lk is not None and self._lk.pitch_px > 0:
            return self._lk.pitch_px / 3.0
        if self._blob is not None and self._blob.shift_gate_px > 0:
            return 2.0 * self._blob.shift_gate_px / 3.0
        return 3.0

    def _event(
        self,
        frame: Frame,
        lk: PointTracks | None,
        blob: MarkerMatches | None,
        brightness: float | None,
    ) -> TactileEvent:
        values: dict[str, float | int | None] = {}
        if lk is not None:
            values["lk_points"] = len(lk)
            if len(lk):
                d = lk.displacement_px.astype(np.float64)
                mean, median = d.mean(axis=0), np.median(d, axis=0)
                values.update(
                    lk_dx_px=float(mean[0]),
                    lk_dy_px=float(mean[1]),
                    lk_median_dx_px=float(median[0]),
                    lk_median_dy_px=float(median[1]),
                )
                values.update(_fit_values("lk", lk.reference_xy, lk.current_xy, self._gate()))
        if blob is not None:
            values["blob_points"] = len(blob)
            if len(blob):
                median = np.median(blob.displacement_px.astype(np.float64), axis=0)
                values.update(blob_dx_px=float(median[0]), blob_dy_px=float(median[1]))
                values.update(_fit_values("blob", blob.reference_xy, blob.current_xy, self._gate()))
        measured = brightness is not None or any(
            values.get(k) for k in ("lk_points", "blob_points")
        )
        return TactileEvent(
            frame=frame.index,
            stamp_s=frame.stamp_s,
            valid=bool(measured),
            reason=None if measured else "no points",
            brightness=brightness,
            **values,  # type: ignore[arg-type]
        )
