"""Where frames come from: recorded sequence folders, video files, image folders.

:func:`open_source` picks the right reader for a path.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from gripsight.errors import SourceError
from gripsight.sources.base import (
    CameraPlacement,
    ObjectInfo,
    SequenceLabel,
    Source,
    SourceInfo,
)
from gripsight.sources.images import IMAGE_EXTENSIONS, ImageFolderSource, list_images
from gripsight.sources.sequence import SequenceSource
from gripsight.sources.video import VIDEO_EXTENSIONS, VideoSource

__all__ = [
    "CameraPlacement",
    "ObjectInfo",
    "SequenceLabel",
    "Source",
    "SourceInfo",
    "SequenceSource",
    "VideoSource",
    "ImageFolderSource",
    "open_source",
]

_ACCEPTED = (
    "a sequence folder (holding sequence.json), a sequence.json file, "
    f"a folder of images ({', '.join(IMAGE_EXTENSIONS)}) "
    f"or a video file ({', '.join(VIDEO_EXTENSIONS)})"
)


def open_source(path: str | os.PathLike[str], **kwargs: Any) -> Source:
    """Open a frame source, choosing the reader by what ``path`` is.

    Parameters
    ----------
    path : str or path-like
        - a folder holding ``sequence.json``: :class:`SequenceSource`;
        - a ``sequence.json`` file: :class:`SequenceSource` of its folder;
        - a folder of images: :class:`ImageFolderSource`;
        - a video file (by extension): :class:`VideoSource`.
    **kwargs
        Passed to the chosen reader (``fps=`` for videos and image folders).

    Returns
    -------
    Source
        The opened source; nothing is decoded until it is iterated.

    Raises
    ------
    SourceError
        When the path does not exist or is none of the kinds above, or the chosen reader
        rejects it.
    """
    source_path = Path(path)
    if not source_path.exists():
        raise SourceError(f"{source_path}: no such file or folder")
    if source_path.is_dir():
        if (source_path / "sequence.json").is_file():
            return SequenceSource(source_path, **kwargs)
        if list_images(source_path):
            return ImageFolderSource(source_path, **kwargs)
        raise SourceError(
            f"{source_path}: folder holds neither sequence.json nor images; "
            f"expected {_ACCEPTED}"
        )
    if source_path.name == "sequence.json":
        return SequenceSource(source_path.parent, **kwargs)
    if source_path.suffix.lower() in VIDEO_EXTENSIONS:
        return VideoSource(source_path, **kwargs)
    raise SourceError(f"{source_path}: not a kind of path gripsight reads; expected {_ACCEPTED}")
