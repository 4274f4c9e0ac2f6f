"""Tests of the generated textures: shapes, determinism, local texture, colours."""

from __future__ import annotations

import colorsys
from collections.abc import Callable

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from gripsight.errors import InputError
from gripsight.synthetic.physics.textures import (
    TEXTURE_KINDS,
    background_texture,
    make_texture,
    plain_colour,
    table_texture,
)

#: Standard deviation of the Laplacian of the grey image (grey levels) every object
#: texture must exceed; a flat image gives 0, the measured textures 38 or more.
MIN_LAPLACIAN_SD = 20.0

TextureMaker = Callable[[np.random.Generator, int], NDArray[np.uint8]]


def _grey(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    return np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), dtype=np.float32)


def _laplacian_sd(image: NDArray[np.uint8]) -> float:
    return float(np.std(cv2.Laplacian(_grey(image), cv2.CV_32F)))


def test_kinds() -> None:
    assert TEXTURE_KINDS == ("noise", "stripes", "checker", "label", "speckle")


@pytest.mark.parametrize("kind", TEXTURE_KINDS)
@pytest.mark.parametrize("size_px", [16, 97, 256])
def test_shape_and_dtype(kind: str, size_px: int) -> None:
    texture = make_texture(kind, np.random.default_rng(0), size_px=size_px)
    assert texture.shape == (size_px, size_px, 3)
    assert texture.dtype == np.uint8
    assert texture.flags["C_CONTIGUOUS"]


@pytest.mark.parametrize("kind", TEXTURE_KINDS)
def test_deterministic_given_the_seed(kind: str) -> None:
    a = make_texture(kind, np.random.default_rng(42))
    b = make_texture(kind, np.random.default_rng(42))
    c = make_texture(kind, np.random.default_rng(43))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("kind", TEXTURE_KINDS)
def test_every_kind_has_strong_local_texture(kind: str) -> None:
    flat = np.full((256, 256, 3), 128, dtype=np.uint8)
    assert _laplacian_sd(flat) == 0.0
    for seed in range(10):
        texture = make_texture(kind, np.random.default_rng(seed))
        assert _laplacian_sd(texture) > MIN_LAPLACIAN_SD, (kind, seed)


# Straight stripes have edges, not corners (but for the border); the Laplacian test
# covers them.
@pytest.mark.parametrize("kind", [kind for kind in TEXTURE_KINDS if kind != "stripes"])
def test_corners_everywhere_for_tracking(kind: str) -> None:
    # Corner trackers need structure all over the object, not in one corner.
    texture = make_texture(kind, np.random.default_rng(7), size_px=256)
    corners = cv2.goodFeaturesToTrack(_grey(texture), 400, 0.01, 6)
    assert corners is not None
    points = corners.reshape(-1, 2)
    quadrant = (points[:, 0] >= 128).astype(int) * 2 + (points[:, 1] >= 128).astype(int)
    assert set(quadrant.tolist()) == {0, 1, 2, 3}


@pytest.mark.parametrize("kind", TEXTURE_KINDS)
def test_textures_are_coloured(kind: str) -> None:
    texture = make_texture(kind, np.random.default_rng(3)).astype(np.int16)
    # Not a grey image: channels differ somewhere by a clear margin.
    spread = texture.max(axis=2) - texture.min(axis=2)
    assert np.percentile(spread, 90) > 20


def test_unknown_kind_raises_listing_kinds() -> None:
    with pytest.raises(InputError, match=r"kind: expected one of \['noise', 'stripes'"):
        make_texture("marble", np.random.default_rng(0))


@pytest.mark.parametrize("size_px", [0, 15, -3, 64.0, True])
def test_bad_size_raises(size_px: object) -> None:
    with pytest.raises(InputError, match="size_px: expected an integer >= 16"):
        make_texture("noise", np.random.default_rng(0), size_px=size_px)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="size_px"):
        table_texture(np.random.default_rng(0), size_px=size_px)  # type: ignore[arg-type]


def test_bad_rng_raises() -> None:
    with pytest.raises(InputError, match="rng: expected numpy.random.Generator"):
        make_texture("noise", 0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="rng"):
        plain_colour(None)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ plain colour


def test_plain_colour_is_saturated_rgba() -> None:
    for seed in range(200):
        colour = plain_colour(np.random.default_rng(seed))
        assert len(colour) == 4 and colour[3] == 1.0
        r, g, b, _ = colour
        assert all(0.0 <= c <= 1.0 for c in (r, g, b))
        _, saturation, value = colorsys.rgb_to_hsv(r, g, b)
        assert saturation >= 0.5 and value >= 0.4, colour


def test_plain_colour_deterministic_and_varied() -> None:
    assert plain_colour(np.random.default_rng(5)) == plain_colour(np.random.default_rng(5))
    colours = {plain_colour(np.random.default_rng(seed)) for seed in range(20)}
    assert len(colours) == 20
    hues = [colorsys.rgb_to_hsv(*c[:3])[0] for c in colours]
    assert max(hues) - min(hues) > 0.5


# ------------------------------------------------------------------------------ room and table


@pytest.mark.parametrize("maker", [background_texture, table_texture])
def test_background_and_table_shape_and_determinism(maker: TextureMaker) -> None:
    a = maker(np.random.default_rng(1), 512)
    b = maker(np.random.default_rng(1), 512)
    c = maker(np.random.default_rng(2), 512)
    assert a.shape == (512, 512, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert maker(np.random.default_rng(1), 64).shape == (64, 64, 3)


def test_background_is_calm_and_not_flat() -> None:
    for seed in range(5):
        grey = _grey(background_texture(np.random.default_rng(seed))).astype(np.float64)
        step = np.abs(np.diff(grey, axis=1)).mean()
        assert step < 6.0  # low contrast between neighbours
        assert grey.std() > 3.0  # but it is not one flat colour


def test_table_grain_runs_along_the_rows() -> None:
    for seed in range(5):
        texture = table_texture(np.random.default_rng(seed))
        grey = _grey(texture).astype(np.float64)
        along = np.abs(np.diff(grey, axis=1)).mean()
        across = np.abs(np.diff(grey, axis=0)).mean()
        assert across > 2.5 * along
        # Wood: red over green over blue on average.
        r, g, b = texture.reshape(-1, 3).mean(axis=0)
        assert r > g > b
