"""Frames from a folder of still images (colour only)."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from gripsight.csvtable import check_regular_file
from gripsight.errors import InputError, SourceError
from gripsight.frames import ColourImage, Frame
from gripsight.sources.base import SourceInfo

__all__ = ["IMAGE_EXTENSIONS", "ImageFolderSource", "natural_sort_key", "read_colour_image"]

#: File name endings read as images (lower case, with the dot).
IMAGE_EXTENSIONS: tuple[str, ...] = (".png", ".jpg", ".jpeg", ".bmp")

_DIGITS = re.compile(r"(\d+)")


def natural_sort_key(name: str) -> tuple[tuple[int, int, str], ...]:
    """Key that sorts names with numbers in numeric order (``img2`` before ``img10``).

    Parameters
    ----------
    name : str
        A file name.

    Returns
    -------
    tuple
        Comparable key: digit runs compare as numbers, the rest case-insensitively.

    Examples
    --------
    >>> sorted(["img10.png", "img2.png", "img1.png"], key=natural_sort_key)
    ['img1.png', 'img2.png', 'img10.png']
    """
    parts = _DIGITS.split(name)
    return tuple(
        (1, int(part), part) if index % 2 else (0, 0, part.lower())
        for index, part in enumerate(parts)
    )


def read_bytes(path: Path) -> bytes:
    """Read a whole file, turning operating-system errors into :class:`SourceError`.

    Only a regular file is opened (a folder, FIFO or device is refused first).
    """
    check_regular_file(path, "file", error=SourceError)
    try:
        return path.read_bytes()
    except FileNotFoundError as err:
        raise SourceError(f"{path}: no such file") from err
    except OSError as err:
        raise SourceError(f"{path}: cannot read: {err.strerror or err}") from err


def read_colour_image(path: str | os.PathLike[str]) -> ColourImage:
    """Read an 8-bit colour image file and return it in RGB order.

    Grey images are expanded to three channels; an alpha channel is dropped.

    Parameters
    ----------
    path : str or path-like
        The image file (PNG, JPG, BMP, ...).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        The image in RGB order.

    Raises
    ------
    SourceError
        When the file is missing, cannot be decoded or is not 8-bit.
    """
    image_path = Path(path)
    data = np.frombuffer(read_bytes(image_path), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise SourceError(f"{image_path}: cannot decode as an image (corrupt or not an image)")
    if image.dtype != np.uint8:
        raise SourceError(f"{image_path}: expected an 8-bit colour image, got {image.dtype}")
    channels = 1 if image.ndim == 2 else int(image.shape[2])
    if channels == 1:
        rgb = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    elif channels == 3:
        rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    elif channels == 4:
        rgb = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    else:
        raise SourceError(
            f"{image_path}: expected 1, 3 or 4 channels, got {channels} channels"
        )
    result: ColourImage = np.ascontiguousarray(rgb)
    return result


def list_images(folder: Path) -> list[Path]:
    """The image files directly in ``folder``, sorted naturally by name."""
    try:
        entries = list(folder.iterdir())
    except OSError as err:
        raise SourceError(f"{folder}: cannot list folder: {err.strerror or err}") from err
    images = [
        entry
        for entry in entries
        if entry.suffix.lower() in IMAGE_EXTENSIONS
        and not entry.name.startswith(".")
        and entry.is_file()
    ]
    return sorted(images, key=lambda entry: natural_sort_key(entry.name))


class ImageFolderSource:
    """Frames from a folder of images, in natural name order; no depth.

    Parameters
    ----------
    path : str or path-like
        The folder. Files ending in ``.png``, ``.jpg``, ``.jpeg`` or ``.bmp`` are frames,
        sorted naturally (``frame2`` before ``frame10``); other files are ignored.
    fps : float
        Frame rate in frames per second; frame ``i`` is stamped ``i / fps`` seconds.

    Raises
    ------
    SourceError
        When the path is not a folder or holds no images. While iterating: when an
        image cannot be decoded or differs in size from the first one.
    InputError
        When ``fps`` is not positive.
    """

    def __init__(self, path: str | os.PathLike[str], *, fps: float = 30.0) -> None:
        folder = Path(path)
        if not (math.isfinite(fps) and fps > 0):
            raise InputError(f"fps: expected a positive number, got {fps}")
        if not folder.is_dir():
            raise SourceError(f"{folder}: expected a folder of images, got no such folder")
        self._paths = tuple(list_images(folder))
        if not self._paths:
            raise SourceError(
                f"{folder}: expected image files ({', '.join(IMAGE_EXTENSIONS)}), "
                "found none"
            )
        self._folder = folder
        self.info = SourceInfo(path=folder, fps=float(fps), frames=len(self._paths))

    @property
    def paths(self) -> tuple[Path, ...]:
        """The image files, in frame order."""
        return self._paths

    def __iter__(self) -> Iterator[Frame]:
        fps = self.info.fps
        first_size: tuple[int, int] | None = None
        for index, image_path in enumerate(self._paths):
            colour = read_colour_image(image_path)
            size = (colour.shape[0], colour.shape[1])
            if first_size is None:
                first_size = size
            elif size != first_size:
                raise SourceError(
                    f"{image_path}: expected size {first_size[1]}x{first_size[0]} like "
                    f"{self._paths[0].name}, got {size[1]}x{size[0]}"
                )
            yield Frame(colour=colour, depth=None, stamp_s=index / fps, index=index)

    def __repr__(self) -> str:
        return f"ImageFolderSource({str(self._folder)!r}, fps={self.info.fps})"
