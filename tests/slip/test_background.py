import numpy as np
import pytest

from gripsight.config import BackgroundParams, FingerParams
from gripsight.errors import InputError
from gripsight.frames import GripperState
from gripsight.slip.background import FingerModel, mask_outside_fingers, remove_background


def test_depth_threshold_and_no_reading() -> None:
    d = np.array([[0.10, 0.29, 0.31, 1.0, np.nan, 0.0]], np.float32)
    near = remove_background(d, params=BackgroundParams(max_depth_m=0.30))
    assert near.tolist() == [[True, True, False, False, True, True]]
    strict = remove_background(d, params=BackgroundParams(no_reading_as_near=False))
    assert strict.tolist() == [[True, True, False, False, False, False]]


def test_finger_spline_passes_through_calibration() -> None:
    left = ((0.0, 40.0), (0.3, 100.0), (0.6, 180.0), (1.0, 300.0))
    right = ((0.0, 600.0), (0.5, 450.0), (1.0, 340.0))
    model = FingerModel.from_params(
        FingerParams(left_closure_to_x_px=left, right_closure_to_x_px=right)
    )
    for closure, x in left:
        assert model.positions_px(GripperState(closure, 0.0))[0] == pytest.approx(x)
    lx, rx = model.positions_px(GripperState(0.45, 0.5))
    assert 100 < lx < 180 and rx == pytest.approx(450.0)


def test_mass_correction_opens_the_estimate() -> None:
    left = ((0.0, 40.0), (1.0, 300.0))
    base = FingerModel.from_params(FingerParams(left_closure_to_x_px=left))
    corrected = FingerModel.from_params(
        FingerParams(left_closure_to_x_px=left, closure_per_kg=0.1)
    )
    state = GripperState(0.5, 0.5, object_mass_kg=1.0)
    assert base.positions_px(state)[0] == pytest.approx(170.0)
    # 0.1 closure per kg * 1 kg: read as 0.4 -> 40 + 0.4 * 260
    assert corrected.positions_px(state)[0] == pytest.approx(144.0)


def test_bad_calibration_is_refused() -> None:
    with pytest.raises(InputError, match="strictly increasing"):
        FingerModel.from_params(FingerParams(left_closure_to_x_px=((0.5, 1.0), (0.2, 2.0))))
    with pytest.raises(InputError, match="at least two"):
        FingerModel.from_params(FingerParams(left_closure_to_x_px=((0.5, 1.0),)))


def test_mask_outside_fingers() -> None:
    mask = np.ones((4, 10), bool)
    out = mask_outside_fingers(mask, 2.0, 6.0)
    assert out[0].tolist() == [False, False, True, True, True, True, True, False, False, False]
    assert mask.all()  # input untouched
    assert mask_outside_fingers(mask, None, None).all()
