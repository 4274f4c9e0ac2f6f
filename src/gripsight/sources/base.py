"""What every frame source provides: an iterator of :class:`~gripsight.frames.Frame` and
what is known about the recording as a whole."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from gripsight.frames import CameraPlacement, Frame, Intrinsics

__all__ = ["CameraPlacement", "SequenceLabel", "ObjectInfo", "SourceInfo", "Source"]


@dataclass(frozen=True)
class SequenceLabel:
    """Sequence-level ground truth (``sequence.json`` ``label``)."""

    slip: bool | None = None
    onset_frame: int | None = None
    held_at_end: bool | None = None


@dataclass(frozen=True)
class ObjectInfo:
    """What is known of the grasped object (``sequence.json`` ``object``)."""

    name: str | None = None
    textured: bool | None = None
    transparent: bool | None = None
    compliant: bool | None = None


@dataclass(frozen=True, kw_only=True)
class SourceInfo:
    """What a source knows about its recording before the first frame is read.

    Parameters
    ----------
    path : Path or None
        Where the frames come from (None for generated sources).
    fps : float
        Nominal frame rate in frames per second.
    frames : int or None
        Number of frames, when known in advance.
    width, height : int or None
        Image size in pixels, when known in advance.
    camera : {"eye-in-hand", "external"}
        Where the camera is mounted.
    """

    path: Path | None
    fps: float
    frames: int | None = None
    width: int | None = None
    height: int | None = None
    has_depth: bool = False
    depth_scale: float | None = None
    intrinsics: Intrinsics | None = None
    camera: CameraPlacement = "eye-in-hand"
    label: SequenceLabel = field(default_factory=SequenceLabel)
    object: ObjectInfo = field(default_factory=ObjectInfo)
    extra: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Source(Protocol):
    """A stream of frames. Iterating reads lazily: memory does not grow with length.

    Iterating a second time starts again from the first frame where the source allows it
    (files do; a live camera does not).
    """

    info: SourceInfo

    def __iter__(self) -> Iterator[Frame]: ...
