"""Known shear recovered from TacTip-like presses and videos (median of the field)."""

import numpy as np
import pytest

from gripsight.config import TactileParams
from gripsight.synthetic.tactile import TacTipScene, TacTipSource
from gripsight.tactile import TactileTracker
from gripsight.tactile.lk import filter_field, fit_similarity
from gripsight.tactile.preprocess import estimate_pitch_px, to_grey


def _run(scene: TacTipScene, method: str):
    source = TacTipSource(scene)
    tracker = TactileTracker(TactileParams(), methods=(method,))
    events = [tracker.update(f) for f in source]
    return source.motion, events


def _errors(motion, events, fields):
    x, y = fields
    got = np.array([[getattr(e, x), getattr(e, y)] for e in events[1:]], dtype=float)
    return np.linalg.norm(got - motion[1:, :2], axis=1)


@pytest.mark.parametrize("method", ["lk", "blob"])
def test_independent_presses_are_each_measured_from_the_reference(method):
    # every frame a press at its own random shear of up to 0.45 pitch
    scene = TacTipScene(mode="presses", pitch_px=12.0, frames=12, seed=21)
    motion, events = _run(scene, method)
    fields = (
        ("lk_median_dx_px", "lk_median_dy_px") if method == "lk" else ("blob_dx_px", "blob_dy_px")
    )
    error = _errors(motion, events, fields)
    assert error.max() < 0.1 * scene.pitch_px


@pytest.mark.parametrize(("skip", "period"), [(0.0, 40.0), (0.6, 80.0)])
def test_a_video_whose_shear_passes_half_the_pitch_is_followed(skip, period):
    # the shear reaches 0.64 pitch (beyond any search from the reference alone); with
    # 60 % of the frames left out each step is still under a quarter of the pitch
    scene = TacTipScene(
        mode="video",
        pitch_px=12.0,
        frames=24,
        seed=22,
        skip_probability=skip,
        video_period_frames=period,
    )
    motion, events = _run(scene, "lk")
    assert np.hypot(motion[:, 0], motion[:, 1]).max() > 0.5 * scene.pitch_px
    error = _errors(motion, events, ("lk_median_dx_px", "lk_median_dy_px"))
    assert error.max() < 0.1 * scene.pitch_px


def test_fitted_similarity_recovers_rotation_and_dilation():
    scene = TacTipScene(mode="presses", pitch_px=12.0, frames=6, seed=23, max_rotation_deg=1.5)
    motion, events = _run(scene, "lk")
    for truth, event in zip(motion[1:], events[1:], strict=True):
        assert event.lk_rotation_deg == pytest.approx(truth[2], abs=0.15)
        assert event.lk_scale == pytest.approx(truth[3], abs=0.003)
        assert event.lk_fit_dx_px == pytest.approx(truth[0], abs=0.3)


def test_fit_similarity_is_exact_on_a_known_transform():
    rng = np.random.default_rng(3)
    ref = rng.uniform(0, 200, (50, 2)).astype(np.float32)
    a = np.radians(2.0)
    m = 1.02 * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    centre = ref.mean(axis=0)
    cur = ((ref - centre) @ m.T + centre + np.array([3.0, -1.5])).astype(np.float32)
    cur[:5] += 20.0  # outliers
    dx, dy, angle, scale = fit_similarity(ref, cur, threshold_px=1.0)
    assert (dx, dy, angle, scale) == pytest.approx((3.0, -1.5, 2.0, 1.02), abs=1e-3)


def test_a_point_one_pin_off_is_rejected_by_its_neighbours():
    ys, xs = np.mgrid[0:10, 0:10]
    ref = np.column_stack([xs.ravel() * 12.0, ys.ravel() * 12.0]).astype(np.float32)
    d = np.tile(np.array([2.0, 1.0], np.float32), (100, 1))
    d[37] += [12.0, 0.0]  # aliased to the neighbour pin
    good = filter_field(ref, d, np.ones(100, bool), pitch_px=12.0, max_fraction=1 / 3, neighbours=6)
    assert not good[37] and good.sum() == 99


def test_pitch_is_measured_on_the_reference():
    for pitch in (6.0, 12.0, 24.0):
        image = to_grey(TacTipSource(TacTipScene(pitch_px=pitch, frames=1)).frame(0).colour)
        assert estimate_pitch_px(image) == pytest.approx(pitch, rel=0.08)
