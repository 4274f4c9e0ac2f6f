"""End-to-end behaviour of the S0 detector on scenes with known motion."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import pytest

from gripsight.config import FilterParams, FlowParams, SlipParams
from gripsight.events import SlipEvent
from gripsight.frames import Frame
from gripsight.slip.detector import SlipDetector

from .conftest import SceneFn


def S0(**kwargs: Any) -> SlipParams:
    """S0's detector as these tests of its behaviour expect: Farneback with S0's values in
    the object box, every mask pixel voting and a 1 px threshold (the defaults use DIS,
    with their own threshold, and vote with a sample of a large mask)."""
    kwargs.setdefault("flow", FlowParams(method="farneback"))
    kwargs.setdefault("threshold_px", 1.0)
    kwargs.setdefault("vote_pixels", 0)
    return SlipParams(**kwargs)


def run(frames: Iterable[Frame], params: SlipParams | None = None, camera: str = "eye-in-hand"
        ) -> list[SlipEvent]:
    detector = SlipDetector(params or S0(), camera=camera)  # type: ignore[arg-type]
    return [detector.update(f) for f in frames]


def slips(events: list[SlipEvent]) -> list[int]:
    return [e.frame for e in events if e.slip]


def test_identical_frames_give_no_slip(scene: SceneFn) -> None:
    events = run(scene(12))
    assert events[0].valid is False and events[0].reason == "first frame"
    assert all(e.valid for e in events[1:])
    assert slips(events) == []


def test_vertical_slip_is_detected_with_its_direction(scene: SceneFn) -> None:
    events = run(scene(20, object_motion=lambda i: (0.0, 2.0 * max(0, i - 10))))
    assert slips(events)[0] == 11
    assert all(e.slip for e in events[11:])
    first = events[11]
    assert first.layer == 1
    assert first.direction_deg == pytest.approx(90.0, abs=5.0)
    assert first.magnitude_px == pytest.approx(2.0, abs=0.3)
    assert slips(events[:11]) == []


def test_upward_slip_points_up(scene: SceneFn) -> None:
    events = run(scene(14, object_motion=lambda i: (0.0, -2.0 * max(0, i - 10))))
    assert slips(events) == [11, 12, 13]
    assert events[12].direction_deg == pytest.approx(-90.0, abs=5.0)


def test_one_sided_horizontal_squeeze_is_not_slip(scene: SceneFn) -> None:
    # One finger pushes a compliant object sideways: its texture moves right ~1 px/frame.
    def push(i: int) -> tuple[float, float]:
        return (1.0 * max(0, i - 4), 0.0)

    events = run(scene(16, object_motion=push), S0(threshold_px=0.5))
    assert slips(events) == []
    assert all(e.direction_deg is not None and abs(e.direction_deg) < 25 for e in events[6:])
    # The motion is seen: with no horizontal band it is called slip.
    band_off = run(scene(16, object_motion=push),
                   S0(threshold_px=0.5, horizontal_band_deg=0.0))
    assert slips(band_off) == list(range(5, 16))


def test_symmetric_squeeze_needs_the_axis_test(scene: SceneFn) -> None:
    # Both fingers squeeze: the texture stretches about the centre by 1.5 % a frame, the
    # two halves move apart horizontally and S0's mean direction is undefined.
    def stretch(i: int) -> float:
        return 1.0 + 0.015 * max(0, i - 4)

    mean = run(scene(16, squeeze=stretch), S0(threshold_px=0.5))
    axis = run(scene(16, squeeze=stretch), S0(threshold_px=0.5, horizontal_test="axis"))
    assert slips(mean) != []  # S0 as published is fooled
    assert slips(axis) == []
    # ... while the axis test still sees a vertical slip.
    down = run(scene(14, object_motion=lambda i: (0.0, 2.0 * max(0, i - 10))),
               S0(horizontal_test="axis"))
    assert slips(down) == [11, 12, 13]


def test_thirty_percent_occlusion_is_still_detected(scene: SceneFn) -> None:
    events = run(scene(14, object_motion=lambda i: (0.0, 2.0 * max(0, i - 10)), occlusion=0.3))
    assert slips(events) == [11, 12, 13]


def test_sixty_percent_occlusion_is_not(scene: SceneFn) -> None:
    events = run(scene(14, object_motion=lambda i: (0.0, 2.0 * max(0, i - 10)), occlusion=0.6))
    assert slips(events) == []


def test_slow_slip_is_caught_only_by_the_eight_frame_layer(scene: SceneFn) -> None:
    # 0.2 px a frame: layer 1 sees 0.2, layer 2 0.4, layer 4 0.8, layer 8 1.6 > 1.0 px.
    def slow(i: int) -> tuple[float, float]:
        return (0.0, 0.2 * max(0, i - 2))

    events = run(scene(40, object_motion=slow))
    fired = [e for e in events if e.slip]
    assert fired, "the slow slip was missed"
    assert {e.layer for e in fired} == {8}
    # Without the 8-frame layer the same slip goes unseen.
    assert slips(run(scene(40, object_motion=slow), S0(layers=(1, 2, 4)))) == []


def test_filter_smooths_the_extra_layers(scene: SceneFn) -> None:
    def late(i: int) -> tuple[float, float]:
        return (0.0, 0.2 * max(0, i - 20))

    filtered = run(scene(50, object_motion=late))
    raw = run(scene(50, object_motion=late), S0(filter=FilterParams(enabled=False)))
    # Unfiltered, layer 8 fires as soon as it sees 8 frames of motion; filtered, later.
    assert slips(raw)[0] < slips(filtered)[0]


def test_moving_background_outside_the_mask_is_not_slip(scene: SceneFn) -> None:
    events = run(scene(20, background_motion=lambda i: (3.0 * i, 4.0 * i)))
    assert all(e.valid for e in events[1:])
    assert slips(events) == []


def test_no_depth_is_reported_when_asked(scene: SceneFn) -> None:
    from gripsight.config import BackgroundParams

    params = S0(background=BackgroundParams(missing_depth="invalid"))
    events = run(scene(3, depth=False), params)
    assert [e.reason for e in events] == ["first frame", "no depth", "no depth"]
    assert not any(e.valid for e in events)


def test_without_depth_the_whole_frame_is_judged(scene: SceneFn) -> None:
    # No depth mask: the whole view is judged. A still view gives no slip; a view that
    # moves as a whole does.
    still = run(scene(6, depth=False))
    assert all(e.valid for e in still[1:]) and slips(still) == []

    def everything(i: int) -> tuple[float, float]:
        return (0.0, 2.0 * max(0, i - 3))

    moving = run(scene(8, object_motion=everything, background_motion=everything, depth=False))
    assert slips(moving) == [4, 5, 6, 7]


def test_no_object_is_reported(scene: SceneFn) -> None:
    frames = []
    for f in scene(3):
        assert f.depth is not None
        speck = np.full_like(f.depth, 2.0)
        speck[100:102, 100:102] = 0.2  # near, but too small to survive the morphology
        frames.append(Frame(f.colour, speck, f.stamp_s, f.index))
    events = run(frames, S0())
    assert [e.reason for e in events[1:]] == ["no object pixels"] * 2


def _with_depth(frames: Iterable[Frame], value: float) -> list[Frame]:
    out = []
    for f in frames:
        assert f.depth is not None
        out.append(Frame(f.colour, np.full_like(f.depth, value), f.stamp_s, f.index))
    return out


@pytest.mark.parametrize("missing", [0.0, np.nan])
def test_a_frame_without_any_depth_reading_is_not_judged(scene: SceneFn, missing: float) -> None:
    # S0 counts a pixel without a reading as near (no_reading_as_near): a frame with no
    # reading at all would be one whole-frame mask. It carries no information instead.
    frames = list(scene(6, object_motion=lambda i: (0.0, 2.0 * i)))
    frames[2:4] = _with_depth(frames[2:4], missing)
    detector = SlipDetector(S0())
    assert detector.params.background.no_reading_as_near
    analyses = [detector.analyse(f) for f in frames]
    events = [a.event for a in analyses]
    assert [e.reason for e in events[2:4]] == ["no depth readings"] * 2
    assert not any(e.valid for e in events[2:4])
    assert all(a.object is not None and a.object.mask is None for a in analyses[2:4])
    assert events[4].valid and events[5].valid  # judged again once depth is back


def test_a_frame_with_everything_beyond_range_is_not_judged(scene: SceneFn) -> None:
    frames = _with_depth(scene(3), 2.0)
    events = run(frames, S0())
    assert [e.reason for e in events[1:]] == [
        "nothing within range: no depth reading nearer than 0.3 m"
    ] * 2
    assert not any(e.valid for e in events)


def test_crop_gives_the_same_verdicts_as_full_frame(scene: SceneFn) -> None:
    from gripsight.config import FlowParams

    def motion(i: int) -> tuple[float, float]:
        return (0.0, 1.5 * max(0, i - 8))

    cropped = run(scene(14, object_motion=motion))
    full = run(scene(14, object_motion=motion),
               S0(flow=FlowParams(method="farneback", crop_to_mask=False)))
    assert slips(cropped) == slips(full)
    for a, b in zip(cropped[1:], full[1:], strict=True):
        assert a.magnitude_px == pytest.approx(b.magnitude_px, abs=0.05)


def _moved(frames: Iterable[Frame], offsets: np.ndarray) -> list[Frame]:
    import cv2

    out = []
    for f in frames:
        dx, dy = (float(v) for v in offsets[f.index])
        m = np.float32([[1, 0, dx], [0, 1, dy]])
        colour = cv2.warpAffine(f.colour, m, (f.width, f.height), borderMode=cv2.BORDER_REPLICATE)
        assert f.depth is not None
        depth = cv2.warpAffine(f.depth, m, (f.width, f.height), flags=cv2.INTER_NEAREST,
                               borderMode=cv2.BORDER_REPLICATE)
        out.append(Frame(colour, depth, f.stamp_s, f.index))
    return out


def test_external_camera_is_stabilised_on_the_gripper(scene: SceneFn) -> None:
    from gripsight.config import StabiliseParams

    # An external camera sees the arm lift: gripper and object rise together, 2 px a
    # frame from frame 5, with a one-pixel wobble. Relative to the gripper, nothing slips.
    rng = np.random.default_rng(11)
    lift = np.array([[0.0, -2.0 * max(0, i - 5)] for i in range(20)])
    lift += rng.integers(-1, 2, size=lift.shape)
    raw_track = StabiliseParams(
        template_box_px=(130, 110, 60, 60),
        filter=FilterParams(order=2, cutoff_hz=10.0, enabled=False),
    )
    shaken = run(_moved(scene(20), lift), camera="eye-in-hand")
    stabilised = run(_moved(scene(20), lift), S0(stabilise=raw_track), camera="external")
    assert len(slips(shaken)) > 5
    assert slips(stabilised) == []
    # "auto" stabilises only an external camera; "on" forces it.
    forced = run(_moved(scene(20), lift), S0(stabilise=StabiliseParams(
        mode="on", template_box_px=(130, 110, 60, 60), filter=raw_track.filter)))
    assert slips(forced) == []


def test_stabiliser_filter_removes_rounding_jitter() -> None:
    from gripsight.config import StabiliseParams
    from gripsight.slip.temporal import StreamingLowpass

    # Template matching reports whole pixels: a still gripper reads as 0 or 1 at random.
    rng = np.random.default_rng(5)
    track = rng.integers(0, 2, size=300).astype(float)
    f = StreamingLowpass(StabiliseParams().filter)
    smooth = np.array([f.step(v)[0] for v in track])
    assert smooth[100:].std() < track.std() / 5


def _synthetic_params(scene: object) -> SlipParams:
    import dataclasses

    from gripsight.config import FingerParams
    from gripsight.synthetic.grasp import finger_calibration

    left, right = finger_calibration(scene)  # type: ignore[arg-type]
    return dataclasses.replace(
        S0(), fingers=FingerParams(left_closure_to_x_px=left, right_closure_to_x_px=right)
    )


def test_wrist_lift_off_a_textured_table_is_not_slip() -> None:
    import dataclasses

    from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene

    scene = dataclasses.replace(demo_scene(), frames=70, slip_onset_frame=None)
    source = SyntheticGraspSource(scene)
    detector = SlipDetector(_synthetic_params(scene))
    table_in_mask = 0
    events = []
    for frame in source:
        analysis = detector.analyse(frame)
        events.append(analysis.event)
        obj = analysis.object
        if 30 < frame.index < 45 and obj is not None and obj.mask is not None:
            assert frame.depth is not None
            # Table pixels: near enough to pass the depth mask, above the box (row 220).
            near_table = (frame.depth[:215] < 0.30) & obj.mask[:215]
            table_in_mask += int(near_table.sum())
    # The table really is inside the object mask while it slides down the image ...
    assert table_in_mask > 1000
    # ... and the box, still between the fingers, outvotes it.
    assert slips(events) == []
    assert all(e.valid for e in events[1:])


def test_demo_sample_slip_is_found_at_its_onset() -> None:
    from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene

    scene = demo_scene()
    source = SyntheticGraspSource(scene)
    events = run(source, _synthetic_params(scene))
    onset = source.info.label.onset_frame
    assert onset is not None
    fired = slips(events)
    assert fired and 0 <= fired[0] - onset <= 2
    assert all(events[i].slip for i in range(onset + 1, onset + 15))


def test_analyse_layer_on_a_known_shift() -> None:
    from gripsight.slip.detector import analyse_layer, mask_box

    from .conftest import make_texture, shifted

    tex = make_texture(8, (400, 500))
    a, b = shifted(tex, 0, 0, (240, 320)), shifted(tex, 1.0, -1.5, (240, 320))
    mask = np.zeros((240, 320), bool)
    mask[60:200, 80:260] = True
    vote, direction, flow = analyse_layer(a, b, mask, params=S0(), box=mask_box(mask))
    assert vote.voters > 0.9 * mask.sum()
    assert vote.magnitude_px == pytest.approx(np.hypot(1.0, 1.5), abs=0.15)
    assert direction is not None
    assert direction.direction_deg == pytest.approx(np.degrees(np.arctan2(-1.5, 1.0)), abs=3)
    assert flow.shape[:2] == mask_box(mask)[3:1:-1]


def _full_frame_lift_pair() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two 640x480 grey frames, content moved by (0.6, 2.0) px, and a mask over most of
    the frame (what a real lift can give)."""
    from .conftest import make_texture, shifted

    tex = make_texture(12, (600, 760))
    a, b = shifted(tex, 0, 0, (480, 640)), shifted(tex, 0.6, 2.0, (480, 640))
    rows, cols = np.mgrid[0:480, 0:640]
    mask = ((cols - 320) / 330.0) ** 2 + ((rows - 300) / 300.0) ** 2 <= 1.0
    return a, b, mask


def test_the_vote_on_a_sample_of_a_large_mask_is_close_to_every_pixel() -> None:
    import dataclasses

    from gripsight.slip.detector import analyse_layer, mask_box

    a, b, mask = _full_frame_lift_pair()
    params = SlipParams()  # DIS, 4096 voting pixels
    assert 0 < params.vote_pixels < mask.sum() // 50
    every = dataclasses.replace(params, vote_pixels=0)
    vote, direction, _ = analyse_layer(a, b, mask, params=params, box=mask_box(mask))
    full, full_dir, flow = analyse_layer(a, b, mask, params=every, box=mask_box(mask))
    assert direction is not None and full_dir is not None
    assert vote.magnitude_px == pytest.approx(full.magnitude_px, rel=0.02)
    assert vote.voters == pytest.approx(full.voters, rel=0.02)
    assert abs(direction.direction_deg - full_dir.direction_deg) < 2.0
    # The same flow, so the same sample twice.
    again = analyse_layer(a, b, mask, params=params, box=mask_box(mask))
    assert again[0] == vote and again[1] == direction


def test_the_paper_preset_votes_with_every_mask_pixel() -> None:
    from gripsight.config import preset_config
    from gripsight.slip.detector import analyse_layer
    from gripsight.slip.voting import vote_and_direction

    paper = preset_config("paper").slip
    assert paper.vote_pixels == 0
    a, b, mask = _full_frame_lift_pair()
    vote, direction, flow = analyse_layer(a, b, mask, params=paper)
    # The flow comes back zero outside the mask: the vote over every mask pixel of it.
    expected, expected_dir = vote_and_direction(flow[mask], max_pixels=paper.direction_pixels)
    assert vote == expected and direction == expected_dir
    assert vote.voters > 0.9 * mask.sum()


@pytest.mark.parametrize("flow", [
    {"method": "farneback", "scale": 0.5},
    {"method": "dis", "dis_preset": "fast"},
    {"method": "dis", "dis_preset": "medium", "scale": 0.5},
])
def test_faster_flow_settings_recover_a_known_shift_in_full_size_pixels(flow: dict) -> None:
    from gripsight.config import FlowParams
    from gripsight.slip.detector import analyse_layer, mask_box

    from .conftest import make_texture, shifted

    tex = make_texture(8, (400, 500), blur_px=2.5)
    a, b = shifted(tex, 0, 0, (240, 320)), shifted(tex, 0.0, 2.0, (240, 320))
    mask = np.zeros((240, 320), bool)
    mask[60:200, 80:260] = True
    params = S0(flow=FlowParams(**flow))
    vote, direction, _ = analyse_layer(a, b, mask, params=params, box=mask_box(mask))
    assert vote.magnitude_px == pytest.approx(2.0, abs=0.2)
    assert direction is not None and direction.direction_deg == pytest.approx(90.0, abs=5)


def test_demo_slip_with_dis_at_half_size() -> None:
    import dataclasses

    from gripsight.config import FlowParams
    from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene

    scene = demo_scene()
    params = dataclasses.replace(
        _synthetic_params(scene), flow=FlowParams(method="dis", dis_preset="fast", scale=0.5)
    )
    events = run(SyntheticGraspSource(scene), params)
    fired = slips(events)
    assert scene.slip_onset_frame is not None
    assert fired and 0 <= fired[0] - scene.slip_onset_frame <= 2


@pytest.mark.slow  # slow: S0's full-frame Farneback on the 640x480 demo, twice (about 30 s)
def test_early_stop_keeps_the_verdicts_and_skips_layers_after_the_first_firing() -> None:
    import dataclasses

    from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene

    scene = demo_scene()
    every = _synthetic_params(scene)
    early = dataclasses.replace(every, early_stop=True)
    full_detector, early_detector = SlipDetector(every), SlipDetector(early)
    full_slips, early_slips, skipped = [], [], 0
    for frame in SyntheticGraspSource(scene):
        full = full_detector.analyse(frame)
        fast = early_detector.analyse(frame)
        full_slips.append(full.event.slip)
        early_slips.append(fast.event.slip)
        if fast.event.slip:
            # The last layer run is the one that fired; none after it ran.
            assert fast.layers[-1].fired
            assert not any(r.fired for r in fast.layers[:-1])
            skipped += len(full.layers) - len(fast.layers)
    assert sum(full_slips) > 20
    assert skipped > 0
    assert full_slips.index(True) == early_slips.index(True)
    # A held filter only shortens the lagging tail after the motion stops (the extra
    # layers' low-pass keeps every-layer runs firing for frames after the slip ends).
    assert scene.slip_onset_frame is not None
    end = scene.slip_onset_frame + scene.slip_frames
    differ = [i for i, (a, b) in enumerate(zip(full_slips, early_slips, strict=True)) if a != b]
    assert all(i > end and full_slips[i] and not early_slips[i] for i in differ)


def test_default_detector_finds_the_demo_slip_and_nothing_before() -> None:
    import dataclasses

    from gripsight.config import FingerParams
    from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene, finger_calibration

    scene = demo_scene()
    left, right = finger_calibration(scene)
    params = dataclasses.replace(
        SlipParams(), fingers=FingerParams(left_closure_to_x_px=left, right_closure_to_x_px=right)
    )
    assert params.flow.method == "dis"
    events = run(SyntheticGraspSource(scene), params)
    assert scene.slip_onset_frame is not None
    fired = slips(events)
    assert fired and 0 <= fired[0] - scene.slip_onset_frame <= 2
    # Through grasp and lift (the table sliding through the mask) the still box stays
    # far under the threshold.
    before = [e.magnitude_px for e in events[1 : scene.slip_onset_frame]]
    assert max(m for m in before if m is not None) < params.threshold_px / 4
