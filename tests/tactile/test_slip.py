"""The tactile marker-field slip decision on synthetic held and sliding contacts."""

import numpy as np
import pytest

from gripsight.config import TactileParams, TactileSlipParams
from gripsight.tactile.slip import TactileSlipDetector

from .conftest import motion_frames


def _scores(frames, params=TactileParams()):
    detector = TactileSlipDetector(params)
    return [detector.update(f) for f in frames]


def test_held_contact_wobbling_does_not_slip(affine):
    # elastic wobble: +-0.6 px back and forth, as a held object being shaken
    steps = [affine(0.6 * np.sin(i / 2.0), 0.3 * np.cos(i / 3.0)) for i in range(30)]
    events = _scores(motion_frames(steps))
    assert not any(e.slip for e in events)
    assert max(e.magnitude_px for e in events if e.valid) < 2.0
    assert [e.reason for e in events[:5]] == ["first frames"] * 5


def test_sliding_contact_slips_in_its_direction(affine):
    # held for 10 frames, then the markers are dragged down 1 px per frame
    steps = [affine(0.0)] * 10 + [affine(0.0, 1.0 * k) for k in range(1, 15)]
    events = _scores(motion_frames(steps))
    fired = [e for e in events if e.slip]
    assert fired and fired[0].frame >= 12
    assert fired[0].direction_deg == pytest.approx(90.0, abs=5.0)
    assert max(e.magnitude_px for e in events if e.valid) == pytest.approx(5.0, abs=0.2)
    assert not any(e.slip for e in events[:10])


def test_threshold_and_window_are_the_params(affine):
    steps = [affine(0.0, 0.5 * k) for k in range(20)]
    frames = motion_frames(steps)
    low = _scores(frames, TactileParams(slip=TactileSlipParams(window_frames=5, threshold_px=2.0)))
    high = _scores(frames, TactileParams(slip=TactileSlipParams(window_frames=5, threshold_px=3.0)))
    assert any(e.slip for e in low) and not any(e.slip for e in high)
    short = _scores(frames, TactileParams(slip=TactileSlipParams(window_frames=2)))
    assert max(e.magnitude_px for e in short if e.valid) == pytest.approx(1.0, abs=0.1)
