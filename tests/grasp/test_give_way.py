"""A held grip that gives way, from the finger readings, and ``watch`` reporting it."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gripsight.config import ClosureParams, Config, apply_overrides, preset_config
from gripsight.errors import ConfigError
from gripsight.frames import GripperState
from gripsight.fusion import Watcher
from gripsight.grasp.closure import GiveWay
from gripsight.synthetic.head import HeadScene, SyntheticHeadSource

#: Readings before the closure counts as settled.
S = ClosureParams().settle_readings


def flags(closures: list[float], held: list[bool] | None = None, **params: float) -> list[bool]:
    give_way = GiveWay(replace(ClosureParams(), **params))
    held = held or [True] * len(closures)
    return [give_way.update(c, h) for c, h in zip(closures, held, strict=True)]


def test_a_loosened_grip_reads_from_the_change_until_the_fingers_are_still_again() -> None:
    # Settled at 0.5 (S still readings), loosened to 0.48 over two readings, held there.
    closures = [0.5] * (S + 1) + [0.49, 0.48] + [0.48] * (S + 1)
    assert flags(closures) == [False] * (S + 1) + [True] * (S + 1) + [False] * 2


def test_fingers_closing_further_read_as_a_give_way_too() -> None:
    closures = [0.5] * (S + 1) + [0.51, 0.52] + [0.52] * (S + 1)
    assert flags(closures)[S + 1 : S + 3] == [True, True]


def test_nothing_is_judged_before_the_pads_settle() -> None:
    # The fingers seat after they stop (0.435 for 5 readings, then 0.430, 0.409, 0.408):
    # the first still readings are not yet the settled closure.
    closures = [0.435] * 6 + [0.430, 0.409, 0.408] + [0.408] * (S + 1)
    assert not any(flags(closures))


def test_a_one_count_jitter_and_a_slow_creep_are_not_a_give_way() -> None:
    jitter = [0.5] * (S + 1) + [0.5 + 0.004 * (i % 2) for i in range(30)]
    assert not any(flags(jitter))
    creep = [0.5] * (S + 1) + [0.5 - 0.001 * i for i in range(1, 40)]  # 0.03 per second
    assert not any(flags(creep))


def test_two_frames_not_held_or_no_reading_start_again_and_zero_turns_it_off() -> None:
    closures = [0.5] * (S + 1) + [0.45, 0.45] + [0.45] * (S + 2)
    held = [True] * (S + 1) + [False, False] + [True] * (S + 2)
    # Two frames not held forget the settled 0.5: 0.45 is the next grip's settled closure.
    assert not any(flags(closures, held))
    give_way = GiveWay()
    assert not any(give_way.update(c, True) for c in [0.5] * (S + 1))
    assert give_way.update(None, True) is False
    assert give_way.update(0.45, True) is False  # forgot 0.5
    assert not any(flags([0.5] * (S + 1) + [0.4] * 3, give_way_change=0.0))


def test_one_frame_not_held_amid_a_grip_that_catches_again_is_kept() -> None:
    # The fingers close fast on the sliding object (not held by the readings on that
    # frame) and stop 0.008 further on: a grip that gave way, read from the next frame.
    closures = [0.5] * (S + 1) + [0.508] + [0.508] * (S + 1)
    held = [True] * (S + 1) + [False] + [True] * (S + 1)
    assert flags(closures, held) == [False] * (S + 2) + [True] * (S - 1) + [False] * 2
    # Opening that fast is a release, as the readings' held rule reads it: another grip.
    opened = [0.5] * (S + 1) + [0.475] + [0.475] * (S + 1)
    assert not any(flags(opened, held))


def test_the_paper_preset_reads_no_give_way_and_bad_values_are_refused_with_the_key() -> None:
    assert preset_config("paper").grasp.closure.give_way_change == 0.0
    assert preset_config("gripsight").grasp.closure.give_way_change > 0.0
    for value in ("-0.1", "1.5"):
        with pytest.raises(ConfigError, match=r"grasp\.closure\.give_way_change"):
            apply_overrides(preset_config("gripsight"), [f"grasp.closure.give_way_change={value}"])
    with pytest.raises(ConfigError, match=r"grasp\.closure\.settle_readings"):
        apply_overrides(preset_config("gripsight"), ["grasp.closure.settle_readings=0"])


SCENE = HeadScene(width=320, height=240, frames=30, seed=12, grasp_frame=3)
#: Closing before the grasp, 0.5 from it on; loosened to 0.48 at frames 17 and 18.
CLOSURES = [0.0, 0.2, 0.4] + [0.5] * 14 + [0.49] + [0.48] * 12


def watch(config: Config) -> list[tuple[str, str | None, float | None]]:
    source = SyntheticHeadSource(SCENE)
    watcher = Watcher(config, camera="external", intrinsics=source.info.intrinsics)
    out = []
    for frame, closure in zip(source, CLOSURES, strict=True):
        event = watcher.update(replace(frame, gripper=GripperState(closure, closure)))
        out.append((event.state, event.reason, event.direction_deg))
    return out


def test_watch_reports_a_grip_that_gave_way_as_slipping_with_its_reason() -> None:
    events = watch(Config())
    states = [state for state, _, _ in events]
    # Held by the readings from frame 4 (still), settled at 13 (ten still readings);
    # slipping from the change at 17 until 0.48 has been still for ten readings (28).
    assert S == 10
    assert states == ["empty"] * 4 + ["holding"] * 13 + ["slipping"] * 11 + ["holding"] * 2
    slipping = [(reason, direction) for state, reason, direction in events if state == "slipping"]
    # The readings say the grip gave way, not which way the object went.
    assert all("grip gave way" in (reason or "") and direction is None
               for reason, direction in slipping)
    off = replace(Config(), grasp=replace(
        Config().grasp, closure=replace(ClosureParams(), give_way_change=0.0)))
    assert [state for state, _, _ in watch(off)] == ["empty"] * 4 + ["holding"] * 26
