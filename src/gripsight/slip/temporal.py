"""Causal Butterworth low-pass filters, one sample per camera frame (S0 §2.3.5, §2.4)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from gripsight.config import FilterParams

__all__ = ["design_lowpass", "StreamingLowpass"]


def design_lowpass(params: FilterParams) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Butterworth low-pass coefficients ``(b, a)`` for ``params``.

    The filter is designed from its order, cutoff and sampling rate with
    :func:`scipy.signal.butter`, which gives unity gain at 0 Hz. (S0's printed
    coefficients in its equation (3) are not a unity-gain filter; see docs/slip.md.)

    References
    ----------
    S0 §2.3.5 (first order, 20 Hz at 1000 Hz) and §2.4 (second order, 10 Hz at 1000 Hz).

    Examples
    --------
    >>> from gripsight.config import FilterParams
    >>> b, a = design_lowpass(FilterParams(order=2, cutoff_hz=10.0, sample_rate_hz=1000.0))
    >>> round(float(b.sum() / a.sum()), 6)
    1.0
    """
    b, a = signal.butter(params.order, params.cutoff_hz, btype="low", fs=params.sample_rate_hz)
    return np.asarray(b, dtype=np.float64), np.asarray(a, dtype=np.float64)


class StreamingLowpass:
    """A Butterworth low-pass fed one sample at a time, for any number of channels.

    The first sample sets the filter to its steady state at that value, so a signal that
    starts high does not ramp up from zero. :meth:`reset` forgets the history.
    """

    def __init__(self, params: FilterParams, channels: int = 1) -> None:
        self._b, self._a = design_lowpass(params)
        self._zi_unit = signal.lfilter_zi(self._b, self._a)
        self._channels = channels
        self._state: NDArray[np.float64] | None = None

    def reset(self) -> None:
        """Forget all past samples."""
        self._state = None

    def step(self, x: float | NDArray[np.float64]) -> NDArray[np.float64]:
        """Filter one sample (a scalar or one value per channel) and return the output."""
        sample = np.broadcast_to(np.asarray(x, dtype=np.float64), (self._channels,))
        if self._state is None:
            self._state = self._zi_unit[:, None] * sample[None, :]
        out, self._state = signal.lfilter(
            self._b, self._a, sample[None, :], axis=0, zi=self._state
        )
        return np.asarray(out[0], dtype=np.float64)
