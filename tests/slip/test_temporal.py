import numpy as np
import pytest
from scipy import signal

from gripsight.config import FilterParams
from gripsight.slip.temporal import StreamingLowpass, design_lowpass


def test_design_matches_scipy_and_has_unity_gain() -> None:
    p = FilterParams(order=2, cutoff_hz=10.0, sample_rate_hz=1000.0)
    b, a = design_lowpass(p)
    eb, ea = signal.butter(2, 10.0, fs=1000.0)
    assert np.allclose(b, eb) and np.allclose(a, ea)
    assert b.sum() / a.sum() == pytest.approx(1.0)
    # S0's printed coefficients (equation 3) are not a unity-gain filter.
    assert (0.0026 + 0.0052 + 0.0026) / (1 - 1.7402 + 0.8008) != pytest.approx(1.0, abs=0.1)


def test_streaming_equals_batch_filtering() -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(size=200)
    p = FilterParams()
    b, a = design_lowpass(p)
    expected = signal.lfilter(b, a, x, zi=signal.lfilter_zi(b, a) * x[0])[0]
    f = StreamingLowpass(p)
    got = np.array([f.step(v)[0] for v in x])
    assert np.allclose(got, expected)


def test_constant_input_passes_unchanged_and_reset_forgets() -> None:
    f = StreamingLowpass(FilterParams(), channels=2)
    for _ in range(5):
        out = f.step(np.array([3.0, -1.0]))
    assert np.allclose(out, [3.0, -1.0])
    f.reset()
    assert np.allclose(f.step(np.array([7.0, 7.0])), [7.0, 7.0])


def test_cutoff_above_nyquist_is_refused() -> None:
    from gripsight.errors import ConfigError

    with pytest.raises(ConfigError, match="cutoff_hz"):
        FilterParams(cutoff_hz=20.0, sample_rate_hz=30.0)
