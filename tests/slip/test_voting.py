import numpy as np
import pytest

from gripsight.slip.voting import flow_direction, is_horizontal, vote_slip


def test_majority_magnitude_is_the_kth_largest_voter() -> None:
    mags = np.array([0, 0, 0, 5, 4, 3, 2, 1], np.float32)  # five voters
    vote = vote_slip(mags, majority=0.5)
    assert vote.voters == 5
    assert vote.magnitude_px == 4.0  # k = floor(5 * 0.5) = 2: second largest
    assert vote.fires(3.9) and not vote.fires(4.0)


def test_zero_pixels_do_not_vote_but_a_floor_can_drop_more() -> None:
    mags = np.array([0] * 90 + [2.0] * 10, np.float32)
    assert vote_slip(mags).magnitude_px == 2.0  # the still, untextured 90 % abstain
    low = np.array([0.05] * 60 + [2.0] * 40, np.float32)
    assert vote_slip(low).magnitude_px == pytest.approx(0.05)
    assert vote_slip(low, min_magnitude_px=0.1).magnitude_px == 2.0


def test_no_voters() -> None:
    vote = vote_slip(np.zeros(10, np.float32))
    assert vote.voters == 0 and not vote.fires(0.0)


def test_direction_averages_unit_vectors_across_the_wrap() -> None:
    # Vectors pointing left, just above and below the x axis: angles +179 and -179.
    angles = np.radians(np.array([179.0, -179.0] * 50))
    dx, dy = np.cos(angles).astype(np.float32), np.sin(angles).astype(np.float32)
    d = flow_direction(dx, dy, np.ones_like(dx))
    assert d is not None
    assert abs(abs(d.direction_deg) - 180.0) < 1e-3
    assert d.coherence == pytest.approx(np.cos(np.radians(1.0)), abs=1e-4)


def test_direction_uses_the_largest_magnitudes() -> None:
    # 10 strong pixels point down, 100 weak ones right; only the 10 strongest count.
    dx = np.array([0.0] * 10 + [0.5] * 100, np.float32)
    dy = np.array([3.0] * 10 + [0.0] * 100, np.float32)
    d = flow_direction(dx, dy, np.hypot(dx, dy), max_pixels=10)
    assert d is not None and d.direction_deg == pytest.approx(90.0)
    d_all = flow_direction(dx, dy, np.hypot(dx, dy), max_pixels=10_000)
    assert d_all is not None and d_all.direction_deg < 10.0


@pytest.mark.parametrize(
    "angle, expected",
    [(0, True), (25, True), (26, False), (90, False), (-90, False), (155, True),
     (154, False), (180, True), (-170, True), (-120, False)],
)
def test_horizontal_band(angle: float, expected: bool) -> None:
    assert is_horizontal(angle, 25.0) is expected


@pytest.mark.parametrize(("floor", "max_pixels"), [(0.0, 10_000), (0.5, 10_000), (0.0, 300)])
def test_one_pass_vote_and_direction_agree_with_the_two_functions(
    floor: float, max_pixels: int
) -> None:
    from gripsight.slip.voting import vote_and_direction

    rng = np.random.default_rng(3)
    flow = rng.normal(0.0, 1.0, (2000, 2)).astype(np.float32)
    flow[:400] = 0.0  # still pixels do not vote
    flow[400:1400] += np.array([0.3, 1.2], np.float32)  # a drift to find
    dx, dy = flow[:, 0], flow[:, 1]
    magnitude = np.hypot(dx, dy)
    expected_vote = vote_slip(magnitude, min_magnitude_px=floor)
    voting = magnitude > floor
    expected_dir = flow_direction(dx[voting], dy[voting], magnitude[voting],
                                  max_pixels=max_pixels)
    vote, direction = vote_and_direction(flow, min_magnitude_px=floor, max_pixels=max_pixels)
    assert vote.voters == expected_vote.voters
    assert vote.magnitude_px == pytest.approx(expected_vote.magnitude_px, rel=1e-6)
    assert direction is not None and expected_dir is not None
    assert direction.direction_deg == pytest.approx(expected_dir.direction_deg, abs=1e-4)
    assert direction.coherence == pytest.approx(expected_dir.coherence, abs=1e-6)
    assert direction.axis_deg == pytest.approx(expected_dir.axis_deg, abs=1e-4)


def test_one_pass_vote_without_voters() -> None:
    from gripsight.slip.voting import vote_and_direction

    vote, direction = vote_and_direction(np.zeros((50, 2), np.float32))
    assert (vote.voters, vote.magnitude_px, direction) == (0, 0.0, None)


def test_sampled_pixels_are_a_deterministic_regular_stride() -> None:
    from gripsight.slip.voting import sample_pixels

    index = np.flatnonzero(np.ones((480, 640), bool))
    sample = sample_pixels(index, vote_pixels=4096)
    assert sample.size == 4096 and sample[0] == 0
    steps = np.diff(sample)
    assert set(steps.tolist()) == {75}  # 307200 / 4096 = 75 exactly
    assert np.array_equal(sample, sample_pixels(index, vote_pixels=4096))  # no random draw
    odd = sample_pixels(index[:100_003], vote_pixels=4096)
    assert odd.size == 4096 and set(np.diff(odd).tolist()) <= {24, 25}
    # 0, or a mask no larger than the budget: every pixel.
    assert sample_pixels(index, vote_pixels=0) is index
    assert sample_pixels(index[:4096], vote_pixels=4096).size == 4096


def _large_mask_flow() -> tuple[np.ndarray, np.ndarray]:
    """Flow of a 640x480 frame and a mask over most of it: a box slipping down and to
    the right with noise, a table sliding straight down above it, still pixels between."""
    rng = np.random.default_rng(11)
    rows, cols = np.mgrid[0:480, 0:640]
    mask = ((cols - 320) / 330.0) ** 2 + ((rows - 300) / 300.0) ** 2 <= 1.0
    flow = np.zeros((480, 640, 2), np.float32)
    box = rows >= 200
    flow[box] = np.array([0.8, 2.6], np.float32)
    flow[rows < 150] = np.array([0.0, 4.0], np.float32)
    flow += rng.normal(0.0, 0.4, flow.shape).astype(np.float32)
    flow[(rows >= 150) & (rows < 200)] = 0.0  # untextured band: no flow, no vote
    return flow, mask


def test_sampled_vote_is_close_to_the_every_pixel_vote_on_a_large_mask() -> None:
    from gripsight.slip.voting import sample_pixels, vote_and_direction

    flow, mask = _large_mask_flow()
    every = np.flatnonzero(mask)
    assert every.size > 250_000
    pairs = flow.reshape(-1, 2)
    full_vote, full_dir = vote_and_direction(pairs[every])
    sample = sample_pixels(every, vote_pixels=4096)
    vote, direction = vote_and_direction(pairs[sample], population=every.size)
    assert full_dir is not None and direction is not None
    assert vote.magnitude_px == pytest.approx(full_vote.magnitude_px, rel=0.02)
    assert vote.voters == pytest.approx(full_vote.voters, rel=0.02)
    assert abs(direction.direction_deg - full_dir.direction_deg) < 2.0
    assert direction.coherence == pytest.approx(full_dir.coherence, abs=0.02)
    assert abs(direction.axis_deg - full_dir.axis_deg) < 2.0
    # The direction comes from the same fraction of the strongest pixels: the table's
    # straight-down flow, the largest here, gives it in both.
    assert full_dir.direction_deg == pytest.approx(90.0, abs=3.0)


def test_a_sample_stands_for_its_population_in_the_direction() -> None:
    from gripsight.slip.voting import vote_and_direction

    # 10 % strong pixels pointing down, the rest weaker pointing right. With max_pixels
    # at 10 % of the population the direction is straight down, sampled or not.
    flow = np.zeros((1000, 2), np.float32)
    flow[::10] = (0.0, 3.0)
    flow[flow[:, 1] == 0] = (1.0, 0.0)
    _, whole = vote_and_direction(flow, max_pixels=100)
    _, sampled = vote_and_direction(flow, max_pixels=1000, population=10_000)
    assert whole is not None and sampled is not None
    assert whole.direction_deg == pytest.approx(90.0)
    assert sampled.direction_deg == pytest.approx(90.0)
