from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from gripsight.errors import SourceError
from gripsight.frames import Frame
from gripsight.sinks.sequence import SequenceWriter
from gripsight.sources import (
    ImageFolderSource,
    SequenceSource,
    Source,
    VideoSource,
    open_source,
)


def make_sequence(folder: Path) -> Path:
    with SequenceWriter(folder, fps=20.0) as writer:
        for index in range(2):
            writer.write(Frame(np.full((4, 6, 3), index, np.uint8), None, 0.0, index))
    return folder


def make_video(path: Path) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 30.0, (32, 16))
    assert writer.isOpened()
    for index in range(5):
        writer.write(np.full((16, 32, 3), index * 40, np.uint8))
    writer.release()
    return path


def test_sequence_folder_and_json_file(tmp_path: Path) -> None:
    folder = make_sequence(tmp_path / "seq")
    source = open_source(folder)
    assert isinstance(source, SequenceSource)
    assert isinstance(source, Source)
    assert source.info.fps == 20.0
    from_json = open_source(folder / "sequence.json")
    assert isinstance(from_json, SequenceSource)
    assert from_json.info.path == folder
    assert isinstance(open_source(str(folder)), SequenceSource)


def test_image_folder(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((4, 4, 3), np.uint8))
    source = open_source(tmp_path, fps=12.0)
    assert isinstance(source, ImageFolderSource)
    assert source.info.fps == 12.0


def test_video_file(tmp_path: Path) -> None:
    source = open_source(make_video(tmp_path / "clip.mp4"), fps=7.0)
    assert isinstance(source, VideoSource)
    assert source.info.fps == 7.0
    assert len(list(source)) == 5


def test_nonexistent_path(tmp_path: Path) -> None:
    missing = tmp_path / "missing"
    with pytest.raises(SourceError, match=re.escape(f"{missing}: no such file or folder")):
        open_source(missing)


def test_unsupported_paths(tmp_path: Path) -> None:
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(SourceError, match=re.escape(str(text)) + ".*expected a sequence folder"):
        open_source(text)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SourceError, match=re.escape(str(empty)) + ": folder holds neither"):
        open_source(empty)
