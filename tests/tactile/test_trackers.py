"""LK and blob tracking against a reference: known motions, borders, polarity."""

import numpy as np
import pytest

from gripsight.config import BlobParams, LKParams, TactileParams, TactilePreprocessParams
from gripsight.errors import InputError
from gripsight.synthetic.tactile import move_points
from gripsight.tactile import BlobTracker, LKTracker, TactileTracker, marker_polarity, to_grey

from .conftest import motion_frames, pins, render

MOTIONS = [(0.3, 0.0, 0.0), (2.7, -1.4, 0.0), (6.2, 3.1, 0.0), (0.0, 0.0, 3.0), (1.5, -2.0, 2.0)]


def _truth(points, affine):
    return move_points(points.astype(np.float64), affine) - points


@pytest.mark.parametrize(("dx", "dy", "angle"), MOTIONS)
def test_lk_recovers_known_rigid_motion(affine, dx, dy, angle):
    a = affine(dx, dy, angle)
    reference = to_grey(render(pins(), seed=1))
    moved = to_grey(render(move_points(pins(), a), seed=2))
    tracker = LKTracker()
    tracker.set_reference(reference)
    tracks = tracker.update(moved)
    assert len(tracks) >= 0.9 * tracker.initial_points
    error = np.linalg.norm(tracks.displacement_px - _truth(tracks.reference_xy, a), axis=1)
    assert np.median(error) < 0.1
    assert np.percentile(error, 95) < 0.1


@pytest.mark.parametrize(("dx", "dy", "angle"), MOTIONS)
def test_blobs_recover_known_rigid_motion(affine, dx, dy, angle):
    a = affine(dx, dy, angle)
    tracker = BlobTracker()
    tracker.set_reference(to_grey(render(pins(), seed=1)))
    matches = tracker.update(to_grey(render(move_points(pins(), a), seed=2)))
    assert len(matches) >= 0.9 * matches.markers
    error = np.linalg.norm(matches.displacement_px - _truth(matches.reference_xy, a), axis=1)
    assert np.median(error) < 0.1


def test_tracker_mean_translation_within_a_tenth_of_a_pixel(affine):
    steps = [affine(0.8 * i, -0.5 * i) for i in range(8)]  # 5.6 px, -3.5 px at the end
    tracker = TactileTracker()
    events = [tracker.update(f) for f in motion_frames(steps)]
    last = events[-1]
    assert last.lk_dx_px == pytest.approx(5.6, abs=0.1)
    assert last.lk_dy_px == pytest.approx(-3.5, abs=0.1)
    assert last.blob_dx_px == pytest.approx(5.6, abs=0.1)
    assert last.blob_dy_px == pytest.approx(-3.5, abs=0.1)


def test_markers_leaving_at_the_border_are_dropped(affine):
    # 40 px to the right in 4 px steps: the right-most columns of pins leave the image.
    steps = [affine(4.0 * i) for i in range(11)]
    frames = motion_frames(steps)
    lk = LKTracker(LKParams(redetect_fraction=0.0))
    blob = BlobTracker()
    lk.set_reference(to_grey(frames[0].colour))
    blob.set_reference(to_grey(frames[0].colour))
    for f in frames[1:]:
        tracks = lk.update(to_grey(f.colour))
        matches = blob.update(to_grey(f.colour))
    assert len(tracks) < lk.initial_points  # some were lost ...
    assert np.all(tracks.current_xy[:, 0] <= 319)
    assert np.median(tracks.displacement_px[:, 0]) == pytest.approx(
        40.0, abs=0.1
    )  # ... the rest exact
    assert len(matches) < matches.markers
    assert np.median(matches.displacement_px[:, 0]) == pytest.approx(40.0, abs=0.1)


def test_occluded_points_come_back_on_the_next_frame(affine):
    steps = [affine(1.0 * i) for i in range(10)]
    frames = motion_frames(steps)
    tracker = LKTracker()
    tracker.set_reference(to_grey(frames[0].colour))
    counts = []
    for i, f in enumerate(frames[1:], start=1):
        image = to_grey(f.colour)
        if i == 4:  # something covers the left half for one frame: its points are lost
            image = image.copy()
            image[:, :160] = 0
        tracks = tracker.update(image)
        counts.append(len(tracks))
    assert counts[3] < 0.7 * tracker.initial_points  # the covered frame
    assert counts[4] >= 0.9 * tracker.initial_points  # every frame on its own merits
    error = np.abs(tracks.displacement_px[:, 0] - 9.0)
    assert np.percentile(error, 95) < 0.1


def test_redetected_points_are_measured_from_the_reference(affine):
    # only the 30 strongest corners on the reference: a frame that loses some of them
    # re-detects others and tracks them back to the reference
    frames = motion_frames([affine(0.0), affine(3.0, 1.0)])
    tracker = LKTracker(LKParams(max_corners=30, redetect_fraction=0.99))
    tracker.set_reference(to_grey(frames[0].colour))
    image = to_grey(frames[1].colour).copy()
    image[:, :100] = 0
    tracks = tracker.update(image)
    assert tracks.added > 10
    new = tracks.ids >= 30  # re-detected ones get new numbers
    assert new.sum() == tracks.added
    # the cover's own edge makes corners too (not pins, off by about 0.6 px): the pins'
    new &= tracks.current_xy[:, 0] > 110
    assert new.sum() > 10
    error = np.linalg.norm(tracks.displacement_px[new] - np.array([3.0, 1.0]), axis=1)
    assert np.percentile(error, 95) < 0.1


def test_binary_and_grey_paths_agree_on_a_translation(affine):
    steps = [affine(0.0), affine(1.0), affine(2.0), affine(3.0)]
    frames = motion_frames(steps, noise=0.5)
    grey = TactileTracker()
    binary = TactileTracker(TactileParams(preprocess=TactilePreprocessParams(binary=True)))
    g = [grey.update(f) for f in frames][-1]
    b = [binary.update(f) for f in frames][-1]
    assert g.lk_dx_px == pytest.approx(3.0, abs=0.1)
    # binary frames quantise the pin edges: coarser, but the same motion
    assert b.lk_median_dx_px == pytest.approx(3.0, abs=0.5)
    assert b.blob_dx_px == pytest.approx(3.0, abs=0.5)
    assert b.brightness != g.brightness


@pytest.mark.parametrize("marker", ["dark", "bright"])
def test_polarity_found_and_tracked(affine, marker):
    image = to_grey(render(pins(), marker=marker))
    assert marker_polarity(image) == marker
    tracker = TactileTracker(methods=["blob"])
    frames = motion_frames([affine(0), affine(1.5, 1.0)], marker=marker)
    event = [tracker.update(f) for f in frames][-1]
    assert event.blob_dx_px == pytest.approx(1.5, abs=0.1)
    assert event.lk_dx_px is None  # not run


def test_identical_frames_give_zero_and_brightness_follows_gain(affine):
    frames = motion_frames([affine(0)] * 3, noise=0.0)
    tracker = TactileTracker()
    events = [tracker.update(f) for f in frames]
    assert events[-1].lk_dx_px == 0.0 and events[-1].blob_dx_px == 0.0
    brighter = TactileTracker(methods=["brightness"])
    a = brighter.update(motion_frames([affine(0)], noise=0.0)[0]).brightness
    from .conftest import frame

    b = brighter.update(frame(render(pins(), noise=0.0, gain=1.2), 1)).brightness
    assert b > a * 1.1


def test_reference_frame_and_errors(affine):
    frames = motion_frames([affine(0), affine(5.0), affine(6.0)])
    tracker = TactileTracker(TactileParams(reference_frame=1))
    events = [tracker.update(f) for f in frames]
    assert not events[0].valid and events[0].reason == "before the reference frame"
    assert events[2].lk_dx_px == pytest.approx(1.0, abs=0.1)
    with pytest.raises(InputError, match="expected some of"):
        TactileTracker(methods=["flow"])
    with pytest.raises(InputError, match="set_reference"):
        LKTracker().update(np.zeros((10, 10), np.uint8))
    resized = tracker.update(type(frames[0])(np.zeros((10, 10, 3), np.uint8), None, 1.0, 3))
    assert not resized.valid and resized.reason is not None and "size changed" in resized.reason


def test_blob_jump_beyond_the_gate_is_found_through_the_global_shift(affine):
    tracker = BlobTracker(BlobParams(max_match_px=2.0, marker="bright"))
    tracker.set_reference(to_grey(render(pins(), seed=1)))
    # a 9 px jump in one step (pitch 20): the common shift brings each marker within
    # the 2 px gate of its own blob, never of its neighbour's
    matches = tracker.update(to_grey(render(move_points(pins(), affine(9.0)), seed=2)))
    assert len(matches) >= 0.9 * matches.markers
    np.testing.assert_allclose(np.median(matches.displacement_px, axis=0), [9.0, 0.0], atol=0.1)
