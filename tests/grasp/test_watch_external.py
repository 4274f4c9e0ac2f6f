"""An external camera's S0 verdict in ``Watcher``: run and reported, counted only when asked."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gripsight.config import Config, apply_overrides, preset_config
from gripsight.errors import ConfigError
from gripsight.events import WatchEvent
from gripsight.fusion import Watcher
from gripsight.synthetic.head import HeadScene, SyntheticHeadSource

SCENE = HeadScene(width=320, height=240, frames=24, seed=0, grasp_frame=6)


def watch(**slip: object) -> list[WatchEvent]:
    # threshold 0: the S0 detector fires on every held frame it judges (sensor noise moves
    # every pixel a little), so what the watch makes of its verdict is all that is tested.
    config = Config()
    config = replace(config, slip=replace(config.slip, threshold_px=0.0, **slip))
    source = SyntheticHeadSource(SCENE)
    watcher = Watcher(config, camera="external", intrinsics=source.info.intrinsics)
    return [watcher.update(frame) for frame in source]


def test_an_external_cameras_verdict_is_reported_but_not_counted_by_default() -> None:
    events = watch()
    judged = [e for e in events if e.magnitude_px is not None]
    assert len(judged) >= 10 and all(e.held for e in judged)
    assert all(e.state == "holding" and not e.slip and e.direction_deg is None for e in judged)
    assert all(e.magnitude_px is not None and e.magnitude_px > 0 for e in judged)


def test_watch_external_counts_it_as_under_the_paper_preset() -> None:
    counted = watch(watch_external=True)
    judged = [e for e in counted if e.magnitude_px is not None]
    assert len(judged) >= 10
    assert all(e.state == "slipping" and e.slip for e in judged)
    # The same frames judged, the same magnitudes: only the verdict's weight differs.
    default = [e.magnitude_px for e in watch()]
    assert [e.magnitude_px for e in counted] == default
    assert preset_config("paper").slip.watch_external is True
    assert preset_config("gripsight").slip.watch_external is False


def test_the_switch_is_set_by_name_and_refuses_what_is_not_a_boolean() -> None:
    assert apply_overrides(Config(), ["slip.watch_external=true"]).slip.watch_external is True
    with pytest.raises(ConfigError, match=r"slip\.watch_external"):
        apply_overrides(Config(), ["slip.watch_external=2"])
