from pathlib import Path

import numpy as np
import pytest

from gripsight.config import FlowParams
from gripsight.slip.flow import compute_flow, endpoint_error, to_grey

from .conftest import make_texture, shifted

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "flow" / "rubberwhale"


def read_flo(path: Path) -> np.ndarray:
    with open(path, "rb") as fh:
        tag = np.fromfile(fh, np.float32, 1)[0]
        assert tag == np.float32(202021.25)
        w, h = np.fromfile(fh, np.int32, 2)
        return np.fromfile(fh, np.float32, 2 * w * h).reshape(h, w, 2)


@pytest.mark.parametrize("dx, dy", [(1.5, -0.7), (0.0, 2.0), (-3.0, 0.0)])
def test_known_translation_is_recovered(dx: float, dy: float) -> None:
    tex = make_texture(5, (400, 480))
    a = shifted(tex, 0, 0, (240, 320))
    b = shifted(tex, dx, dy, (240, 320))
    flow = compute_flow(a, b)
    inner = flow[40:-40, 40:-40]
    assert np.median(inner[..., 0]) == pytest.approx(dx, abs=0.1)
    assert np.median(inner[..., 1]) == pytest.approx(dy, abs=0.1)


def test_identical_frames_give_zero_flow() -> None:
    a = make_texture(6, (120, 160))
    magnitude = np.hypot(*np.moveaxis(compute_flow(a, a), -1, 0))
    # Farneback leaves a trace at the image border; inside, identical frames give no flow.
    assert magnitude[20:-20, 20:-20].max() < 1e-3
    assert np.percentile(magnitude, 99) < 0.05


@pytest.fixture(scope="module")
def rubberwhale() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Grey frames, ground-truth flow and its valid mask (Middlebury RubberWhale)."""
    import cv2

    if not DATA.exists():
        pytest.skip("shared/data not beside the checkout")
    f1 = to_grey(cv2.cvtColor(cv2.imread(str(DATA / "frame1.png")), cv2.COLOR_BGR2RGB))
    f2 = to_grey(cv2.cvtColor(cv2.imread(str(DATA / "frame2.png")), cv2.COLOR_BGR2RGB))
    truth = read_flo(DATA / "flow_gt.flo")
    valid = (np.abs(truth[..., 0]) < 1e9) & (np.abs(truth[..., 1]) < 1e9)
    return f1, f2, truth, valid


def test_rubberwhale_endpoint_error(rubberwhale: tuple[np.ndarray, ...]) -> None:
    f1, f2, truth, valid = rubberwhale
    epe = endpoint_error(compute_flow(f1, f2, params=FlowParams(method="farneback")), truth, valid)
    zero = endpoint_error(np.zeros_like(truth), truth, valid)
    # Measured 0.361 px with S0's Farneback values (zero flow: 1.256 px).
    assert epe < 0.40
    assert epe < zero / 3


@pytest.mark.parametrize("preset", ["ultrafast", "fast", "medium"])
def test_dis_recovers_a_known_translation(preset: str) -> None:
    tex = make_texture(5, (400, 480))
    a = shifted(tex, 0, 0, (240, 320))
    b = shifted(tex, 1.5, -0.7, (240, 320))
    flow = compute_flow(a, b, params=FlowParams(method="dis", dis_preset=preset))  # type: ignore[arg-type]
    inner = flow[40:-40, 40:-40]
    assert np.median(inner[..., 0]) == pytest.approx(1.5, abs=0.1)
    assert np.median(inner[..., 1]) == pytest.approx(-0.7, abs=0.1)


@pytest.mark.parametrize("preset, bound", [("ultrafast", 0.60), ("fast", 0.50), ("medium", 0.30)])
def test_dis_rubberwhale_endpoint_error(
    rubberwhale: tuple[np.ndarray, ...], preset: str, bound: float
) -> None:
    f1, f2, truth, valid = rubberwhale
    params = FlowParams(method="dis", dis_preset=preset)  # type: ignore[arg-type]
    # Reference EPEs in shared/data: ultrafast 0.537, fast 0.440, medium 0.225 px.
    assert endpoint_error(compute_flow(f1, f2, params=params), truth, valid) < bound
