from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gripsight.errors import InputError
from gripsight.synthetic.physics.labels import LabelParams, label_trial

FPS = 30.0


def _poses(n: int) -> NDArray[np.float64]:
    return np.repeat(np.eye(4)[None], n, axis=0)


def _contacts(n: int, value: bool = True) -> NDArray[np.bool_]:
    return np.full((n, 2), value)


def _times(n: int) -> NDArray[np.float64]:
    return np.arange(n) / FPS


def test_an_object_that_moves_with_the_palm_does_not_slip() -> None:
    n = 30
    palm = _poses(n)
    palm[:, 2, 3] = np.linspace(0, 0.1, n)  # lifted 10 cm
    turns = Rotation.from_euler("z", np.linspace(0, 30, n)[:, None], degrees=True)
    palm[:, :3, :3] = turns.as_matrix()
    obj = palm.copy()
    obj[:, :3, 3] += palm[:, :3, :3] @ np.array([0.05, 0.0, 0.0])
    labels = label_trial(_times(n), palm, obj, _contacts(n), lift_start_s=0.1)
    assert not labels.slip
    assert labels.onset_frame is None
    assert not labels.slipping.any()
    assert labels.held_at_end
    assert labels.displacement_m.max() < 1e-12
    assert labels.rotation_deg.max() < 1e-6


def test_onset_is_the_first_frame_past_two_millimetres() -> None:
    n = 40
    palm = _poses(n)
    obj = _poses(n)
    # Slides down 0.5 mm a frame from frame 20: past 2 mm at frame 24 (2.5 mm).
    obj[20:, 2, 3] = -0.0005 * (np.arange(20, n) - 19)
    labels = label_trial(_times(n), palm, obj, _contacts(n), lift_start_s=0.3)
    assert labels.slip
    assert labels.onset_frame == 24
    # 0.5 mm a frame is 15 mm/s: moving at and after the onset, not before it.
    assert labels.slipping[24:].all()
    assert not labels.slipping[:24].any()
    assert labels.displacement_m[-1] == pytest.approx(0.0005 * 20)


def test_a_turn_past_two_degrees_is_slip_without_translation() -> None:
    n = 30
    palm = _poses(n)
    obj = _poses(n)
    obj[15:, :3, :3] = Rotation.from_euler("x", 3.0, degrees=True).as_matrix()
    labels = label_trial(_times(n), palm, obj, _contacts(n), lift_start_s=0.2)
    assert labels.slip and labels.onset_frame == 15
    assert labels.rotation_deg[-1] == pytest.approx(3.0)
    # It turned in one frame and then stayed: slipping at that frame only.
    assert labels.slipping.tolist() == [i == 15 for i in range(n)]


def test_motion_before_the_lift_is_not_slip() -> None:
    n = 30
    palm = _poses(n)
    obj = _poses(n)
    obj[:10, 1, 3] = np.linspace(0.02, 0.0, 10)  # pushed into place while closing
    labels = label_trial(_times(n), palm, obj, _contacts(n), lift_start_s=10 / FPS)
    assert labels.lift_frame == 10
    assert not labels.slip


def test_thresholds_come_from_params() -> None:
    n = 20
    palm, obj = _poses(n), _poses(n)
    obj[10:, 0, 3] = 0.0015
    default = label_trial(_times(n), palm, obj, _contacts(n), lift_start_s=0.0)
    strict = label_trial(
        _times(n), palm, obj, _contacts(n), lift_start_s=0.0, params=LabelParams(slip_m=0.001)
    )
    assert not default.slip
    assert strict.slip and strict.onset_frame == 10


def test_held_needs_both_fingers() -> None:
    n = 10
    contacts = _contacts(n)
    contacts[6:, 0] = False
    labels = label_trial(_times(n), _poses(n), _poses(n), contacts, lift_start_s=0.0)
    assert labels.held.tolist() == [True] * 6 + [False] * 4
    assert not labels.held_at_end


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"times_s": np.zeros(5)}, "strictly increasing"),
        ({"palm2world": np.zeros((4, 4, 4))}, r"palm2world: expected shape \(5, 4, 4\)"),
        ({"finger_contacts": np.ones((5, 3), bool)}, r"finger_contacts: expected shape \(5, 2\)"),
        ({"times_s": np.zeros(1)}, "N >= 2"),
    ],
)
def test_bad_input_says_what(change: dict[str, object], message: str) -> None:
    args: dict[str, object] = {
        "times_s": _times(5),
        "palm2world": _poses(5),
        "object2world": _poses(5),
        "finger_contacts": _contacts(5),
    }
    args.update(change)
    with pytest.raises(InputError, match=message):
        label_trial(**args, lift_start_s=0.0)  # type: ignore[arg-type]


def test_params_are_checked() -> None:
    with pytest.raises(InputError, match="simulate.labels.slip_m"):
        LabelParams(slip_m=0.0)
