"""Scenes with known motion for the slip tests."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from gripsight.frames import Frame

H, W = 240, 320


def make_texture(seed: int, shape: tuple[int, int], blur_px: float = 1.5) -> NDArray[np.uint8]:
    """Smoothed random texture with strong gradients everywhere."""
    rng = np.random.default_rng(seed)
    noise = rng.random(shape).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), blur_px)
    smooth = (smooth - smooth.min()) / (smooth.max() - smooth.min())
    return (smooth * 255).astype(np.uint8)


def shifted(texture: NDArray[np.uint8], dx: float, dy: float, size: tuple[int, int]) -> NDArray[
    np.uint8
]:
    """The (H, W) window of ``texture`` whose content moved by (dx, dy), sub-pixel."""
    h, w = size
    oy, ox = (texture.shape[0] - h) // 2, (texture.shape[1] - w) // 2
    matrix = np.float32([[1, 0, dx - ox], [0, 1, dy - oy]])
    return cv2.warpAffine(texture, matrix, (w, h), flags=cv2.INTER_CUBIC,
                          borderMode=cv2.BORDER_REFLECT)


SceneFn = Callable[..., Iterator[Frame]]


def build_scene(
    frames: int,
    object_motion: Callable[[int], tuple[float, float]] = lambda i: (0.0, 0.0),
    background_motion: Callable[[int], tuple[float, float]] = lambda i: (0.0, 0.0),
    occlusion: float = 0.0,
    squeeze: Callable[[int], float] | None = None,
    depth: bool = True,
) -> Iterator[Frame]:
    obj_tex = make_texture(1, (H + 200, W + 200))
    bg_tex = make_texture(2, (H + 200, W + 200), blur_px=2.5)
    occ_tex = make_texture(3, (H, W))
    x0, x1, y0 = 90, 230, 90  # object box: columns x0..x1, rows y0..bottom
    region = np.zeros((H, W), bool)
    region[y0:, x0:x1] = True
    occ = np.zeros((H, W), bool)
    if occlusion > 0:
        occ[y0:, x0 : x0 + round((x1 - x0) * occlusion)] = True
    for i in range(frames):
        odx, ody = object_motion(i)
        obj = shifted(obj_tex, odx, ody, (H, W))
        if squeeze is not None:
            s = squeeze(i)
            cx = (x0 + x1) / 2
            m = np.float32([[s, 0, cx * (1 - s)], [0, 1, 0]])
            obj = cv2.warpAffine(obj, m, (W, H), flags=cv2.INTER_CUBIC,
                                 borderMode=cv2.BORDER_REFLECT)
        bdx, bdy = background_motion(i)
        grey = shifted(bg_tex, bdx, bdy, (H, W)) // 2
        grey[region] = obj[region]
        grey[occ] = occ_tex[occ]
        d = np.full((H, W), 1.2, np.float32)
        d[region] = 0.2
        yield Frame(
            colour=np.dstack([grey, grey, grey]),
            depth=d if depth else None,
            stamp_s=i / 30.0,
            index=i,
        )


@pytest.fixture
def scene() -> SceneFn:
    """Build frames: a textured object near the camera at the bottom centre, a textured
    background far away, each moving by a per-frame offset; optional still occluder
    covering a fraction of the object from the left."""
    return build_scene
