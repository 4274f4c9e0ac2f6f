from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gripsight.errors import InputError
from gripsight.synthetic.physics.scenario import TRIAL_KINDS, draw_trial


def test_a_trial_is_the_same_for_the_same_seed_and_index() -> None:
    assert draw_trial(4, 7) == draw_trial(4, 7)
    assert draw_trial(4, 7) != draw_trial(4, 8)
    assert draw_trial(4, 7) != draw_trial(5, 7)


def test_kinds_are_drawn_with_their_weights() -> None:
    kinds = [draw_trial(1, i).kind for i in range(400)]
    for kind, weight in TRIAL_KINDS.items():
        assert kinds.count(kind) / 400 == pytest.approx(weight, abs=0.06)


@pytest.mark.parametrize("kind", list(TRIAL_KINDS))
def test_a_forced_kind_sets_up_its_physics(kind: str) -> None:
    spec = draw_trial(2, 3, kind=kind)
    assert spec.kind == kind
    mu = spec.object.friction  # the pads' coefficient is 1
    weight_n = spec.object.mass_kg * 9.81
    capacity_n = 2 * mu * spec.grip_force_n  # what two pads hold
    if kind == "stable":
        assert capacity_n > 2 * weight_n * (1 + spec.lift_acceleration_mps2 / 9.81)
    elif kind == "drop":
        assert capacity_n < weight_n
    elif kind == "slow-slip":
        assert weight_n < capacity_n < weight_n * (1 + spec.lift_acceleration_mps2 / 9.81)
    elif kind == "rotate":
        assert spec.object.lying and spec.grasp_offset_m > 0.4 * spec.object.half_extents_m[0]
    elif kind == "shake":
        assert spec.shake_amplitude_m > 0
    else:
        assert spec.loosen_s > 0 and spec.loosen_force_n < spec.grip_force_n


def test_the_lift_is_smooth_and_reaches_its_height() -> None:
    spec = draw_trial(0, 0)
    times = np.arange(0.0, spec.duration_s, 1 / 240)
    heights = np.array([spec.lift_height_at(t) for t in times])
    assert heights[times < spec.lift_start_s].max() == 0.0
    assert heights[-1] == pytest.approx(spec.lift_height_m)
    steps = np.diff(heights)
    assert steps.min() >= -1e-12  # never goes down
    # The speed never exceeds the cruise speed, and changes at most at the acceleration.
    speeds = steps * 240
    assert speeds.max() <= spec.lift_speed_mps + 1e-9
    assert np.abs(np.diff(speeds) * 240).max() <= spec.lift_acceleration_mps2 * 1.01


def test_a_short_lift_never_reaches_cruise_speed() -> None:
    spec = dataclasses.replace(
        draw_trial(0, 0), lift_height_m=0.01, lift_speed_mps=1.0, lift_acceleration_mps2=1.0
    )
    times = np.arange(0.0, spec.duration_s, 1 / 240)
    heights = np.array([spec.lift_height_at(t) for t in times])
    assert heights[-1] == pytest.approx(0.01)
    assert np.diff(heights).max() * 240 < 0.11  # peak speed sqrt(a h) = 0.1 m/s


def test_shake_loosen_and_light_are_off_unless_set() -> None:
    spec = draw_trial(0, 0, kind="drop")
    assert all(spec.shake_at(t) == 0.0 for t in np.linspace(0, 3, 50))
    assert all(spec.grip_force_at(t) == spec.grip_force_n for t in np.linspace(0, 3, 50))
    shaken = draw_trial(0, 0, kind="shake")
    values = [shaken.shake_at(t) for t in np.linspace(0, 3, 500)]
    assert max(values) == pytest.approx(shaken.shake_amplitude_m, rel=0.02)
    dimmed = dataclasses.replace(spec, light_change=0.4, light_change_s=1.0)
    assert dimmed.light_at(0.5) == 1.0 and dimmed.light_at(2.0) == pytest.approx(0.6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"seed": -1}, "expected >= 0"),
        ({"kind": "juggle"}, "kind: expected one of"),
        ({"duration_s": 1.0}, "duration_s: expected >= 2.0"),
        ({"fps": 0.0}, "fps: expected > 0"),
    ],
)
def test_bad_arguments_say_what(kwargs: dict[str, object], message: str) -> None:
    args: dict[str, object] = {"seed": 0, "index": 0}
    args.update(kwargs)
    with pytest.raises(InputError, match=message):
        draw_trial(**args)  # type: ignore[arg-type]
