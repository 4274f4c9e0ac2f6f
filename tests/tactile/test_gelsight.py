"""Real GelSight Mini clips (shared/data/tactile/gelsight): tracking and tactile slip."""

from pathlib import Path

import numpy as np
import pytest

from gripsight.config import TactileParams
from gripsight.runner import run_tactile
from gripsight.sources import open_source
from gripsight.tactile import TactileTracker

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "tactile" / "gelsight"
WIGGLE = DATA / "plastic_cup" / "exp_num_1_camera_0"
DROP = DATA / "glass_box" / "exp_num_1_camera_0"

pytestmark = pytest.mark.skipif(
    not DATA.is_dir(), reason="shared/data/tactile/gelsight not present"
)


def test_a_real_clip_is_tracked_with_most_points_kept():
    # plastic cup, wiggled then put down and released at about frame 327 of 450
    summary = run_tactile(open_source(WIGGLE), TactileParams())
    assert summary.frames == 450 and summary.valid_frames == 450
    assert summary.lk_points_initial is not None and summary.lk_points_initial >= 100
    kept = summary.lk_points_final / summary.lk_points_initial
    # measured: 123 corners on the reference, 109 at the end (89 %)
    assert kept > 0.8
    assert summary.blob_markers is not None and summary.blob_markers >= 60


def test_the_held_part_barely_moves_and_the_release_does():
    tracker = TactileTracker(TactileParams(), methods=["lk"])
    events = [tracker.update(f) for f in open_source(WIGGLE)]
    dx = np.array([e.lk_dx_px for e in events])
    assert np.abs(dx[:300]).max() < 2.0  # held: the imprint stays (markers wobble)
    assert np.abs(dx[330:]).max() > 3.0  # released: the gel relaxes


def test_exposure_change_at_the_start_does_not_lose_the_points():
    # this camera's first frame is darker and tinted; normalised frames keep the points
    normalised = run_tactile(open_source(DROP), TactileParams(), methods=("lk",))
    from dataclasses import replace

    params = TactileParams()
    raw = run_tactile(
        open_source(DROP),
        replace(params, preprocess=replace(params.preprocess, normalise=False)),
        methods=("lk",),
    )
    assert normalised.lk_points_final > raw.lk_points_final


def test_slip_detector_skips_the_garbled_start_and_judges_the_rest():
    # the short drop clips' first frames are stale camera frames: the warm-up skips them
    from gripsight.tactile.slip import TactileSlipDetector

    params = TactileParams()
    detector = TactileSlipDetector(params)
    events = [detector.update(f) for f in open_source(DROP)]
    warmup, window = params.slip.warmup_frames, params.slip.window_frames
    assert [e.reason for e in events[:warmup]] == ["warm-up"] * warmup
    assert not any(e.valid for e in events[warmup : warmup + window])
    judged = events[warmup + window :]
    assert len(judged) == 78 - warmup - window and all(e.valid for e in judged)
    assert all(0.0 <= e.magnitude_px <= 1.0 for e in judged)


def test_a_real_clip_cut_shorter_than_the_window_gets_one_line_naming_it():
    # the first 9 frames of a drop clip: 6 warm-up frames, then 3 of the 5-frame window
    from itertools import islice

    from gripsight.tactile.slip import TactileSlipDetector, judge_sequence

    detector = TactileSlipDetector(TactileParams())
    events = [detector.update(f) for f in islice(open_source(DROP), 9)]
    verdict = judge_sequence(events, name="glass_box/exp_num_1_camera_0")
    assert verdict.judged_frames == 0 and not verdict.slip
    assert verdict.reason == (
        "glass_box/exp_num_1_camera_0: no frame judged: "
        "fewer than 5 frames in the window (9 frames)"
    )
