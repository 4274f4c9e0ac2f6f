"""Where frames come from: recorded sequence folders, video files, image folders,
RealSense recordings and cameras, ROS bags.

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
    "open_camera",
    "BAG_EXTENSIONS",
]

#: ROS bag files: ROS 1 ``.bag``, ROS 2 storage files ``.db3`` and ``.mcap`` (a ROS 2 bag
#: is a folder holding one of these and ``metadata.yaml``).
BAG_EXTENSIONS = (".bag", ".db3", ".mcap")
#: Keywords only the ROS bag reader takes.
_BAG_OPTIONS = (
    "rgb_topic",
    "depth_topic",
    "gripper_topic",
    "camera_info_topic",
    "tolerance_s",
    "gripper_open_m",
    "gripper_closed_m",
)

_ACCEPTED = (
    "a sequence folder (holding sequence.json), a sequence.json file, "
    f"a folder of images ({', '.join(IMAGE_EXTENSIONS)}), "
    f"a video file ({', '.join(VIDEO_EXTENSIONS)}), "
    f"a RealSense recording or a ROS bag ({', '.join(BAG_EXTENSIONS)}, or a ROS 2 bag folder)"
)


def _is_ros2_bag_folder(path: Path) -> bool:
    return (path / "metadata.yaml").is_file() or any(
        p.suffix in (".db3", ".mcap") for p in path.iterdir()
    )


def _db3_topics(path: Path) -> list[str]:
    """Topic names of a rosbag2 SQLite file, read directly (librealsense writes bare
    ``.db3`` files without the ``metadata.yaml`` of a ROS 2 bag folder)."""
    import sqlite3

    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
            return [row[0] for row in db.execute("SELECT name FROM topics")]
    except sqlite3.Error:
        return []


def _is_realsense_recording(path: Path) -> bool:
    """True for a recording made by librealsense (its topics start with ``/device_``)."""
    if path.is_file() and path.suffix.lower() == ".db3":
        return any(name.startswith("/device_") for name in _db3_topics(path))
    import importlib.util

    if importlib.util.find_spec("rosbags") is None:
        if path.suffix.lower() == ".bag" and importlib.util.find_spec("pyrealsense2") is None:
            raise SourceError(
                f"{path}: reading .bag files needs rosbags (ROS bags) or pyrealsense2 "
                "(RealSense recordings): pip install 'gripsight[rosbag]' or "
                "'gripsight[realsense]'"
            )
        return path.suffix.lower() == ".bag"  # only pyrealsense2 can say
    from gripsight.sources.rosbag import list_topics

    # a RealSense .bag is a ROS 1 bag too: what rosbags cannot read, neither reader can
    return any(t.name.startswith("/device_") for t in list_topics(path))


def _open_bag(path: Path, kwargs: dict[str, Any]) -> Source:
    if _is_realsense_recording(path):
        from gripsight.sources.realsense import RealSenseSource

        unused = sorted(k for k in kwargs if k in _BAG_OPTIONS and kwargs[k] is not None)
        if unused:
            raise SourceError(
                f"{path}: a RealSense recording has no topics to choose; "
                f"{', '.join(unused)} apply to ROS bags"
            )
        rest = {k: v for k, v in kwargs.items() if k not in _BAG_OPTIONS}
        return RealSenseSource(path, **rest)
    from gripsight.sources.rosbag import RosbagSource

    return RosbagSource(path, **{k: v for k, v in kwargs.items() if v is not None})


def _plain_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Keywords for the file readers: the bag-only ones must be unset."""
    given = sorted(k for k in kwargs if k in _BAG_OPTIONS and kwargs[k] is not None)
    if given:
        raise SourceError(f"{', '.join(given)}: apply to ROS bags only")
    return {k: v for k, v in kwargs.items() if k not in _BAG_OPTIONS}


def open_source(path: str | os.PathLike[str], **kwargs: Any) -> Source:
    """Open a frame source, choosing the reader by what ``path`` is.

    Parameters
    ----------
    path : str or path-like
        - a folder holding ``sequence.json``: :class:`SequenceSource`;
        - a ``sequence.json`` file: :class:`SequenceSource` of its folder;
        - a folder of images: :class:`ImageFolderSource`;
        - a video file (by extension): :class:`VideoSource`;
        - a RealSense recording (``.bag``, or a librealsense rosbag2 recording):
          :class:`~gripsight.sources.realsense.RealSenseSource`;
        - any other ROS 1 ``.bag``, ROS 2 ``.db3`` / ``.mcap`` file or ROS 2 bag folder:
          :class:`~gripsight.sources.rosbag.RosbagSource`.
    **kwargs
        Passed to the chosen reader (``fps=`` for videos and image folders;
        ``rgb_topic``, ``depth_topic``, ``gripper_topic``, ``tolerance_s`` for ROS bags;
        None values are ignored).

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
    if source_path.suffix.lower() in BAG_EXTENSIONS and source_path.is_file():
        return _open_bag(source_path, kwargs)
    if source_path.is_dir() and not (source_path / "sequence.json").is_file():
        if _is_ros2_bag_folder(source_path):
            return _open_bag(source_path, kwargs)
    kwargs = _plain_kwargs(kwargs)
    if source_path.is_dir():
        if (source_path / "sequence.json").is_file():
            return SequenceSource(source_path, **kwargs)
        if list_images(source_path):
            return ImageFolderSource(source_path, **kwargs)
        raise SourceError(
            f"{source_path}: folder holds neither sequence.json nor images; expected {_ACCEPTED}"
        )
    if source_path.name == "sequence.json":
        return SequenceSource(source_path.parent, **kwargs)
    if source_path.suffix.lower() in VIDEO_EXTENSIONS:
        return VideoSource(source_path, **kwargs)
    raise SourceError(f"{source_path}: not a kind of path gripsight reads; expected {_ACCEPTED}")


def open_camera(serial: str | None = None, **kwargs: Any) -> Source:
    """A live RealSense camera (``serial`` picks one; None for the first found)."""
    from gripsight.sources.realsense import RealSenseSource

    return RealSenseSource(None, serial=serial, **kwargs)
