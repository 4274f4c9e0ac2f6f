from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from gripsight.errors import InputError, SourceError
from gripsight.sources.images import ImageFolderSource, natural_sort_key


def write_rgb(path: Path, rgb: np.ndarray) -> None:
    assert cv2.imwrite(str(path), np.ascontiguousarray(rgb[:, :, ::-1]))


def test_natural_order_and_exact_colour(tmp_path: Path) -> None:
    rng = np.random.default_rng(9)
    images = {}
    for number in (10, 2, 1):
        rgb = rng.integers(0, 256, size=(6, 8, 3), dtype=np.uint8)
        images[number] = rgb
        write_rgb(tmp_path / f"img{number}.png", rgb)
    (tmp_path / "notes.txt").write_text("not an image")
    source = ImageFolderSource(tmp_path, fps=4.0)
    assert [p.name for p in source.paths] == ["img1.png", "img2.png", "img10.png"]
    assert source.info.frames == 3
    frames = list(source)
    for frame, number in zip(frames, (1, 2, 10), strict=True):
        np.testing.assert_array_equal(frame.colour, images[number])
        assert frame.depth is None
    assert [frame.stamp_s for frame in frames] == [0.0, 0.25, 0.5]


def test_mixed_extensions_and_grey(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "a.bmp"), np.full((4, 4), 77, np.uint8))
    cv2.imwrite(str(tmp_path / "b.JPG"), np.full((4, 4, 3), 120, np.uint8))
    cv2.imwrite(str(tmp_path / "c.jpeg"), np.full((4, 4, 3), 10, np.uint8))
    frames = list(ImageFolderSource(tmp_path))
    assert len(frames) == 3
    assert frames[0].colour.shape == (4, 4, 3)
    assert (frames[0].colour == 77).all()


def test_natural_sort_key() -> None:
    names = ["f10.png", "F2.png", "f1.png", "f1a.png"]
    assert sorted(names, key=natural_sort_key) == ["f1.png", "f1a.png", "F2.png", "f10.png"]


def test_empty_folder(tmp_path: Path) -> None:
    folder = tmp_path / "empty"
    folder.mkdir()
    (folder / "readme.txt").write_text("nothing")
    with pytest.raises(SourceError, match=re.escape(str(folder)) + ": expected image files"):
        ImageFolderSource(folder)


def test_not_a_folder(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match=re.escape(str(tmp_path / "nope"))):
        ImageFolderSource(tmp_path / "nope")


def test_corrupt_image_and_size_change(tmp_path: Path) -> None:
    write_rgb(tmp_path / "0.png", np.zeros((4, 4, 3), np.uint8))
    bad = tmp_path / "1.png"
    bad.write_bytes(np.random.default_rng(13).bytes(300))
    with pytest.raises(SourceError, match=re.escape(str(bad)) + ": cannot decode"):
        list(ImageFolderSource(tmp_path))
    write_rgb(bad, np.zeros((5, 4, 3), np.uint8))
    with pytest.raises(SourceError, match=re.escape(str(bad)) + ": expected size 4x4"):
        list(ImageFolderSource(tmp_path))


def test_bad_fps(tmp_path: Path) -> None:
    write_rgb(tmp_path / "0.png", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InputError, match="fps"):
        ImageFolderSource(tmp_path, fps=-1.0)
