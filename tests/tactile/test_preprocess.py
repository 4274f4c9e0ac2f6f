import numpy as np
import pytest

from gripsight.config import ConfigError, RegionParams, TactilePreprocessParams
from gripsight.errors import InputError
from gripsight.tactile.preprocess import (
    normalise_contrast,
    preprocess_tactile,
    region_mask,
    to_grey,
)

from .conftest import pins, render


def test_rectangle_and_circle_regions():
    rect = region_mask((100, 200), RegionParams(shape="rectangle", box_px=(10, 20, 60, 50)))
    assert rect.sum() == 50 * 30 and rect[20, 10] and not rect[50, 10] and not rect[20, 60]
    circle = region_mask((100, 200), RegionParams(shape="circle"))
    assert circle[50, 100] and not circle[0, 0]
    assert abs(circle.sum() - np.pi * 50**2) / (np.pi * 50**2) < 0.03
    off = region_mask(
        (100, 200), RegionParams(shape="circle", centre_px=(20.0, 30.0), radius_px=5.0)
    )
    assert off[30, 20] and not off[30, 26]


def test_bad_regions_are_refused():
    with pytest.raises(ConfigError, match="box_px"):
        RegionParams(shape="rectangle", box_px=(10, 10, 5, 20))
    with pytest.raises(InputError, match="outside"):
        region_mask((100, 200), RegionParams(shape="rectangle", box_px=(300, 0, 400, 10)))


def test_binary_path_thresholds_and_cleans():
    image = to_grey(render(pins(), marker="bright", noise=0.0))
    speckled = image.copy()
    speckled[5, 5] = 255  # one bright pixel on the dark skin: opening removes it
    out = preprocess_tactile(
        speckled, params=TactilePreprocessParams(binary=True, threshold=100, kernel_px=4)
    )
    assert set(np.unique(out)) <= {0, 255}
    assert out[5, 5] == 0
    # the pins survive as white discs
    x, y = pins()[30]
    assert out[int(round(y)), int(round(x))] == 255
    grey = preprocess_tactile(speckled, params=TactilePreprocessParams())
    assert grey[5, 5] == 255 and len(np.unique(grey)) > 2


def test_brightening_and_mask():
    image = np.full((10, 10), 100, dtype=np.uint8)
    mask = np.zeros((10, 10), dtype=bool)
    mask[2:5, 2:5] = True
    out = preprocess_tactile(
        image, params=TactilePreprocessParams(brighten_gain=1.5, brighten_offset=10), mask=mask
    )
    assert out[3, 3] == 160 and out[0, 0] == 0
    assert image[3, 3] == 100  # input untouched


def test_normalise_contrast_removes_a_gain_change():
    image = to_grey(render(pins(), noise=0.0))
    brighter = to_grey(render(pins(), noise=0.0, gain=1.3))
    a, b = normalise_contrast(image), normalise_contrast(brighter)
    assert np.abs(a.astype(int) - b.astype(int)).mean() < 1.5
    assert np.abs(image.astype(int) - brighter.astype(int)).mean() > 10


def test_grey_input_checked():
    with pytest.raises(InputError, match="uint8"):
        to_grey(np.zeros((4, 4), dtype=np.float32))
