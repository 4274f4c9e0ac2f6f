"""The one adapter from a generated scene to the :class:`~gripsight.sources.base.Source`
protocol."""

from __future__ import annotations

from collections.abc import Iterator

from gripsight.errors import InputError
from gripsight.frames import Frame
from gripsight.sources.base import SourceInfo

__all__ = ["SceneSource"]


class SceneSource:
    """A generated scene as a frame source: ``info`` and frame ``index`` on demand.

    A scene module subclasses it and writes :meth:`frame_at`; iterating renders the frames
    one at a time, so memory does not grow with the length of the scene, and rendering
    the same index twice gives the same frame (every scene is seeded).

    Parameters
    ----------
    info : SourceInfo
        ``frames`` must be set: a generated scene knows its length.
    """

    def __init__(self, info: SourceInfo) -> None:
        if info.frames is None or info.frames < 0:
            raise InputError(f"info.frames: expected the scene's frame count, got {info.frames}")
        self.info = info

    def __len__(self) -> int:
        return int(self.info.frames or 0)

    def __iter__(self) -> Iterator[Frame]:
        for index in range(len(self)):
            yield self.frame_at(index)

    def frame_at(self, index: int) -> Frame:
        """Frame ``index`` of the scene, in ``[0, len(self))``."""
        raise NotImplementedError
