"""The tactile slip features and detector on synthetic marker fields and pin arrays."""

import math

import numpy as np
import pytest

from gripsight.config import TactileParams, TactileSlipParams
from gripsight.errors import ConfigError
from gripsight.frames import Frame
from gripsight.tactile.lk import PointTracks
from gripsight.tactile.slip import (
    FEATURE_NAMES,
    SlipModel,
    TactileSlipDetector,
    image_change,
    judge_sequence,
    marker_field_features,
    slip_probability,
)

from .conftest import motion_frames

NO_WARMUP = TactileParams(slip=TactileSlipParams(warmup_frames=0))


def grid(n: int = 12, pitch: float = 20.0) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(n) * pitch + 20.0, np.arange(n) * pitch + 20.0)
    return np.stack([xs.ravel(), ys.ravel()], axis=1)


def tracks(reference: np.ndarray, current: np.ndarray) -> PointTracks:
    ids = np.arange(len(reference), dtype=np.int64)
    return PointTracks(
        ids=ids, reference_xy=reference.astype(np.float32), current_xy=current.astype(np.float32)
    )


def features(reference, earlier, later, grey_change: float = 0.0) -> dict[str, float]:
    values = marker_field_features(
        tracks(reference, earlier), tracks(reference, later), grey_change=grey_change
    )
    assert values is not None
    return dict(zip(FEATURE_NAMES, values, strict=True))


def test_a_still_field_has_no_slip_features():
    ref = grid()
    f = features(ref, ref, ref)
    assert all(v == pytest.approx(0.0, abs=1e-9) for v in f.values())


def test_a_rigid_shift_is_homogeneous_and_one_way():
    ref = grid()
    f = features(ref, ref, ref + [3.0, -4.0])
    assert f["motion"] == pytest.approx(math.log1p(5.0))
    assert f["inhomogeneity"] == pytest.approx(0.0, abs=1e-4)
    assert f["direction_entropy"] == pytest.approx(0.0, abs=1e-9)
    # every marker moved 5 px from the reference: the contact grew, it did not shrink
    assert f["contact_shrink"] == 0.0
    assert f["rim_motion"] == pytest.approx(0.0, abs=1e-6)
    # a smooth affine deformation (stretch and turn) is homogeneous too
    angle = math.radians(3.0)
    a = 1.04 * np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    assert features(ref, ref, ref @ a.T + [1.0, 2.0])["inhomogeneity"] < 1e-4


def test_a_torn_field_is_inhomogeneous_and_its_directions_spread():
    ref = grid()
    rng = np.random.default_rng(3)
    torn = ref.copy()
    torn[::2] += [4.0, 0.0]  # every other marker drags, the rest stay
    f = features(ref, ref, torn)
    assert f["inhomogeneity"] > 0.5
    scattered = ref + rng.normal(0.0, 3.0, ref.shape)
    g = features(ref, ref, scattered)
    assert g["direction_entropy"] > 0.9  # every way about equally likely
    assert f["direction_entropy"] < 0.05  # all that moved went +x


def test_a_rim_that_slips_against_the_centre_is_partial_slip():
    ref = grid()
    contact = ref + [0.0, 3.0]  # the held contact: everything pressed 3 px down
    centre = ref.mean(axis=0)
    rim = np.hypot(*(ref - centre).T) > np.median(np.hypot(*(ref - centre).T))
    later = contact.copy()
    later[rim] += [2.0, 0.0]  # the rim slides on, the centre sticks
    assert features(ref, contact, later)["rim_motion"] > 0.8
    together = contact + [2.0, 0.0]
    assert features(ref, contact, together)["rim_motion"] == pytest.approx(0.0, abs=1e-6)


def test_a_shrinking_contact_and_a_fading_imprint():
    ref = grid()
    pressed = ref + [0.0, 2.0]
    half = pressed.copy()
    half[: len(ref) // 2] = ref[: len(ref) // 2]  # half the markers return: the contact halves
    f = features(ref, pressed, half, grey_change=20.0)
    assert f["contact_shrink"] == pytest.approx(0.5)
    assert f["fade"] == pytest.approx(math.log(21.0 / 2.0))  # mean |d| = 1 px
    # the same change with the image following the markers does not fade
    assert features(ref, pressed, half, grey_change=1.0)["fade"] == pytest.approx(0.0)


def test_image_change_of_identical_images_is_zero_and_grows_with_brightness():
    rng = np.random.default_rng(5)
    image = (rng.random((64, 80)) * 200).astype(np.uint8)
    assert image_change(image, image) == 0.0
    assert image_change(image, image + 10) == pytest.approx(10.0)


def test_probability_follows_the_model():
    model = SlipModel(
        mean=(0.0,) * 6, scale=(1.0,) * 6, weights=(2.0, 0, 0, 0, 0, 0), intercept=-1.0
    )
    x = np.array([0.5, 9.0, 9.0, 9.0, 9.0, 9.0])
    assert slip_probability(x, model) == pytest.approx(0.5)
    assert slip_probability(x * 1000, model) == pytest.approx(1.0)


def test_warm_up_frames_are_not_measured(affine):
    frames = motion_frames([affine(0.0)] * 14)
    detector = TactileSlipDetector(TactileParams(slip=TactileSlipParams(warmup_frames=3)))
    events = [detector.update(f) for f in frames]
    assert [e.reason for e in events[:3]] == ["warm-up"] * 3
    assert [e.reason for e in events[3:8]] == ["fewer than 5 frames in the window"] * 5
    assert all(e.valid for e in events[8:])
    assert all(0.0 <= e.magnitude_px <= 1.0 and not e.slip for e in events[8:])


def test_a_clip_shorter_than_the_window_is_not_judged(affine):
    frames = motion_frames([affine(0.0, 0.5 * k) for k in range(4)])
    detector = TactileSlipDetector(TactileParams(slip=TactileSlipParams(warmup_frames=0)))
    events = [detector.update(f) for f in frames]
    assert [e.valid for e in events] == [False] * 4
    assert {e.reason for e in events} == {"fewer than 5 frames in the window"}
    assert all(e.magnitude_px is None and not e.slip for e in events)


def test_a_reference_without_markers_is_reported_on_every_frame(affine):
    blank = np.full((240, 320, 3), 128, dtype=np.uint8)
    frames = [Frame(blank, None, 0.0, 0)] + motion_frames([affine(0.0)] * 8)[1:]
    detector = TactileSlipDetector(NO_WARMUP)
    events = [detector.update(f) for f in frames]
    assert not any(e.valid for e in events)
    assert all(e.reason.startswith("no markers on the reference frame 0") for e in events)
    detector.reset()  # a new stream with markers is judged again
    events = [detector.update(f) for f in motion_frames([affine(0.0)] * 8)]
    assert events[-1].valid


def test_sliding_contact_is_reported_in_its_direction(affine):
    # held for 10 frames, then the markers are dragged down 1 px per frame
    steps = [affine(0.0)] * 10 + [affine(0.0, 1.0 * k) for k in range(1, 15)]
    detector = TactileSlipDetector(NO_WARMUP)
    events = [detector.update(f) for f in motion_frames(steps)]
    moving = [e for e in events[15:] if e.valid]
    assert moving and all(e.direction_deg == pytest.approx(90.0, abs=5.0) for e in moving)


def test_threshold_decides_a_frame(affine):
    steps = [affine(0.0, 0.5 * k) for k in range(12)]
    frames = motion_frames(steps)
    always = SlipModel(mean=(0.0,) * 6, scale=(1.0,) * 6, weights=(0.0,) * 6, intercept=0.0)
    for threshold, fires in [(0.4, True), (0.6, False)]:
        params = TactileParams(slip=TactileSlipParams(warmup_frames=0, threshold_px=threshold))
        events = [TactileSlipDetector(params, model=always).update(f) for f in frames]
        # a fresh detector per frame never has a full window: nothing is judged
        assert not any(e.valid for e in events)
        detector = TactileSlipDetector(params, model=always)
        events = [detector.update(f) for f in frames]
        assert [e.slip for e in events if e.valid] == [fires] * 7


def test_a_clip_shorter_than_the_window_gets_one_line_naming_it(affine):
    frames = motion_frames([affine(0.0, 0.5 * k) for k in range(9)])
    detector = TactileSlipDetector(TactileParams())  # 6 warm-up frames, then 3 of 5
    verdict = judge_sequence((detector.update(f) for f in frames), name="cup/e1")
    assert not verdict.slip and verdict.probability is None and verdict.frame is None
    assert verdict.judged_frames == 0
    assert verdict.reason == "cup/e1: no frame judged: fewer than 5 frames in the window (9 frames)"
    assert "\n" not in verdict.reason
    only_warm_up = judge_sequence(
        (TactileSlipDetector(TactileParams()).update(f) for f in frames[:4]), name="short"
    )
    assert only_warm_up.reason == "short: no frame judged: warm-up (4 frames)"
    assert judge_sequence([], name="empty").reason == "empty: no frame judged: no frames (0 frames)"


def test_a_reference_without_markers_gets_one_line_naming_the_sequence(affine):
    blank = np.full((240, 320, 3), 128, dtype=np.uint8)
    frames = [Frame(blank, None, 0.0, 0)] + motion_frames([affine(0.0)] * 8)[1:]
    detector = TactileSlipDetector(NO_WARMUP)
    verdict = judge_sequence((detector.update(f) for f in frames), name="blank")
    assert verdict.judged_frames == 0 and not verdict.slip
    assert verdict.reason is not None
    assert verdict.reason.startswith("blank: no frame judged: no markers on the reference frame 0")


def test_the_sequence_verdict_is_its_most_slip_like_frame(affine):
    steps = [affine(0.0)] * 10 + [affine(0.0, 1.0 * k) for k in range(1, 8)]
    frames = motion_frames(steps)
    params = TactileParams(slip=TactileSlipParams(warmup_frames=0, smooth_frames=1))
    moving = SlipModel(
        mean=(0.0,) * 6, scale=(1.0,) * 6, weights=(4.0, 0, 0, 0, 0, 0), intercept=-2.0
    )
    events = _run(TactileSlipDetector(params, model=moving), frames)
    verdict = judge_sequence(events, name="drag")
    judged = [e for e in events if e.valid]
    best = max(judged, key=lambda e: e.magnitude_px)
    assert verdict.judged_frames == len(judged) == len(frames) - 5
    assert verdict.probability == best.magnitude_px and verdict.frame == best.frame
    assert verdict.frame >= 10  # the drag, not the held start
    assert verdict.slip and not any(e.slip for e in judged if e.frame < 10)
    assert verdict.reason is None


def _run(detector, frames):
    return [detector.update(f) for f in frames]


@pytest.mark.parametrize(
    "key, value",
    [("threshold_px", 1.5), ("threshold_px", 0.0), ("warmup_frames", -1), ("contact_px", 0.0)],
)
def test_bad_slip_params_are_refused(key, value):
    with pytest.raises(ConfigError, match=f"tactile.slip.{key}"):
        TactileSlipParams(**{key: value})
