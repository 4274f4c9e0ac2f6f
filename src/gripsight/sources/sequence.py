"""Frames from a recorded sequence folder (format ``gripsight-sequence/1``).

The layout is described in ``spec/sequence-format.md``: ``sequence.json``, colour as
``rgb/NNNNNN.png`` (or ``.jpg``) or one video file ``rgb.mp4`` / ``rgb.avi`` /
``rgb.mkv``, optional 16-bit ``depth/NNNNNN.png``, optional ``gripper.csv`` and
``labels.csv``. :class:`~gripsight.sinks.sequence.SequenceWriter` writes it.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import cv2
import numpy as np

from gripsight.csvtable import Rows, cell_float, file_kind, parse_csv
from gripsight.errors import InputError, SourceError
from gripsight.frames import ColourImage, DepthImage, Frame, GripperState, Intrinsics
from gripsight.sources.base import (
    CameraPlacement,
    ObjectInfo,
    SequenceLabel,
    SourceInfo,
)
from gripsight.sources.images import read_bytes, read_colour_image
from gripsight.sources.video import iter_video_colour, probe_video

__all__ = [
    "SEQUENCE_FORMAT",
    "DEFAULT_DEPTH_SCALE_M",
    "SEQUENCE_VIDEO_NAMES",
    "GRIPPER_COLUMNS",
    "LABEL_COLUMNS",
    "SequenceSource",
    "read_depth_image",
]

#: The ``format`` string of ``sequence.json`` this module reads.
SEQUENCE_FORMAT = "gripsight-sequence/1"
#: Metres per depth unit when ``sequence.json`` gives no ``depth_scale`` (millimetres,
#: the TUM RGB-D / RealSense convention).
DEFAULT_DEPTH_SCALE_M = 0.001
#: Video files that may hold the colour stream instead of ``rgb/``.
SEQUENCE_VIDEO_NAMES: tuple[str, ...] = ("rgb.mp4", "rgb.avi", "rgb.mkv")
#: Required columns of ``gripper.csv``, in order; ``object_mass_kg`` may follow.
GRIPPER_COLUMNS: tuple[str, ...] = ("frame", "stamp_s", "left_closure", "right_closure")
GRIPPER_MASS_COLUMN = "object_mass_kg"
#: Label columns ``labels.csv`` may hold besides ``frame``.
LABEL_COLUMNS: tuple[str, ...] = ("slipping", "held")
#: Colour frame files accepted in ``rgb/``.
RGB_EXTENSIONS: tuple[str, ...] = (".png", ".jpg", ".jpeg")
CAMERA_PLACEMENTS: tuple[str, ...] = ("eye-in-hand", "external")
INTRINSICS_KEYS: tuple[str, ...] = ("width", "height", "fx", "fy", "cx", "cy")
KNOWN_KEYS: frozenset[str] = frozenset(
    {"format", "fps", "frames", "depth_scale", "intrinsics", "camera", "label", "object"}
)


@dataclass(frozen=True)
class _GripperRow:
    stamp_s: float
    state: GripperState
    line: int


# --------------------------------------------------------------------------- json


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _describe(value: object) -> str:
    text = json.dumps(value) if isinstance(value, str | int | float | bool) else None
    return f"{type(value).__name__} {text}" if text is not None else type(value).__name__


def _load_json(path: Path) -> dict[str, Any]:
    try:
        text = read_bytes(path).decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise SourceError(f"{path}: expected UTF-8 text, got undecodable bytes") from err
    try:
        document = json.loads(text)
    except json.JSONDecodeError as err:
        raise SourceError(
            f"{path}: invalid JSON at line {err.lineno} column {err.colno}: {err.msg}"
        ) from err
    if not isinstance(document, dict):
        raise SourceError(f"{path}: expected a JSON object, got {_describe(document)}")
    return cast(dict[str, Any], document)


def _optional_bool(path: Path, where: str, value: object) -> bool | None:
    if value is None or isinstance(value, bool):
        return value
    raise SourceError(f"{path}: {where}: expected true, false or null, got {_describe(value)}")


def _check_keys(path: Path, where: str, document: Mapping[str, Any], allowed: set[str]) -> None:
    unknown = sorted(set(document) - allowed)
    if unknown:
        raise SourceError(
            f"{path}: {where}: expected keys among {sorted(allowed)}, got unknown {unknown}"
        )


def _parse_intrinsics(path: Path, value: object) -> Intrinsics | None:
    if value is None:
        return None
    if not isinstance(value, dict):
        raise SourceError(f"{path}: intrinsics: expected an object, got {_describe(value)}")
    _check_keys(path, "intrinsics", value, set(INTRINSICS_KEYS))
    missing = [key for key in INTRINSICS_KEYS if key not in value]
    if missing:
        raise SourceError(
            f"{path}: intrinsics: expected keys {list(INTRINSICS_KEYS)}, missing {missing}"
        )
    for key in ("width", "height"):
        if not isinstance(value[key], int) or isinstance(value[key], bool):
            raise SourceError(
                f"{path}: intrinsics.{key}: expected an integer, got {_describe(value[key])}"
            )
    for key in ("fx", "fy", "cx", "cy"):
        if not _is_number(value[key]) or not math.isfinite(value[key]):
            raise SourceError(
                f"{path}: intrinsics.{key}: expected a number, got {_describe(value[key])}"
            )
    try:
        return Intrinsics(
            width=value["width"],
            height=value["height"],
            fx=float(value["fx"]),
            fy=float(value["fy"]),
            cx=float(value["cx"]),
            cy=float(value["cy"]),
        )
    except InputError as err:
        raise SourceError(f"{path}: {err}") from err


def _parse_label(path: Path, value: object) -> SequenceLabel:
    if value is None:
        return SequenceLabel()
    if not isinstance(value, dict):
        raise SourceError(f"{path}: label: expected an object, got {_describe(value)}")
    _check_keys(path, "label", value, {"slip", "onset_frame", "held_at_end"})
    onset = value.get("onset_frame")
    if onset is not None and (not isinstance(onset, int) or isinstance(onset, bool) or onset < 0):
        raise SourceError(
            f"{path}: label.onset_frame: expected a frame number >= 0 or null, "
            f"got {_describe(onset)}"
        )
    return SequenceLabel(
        slip=_optional_bool(path, "label.slip", value.get("slip")),
        onset_frame=onset,
        held_at_end=_optional_bool(path, "label.held_at_end", value.get("held_at_end")),
    )


def _parse_object(path: Path, value: object) -> ObjectInfo:
    if value is None:
        return ObjectInfo()
    if not isinstance(value, dict):
        raise SourceError(f"{path}: object: expected an object, got {_describe(value)}")
    _check_keys(path, "object", value, {"name", "textured", "transparent", "compliant"})
    name = value.get("name")
    if name is not None and not isinstance(name, str):
        raise SourceError(f"{path}: object.name: expected a string, got {_describe(name)}")
    return ObjectInfo(
        name=name,
        textured=_optional_bool(path, "object.textured", value.get("textured")),
        transparent=_optional_bool(path, "object.transparent", value.get("transparent")),
        compliant=_optional_bool(path, "object.compliant", value.get("compliant")),
    )


# --------------------------------------------------------------------------- csv


def _read_csv(path: Path) -> tuple[list[str], Rows]:
    """Header cells and ``(line number, cells)`` of each non-blank row."""
    try:
        text = read_bytes(path).decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise SourceError(f"{path}: expected UTF-8 text, got undecodable bytes") from err
    return parse_csv(path, text, error=SourceError)


def _cell_frame(path: Path, line: int, text: str, frames: int | None) -> int:
    try:
        frame = int(text)
    except ValueError:
        raise SourceError(
            f"{path}: line {line}: frame: expected a frame number, got {text!r}"
        ) from None
    if frame < 0 or (frames is not None and frame >= frames):
        expected = f"0 to {frames - 1}" if frames is not None else ">= 0"
        raise SourceError(f"{path}: line {line}: frame: expected {expected}, got {frame}")
    return frame


def _cell_float(path: Path, line: int, column: str, text: str) -> float:
    return cell_float(path, line, column, text, error=SourceError)


def _check_row_length(path: Path, line: int, cells: list[str], header: list[str]) -> None:
    if len(cells) != len(header):
        raise SourceError(
            f"{path}: line {line}: expected {len(header)} values ({','.join(header)}), "
            f"got {len(cells)}"
        )


def _check_duplicate(path: Path, line: int, frame: int, seen: Mapping[int, object]) -> None:
    if frame in seen:
        raise SourceError(f"{path}: line {line}: frame {frame} appears more than once")


def _load_gripper(path: Path, frames: int | None) -> dict[int, _GripperRow]:
    header, rows = _read_csv(path)
    expected = list(GRIPPER_COLUMNS)
    if header != expected and header != [*expected, GRIPPER_MASS_COLUMN]:
        raise SourceError(
            f"{path}: expected header {','.join(expected)}[,{GRIPPER_MASS_COLUMN}], "
            f"got {','.join(header)}"
        )
    result: dict[int, _GripperRow] = {}
    for line, cells in rows:
        _check_row_length(path, line, cells, header)
        frame = _cell_frame(path, line, cells[0], frames)
        _check_duplicate(path, line, frame, result)
        stamp_s = _cell_float(path, line, "stamp_s", cells[1])
        left = _cell_float(path, line, "left_closure", cells[2])
        right = _cell_float(path, line, "right_closure", cells[3])
        mass_kg: float | None = None
        if len(cells) > 4 and cells[4] != "":
            mass_kg = _cell_float(path, line, GRIPPER_MASS_COLUMN, cells[4])
        try:
            state = GripperState(left_closure=left, right_closure=right, object_mass_kg=mass_kg)
        except InputError as err:
            raise SourceError(f"{path}: line {line}: {err}") from err
        result[frame] = _GripperRow(stamp_s=stamp_s, state=state, line=line)
    _check_stamps(path, result)
    return result


def _check_stamps(path: Path, rows: Mapping[int, _GripperRow]) -> None:
    """``SourceError`` unless ``stamp_s`` strictly increases with the frame number."""
    ordered = sorted(rows.items())
    for (before, earlier), (frame, row) in zip(ordered, ordered[1:], strict=False):
        if not row.stamp_s > earlier.stamp_s:
            raise SourceError(
                f"{path}: line {row.line}: stamp_s: expected later than frame {before}'s "
                f"{earlier.stamp_s:g} s (line {earlier.line}), got {row.stamp_s:g} s "
                f"for frame {frame}"
            )


def _load_labels(path: Path, frames: int | None) -> dict[int, dict[str, int]]:
    header, rows = _read_csv(path)
    columns = header[1:]
    if (
        not header
        or header[0] != "frame"
        or any(column not in LABEL_COLUMNS for column in columns)
        or len(set(columns)) != len(columns)
    ):
        raise SourceError(
            f"{path}: expected header frame followed by any of {','.join(LABEL_COLUMNS)}, "
            f"got {','.join(header)}"
        )
    result: dict[int, dict[str, int]] = {}
    for line, cells in rows:
        _check_row_length(path, line, cells, header)
        frame = _cell_frame(path, line, cells[0], frames)
        _check_duplicate(path, line, frame, result)
        labels: dict[str, int] = {}
        for column, text in zip(columns, cells[1:], strict=True):
            if text == "":
                continue
            if text not in ("0", "1"):
                raise SourceError(f"{path}: line {line}: {column}: expected 0 or 1, got {text!r}")
            labels[column] = int(text)
        result[frame] = labels
    return result


# --------------------------------------------------------------------------- images


def read_depth_image(path: str | os.PathLike[str], *, depth_scale: float) -> DepthImage:
    """Read a 16-bit depth PNG as metres.

    Parameters
    ----------
    path : str or path-like
        A single-channel 16-bit PNG; 0 means no reading.
    depth_scale : float
        Metres per depth unit.

    Returns
    -------
    ndarray, shape (H, W), float32
        Depth in metres, NaN where the file holds 0.

    Raises
    ------
    SourceError
        When the file is missing, corrupt, or not single-channel 16-bit.
    """
    depth_path = Path(path)
    data = np.frombuffer(read_bytes(depth_path), dtype=np.uint8)
    raw = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if raw is None:
        raise SourceError(f"{depth_path}: cannot decode as an image (corrupt or not an image)")
    channels = 1 if raw.ndim == 2 else int(raw.shape[2])
    if raw.dtype != np.uint16 or channels != 1:
        raise SourceError(
            f"{depth_path}: expected a 16-bit single-channel depth image, "
            f"got {raw.dtype} with {channels} channel{'s' if channels != 1 else ''}"
        )
    depth_m = raw.astype(np.float32) * np.float32(depth_scale)
    depth_m[raw == 0] = np.nan
    result: DepthImage = depth_m
    return result


def _rgb_frame_paths(folder: Path, frames: int | None) -> tuple[Path, ...]:
    try:
        entries = list(folder.iterdir())
    except OSError as err:
        raise SourceError(f"{folder}: cannot list folder: {err.strerror or err}") from err
    by_index: dict[int, Path] = {}
    for entry in entries:
        if entry.suffix.lower() not in RGB_EXTENSIONS or entry.name.startswith("."):
            continue
        if not entry.stem.isdigit():
            raise SourceError(
                f"{entry}: expected a numbered frame name like 000000{entry.suffix}, "
                f"got {entry.name}"
            )
        index = int(entry.stem)
        if index in by_index:
            raise SourceError(
                f"{entry}: frame {index} already given by {by_index[index].name}"
            )
        by_index[index] = entry
    if not by_index:
        raise SourceError(
            f"{folder}: expected numbered colour frames (000000.png, ...), found none"
        )
    count = len(by_index) if frames is None else frames
    # Only the files on disk are looked at: sequence.json may claim any count.
    present = sorted(index for index in by_index if index < count)
    if len(present) < count:
        first_missing = next(
            (at for at, index in enumerate(present) if index != at), len(present)
        )
        said = "" if frames is None else " as sequence.json says"
        raise SourceError(
            f"{folder}: expected frames 000000 to {count - 1:06d}{said}, "
            f"missing {count - len(present)} starting at {first_missing:06d}"
        )
    extra = sorted(index for index in by_index if index >= count)
    if extra:
        raise SourceError(
            f"{folder}: expected {count} frames as sequence.json says, "
            f"got {len(by_index)} (extra from {extra[0]:06d})"
        )
    return tuple(by_index[index] for index in range(count))


def _is_folder(path: Path, what: str) -> bool:
    """Whether ``path`` is a folder; ``SourceError`` when it is something else."""
    if path.is_dir():
        return True
    if path.exists():
        mode = path.stat().st_mode
        raise SourceError(f"{path}: expected a folder of {what}, got {file_kind(mode)}")
    return False


def _first_size(paths: tuple[Path, ...] | None) -> tuple[int | None, int | None]:
    """``(width, height)`` of the first colour frame."""
    if not paths:
        return None, None
    colour = read_colour_image(paths[0])
    return int(colour.shape[1]), int(colour.shape[0])


def _check_intrinsics_size(
    json_path: Path,
    intrinsics: Intrinsics,
    size: tuple[int | None, int | None],
    video: Path | None,
) -> None:
    width, height = size
    if width is None or height is None or width <= 0 or height <= 0:
        return
    if (intrinsics.width, intrinsics.height) != (width, height):
        colour = video.name if video is not None else "rgb/ frames"
        raise SourceError(
            f"{json_path}: intrinsics: expected width x height {width}x{height} like the "
            f"{colour}, got {intrinsics.width}x{intrinsics.height}"
        )


def _check_onset(json_path: Path, label: SequenceLabel, frames: int | None) -> None:
    onset = label.onset_frame
    if onset is not None and frames is not None and onset >= frames:
        raise SourceError(
            f"{json_path}: label.onset_frame: expected a frame before the sequence's end "
            f"(< {frames} frames), got {onset}"
        )


# --------------------------------------------------------------------------- source


class SequenceSource:
    """Frames of a recorded sequence folder (``gripsight-sequence/1``).

    ``sequence.json`` and the CSV files are read and checked when the source is made;
    images are read one frame at a time while iterating, so memory does not grow with
    the length of the sequence. Iterating again starts from frame 0.

    Parameters
    ----------
    path : str or path-like
        The sequence folder (the one holding ``sequence.json``).

    Attributes
    ----------
    info : SourceInfo
        ``fps``, ``frames``, ``depth_scale``, ``intrinsics``, ``camera``, ``label`` and
        ``object`` from ``sequence.json``; unknown top-level keys land in ``extra``.

    Raises
    ------
    SourceError
        The message starts with the offending file: a missing or invalid
        ``sequence.json`` (bad JSON, wrong ``format``, missing or non-positive ``fps``,
        a field of the wrong type), no ``rgb/`` and no video, an empty ``rgb/``, a CSV
        with a wrong header or an unreadable row. While iterating: a corrupt image, a
        depth image that is not 16-bit single-channel or differs in size from its colour
        frame, a video that ends before ``frames``.

    Notes
    -----
    Frame ``i`` gets ``stamp_s`` and ``gripper`` from the ``gripper.csv`` row for frame
    ``i`` when there is one, otherwise ``stamp_s = i / fps`` and ``gripper = None``.
    A frame with no ``depth/NNNNNN.png`` has ``depth = None``. Depth value 0 reads as NaN.

    References
    ----------
    ``spec/sequence-format.md``.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        folder = Path(path)
        json_path = folder / "sequence.json"
        if not folder.is_dir():
            raise SourceError(f"{folder}: expected a sequence folder, got no such folder")
        if not json_path.exists():
            raise SourceError(f"{json_path}: no such file; a sequence folder needs one")
        document = _load_json(json_path)

        fmt = document.get("format")
        if fmt is None:
            raise SourceError(f"{json_path}: missing required field 'format'")
        if fmt != SEQUENCE_FORMAT:
            raise SourceError(
                f"{json_path}: format: expected {SEQUENCE_FORMAT!r}, got {_describe(fmt)}"
            )
        fps = document.get("fps")
        if fps is None:
            raise SourceError(f"{json_path}: missing required field 'fps'")
        if not _is_number(fps) or not math.isfinite(fps) or fps <= 0:
            raise SourceError(f"{json_path}: fps: expected a number > 0, got {_describe(fps)}")
        frames = document.get("frames")
        if frames is not None and (
            not isinstance(frames, int) or isinstance(frames, bool) or frames < 0
        ):
            raise SourceError(
                f"{json_path}: frames: expected an integer >= 0, got {_describe(frames)}"
            )
        depth_scale = document.get("depth_scale", DEFAULT_DEPTH_SCALE_M)
        if not _is_number(depth_scale) or not math.isfinite(depth_scale) or depth_scale <= 0:
            raise SourceError(
                f"{json_path}: depth_scale: expected a number > 0 (metres per unit), "
                f"got {_describe(depth_scale)}"
            )
        camera = document.get("camera", "eye-in-hand")
        if camera not in CAMERA_PLACEMENTS:
            raise SourceError(
                f"{json_path}: camera: expected one of {list(CAMERA_PLACEMENTS)}, "
                f"got {_describe(camera)}"
            )
        intrinsics = _parse_intrinsics(json_path, document.get("intrinsics"))
        label = _parse_label(json_path, document.get("label"))
        object_info = _parse_object(json_path, document.get("object"))
        extra = {key: value for key, value in document.items() if key not in KNOWN_KEYS}

        rgb_dir = folder / "rgb"
        videos = [folder / name for name in SEQUENCE_VIDEO_NAMES if (folder / name).exists()]
        has_rgb_dir = _is_folder(rgb_dir, "colour frames")
        if has_rgb_dir and videos:
            raise SourceError(
                f"{folder}: expected either rgb/ or one video file, got both "
                f"(rgb/ and {videos[0].name})"
            )
        if len(videos) > 1:
            raise SourceError(
                f"{folder}: expected at most one video file, "
                f"got {', '.join(video.name for video in videos)}"
            )
        self._rgb_paths: tuple[Path, ...] | None = None
        self._video: Path | None = None
        self._video_exact = frames is not None
        width = intrinsics.width if intrinsics is not None else None
        height = intrinsics.height if intrinsics is not None else None
        if has_rgb_dir:
            self._rgb_paths = _rgb_frame_paths(rgb_dir, frames)
            frames = len(self._rgb_paths)
        elif videos:
            self._video = videos[0]
            _, container_frames, video_width, video_height = probe_video(self._video)
            if frames is None:
                frames = container_frames
            if video_width > 0 and video_height > 0:
                width, height = video_width, video_height
        else:
            raise SourceError(
                f"{folder}: expected colour frames in rgb/ or a video file "
                f"({', '.join(SEQUENCE_VIDEO_NAMES)}), found neither"
            )
        # Row frame numbers are only range-checked against a count that is exact.
        exact_frames = frames if self._rgb_paths is not None or self._video_exact else None
        _check_onset(json_path, label, exact_frames)
        if intrinsics is not None:
            size = (width, height) if self._video is not None else _first_size(self._rgb_paths)
            _check_intrinsics_size(json_path, intrinsics, size, videos[0] if videos else None)

        gripper_path = folder / "gripper.csv"
        labels_path = folder / "labels.csv"
        # exists(), not is_file(): a folder or FIFO by these names is refused when read.
        self._gripper = (
            _load_gripper(gripper_path, exact_frames) if gripper_path.exists() else {}
        )
        self._labels = _load_labels(labels_path, exact_frames) if labels_path.exists() else {}

        self._folder = folder
        self._depth_dir = folder / "depth"
        has_depth = _is_folder(self._depth_dir, "depth frames") and any(
            self._depth_dir.glob("*.png")
        )
        self.info = SourceInfo(
            path=folder,
            fps=float(fps),
            frames=frames,
            width=width,
            height=height,
            has_depth=has_depth,
            depth_scale=float(depth_scale),
            intrinsics=intrinsics,
            camera=cast(CameraPlacement, camera),
            label=label,
            object=object_info,
            extra=extra,
        )

    @property
    def path(self) -> Path:
        """The sequence folder."""
        return self._folder

    def _colours(self) -> Iterator[tuple[Path, ColourImage]]:
        if self._rgb_paths is not None:
            for rgb_path in self._rgb_paths:
                yield rgb_path, read_colour_image(rgb_path)
            return
        assert self._video is not None
        video = self._video
        frames = self.info.frames
        if self._video_exact:
            colours = iter_video_colour(video, expected_frames=frames, max_frames=frames)
        else:
            colours = iter_video_colour(video, expected_frames=frames, slack_frames=1)
        for colour in colours:
            yield video, colour

    def __iter__(self) -> Iterator[Frame]:
        fps = self.info.fps
        depth_scale = self.info.depth_scale or DEFAULT_DEPTH_SCALE_M
        read_depth = self.info.has_depth
        first_size: tuple[int, int] | None = None
        for index, (colour_path, colour) in enumerate(self._colours()):
            size = (colour.shape[0], colour.shape[1])
            # Name the file, and for a video the frame within it.
            where = f"{colour_path}" if self._video is None else f"{colour_path}: frame {index}"
            if first_size is None:
                first_size = size
            elif size != first_size:
                raise SourceError(
                    f"{where}: expected size {first_size[1]}x{first_size[0]} like frame 0, "
                    f"got {size[1]}x{size[0]}"
                )
            depth: DepthImage | None = None
            depth_path = self._depth_dir / f"{index:06d}.png"
            if read_depth and depth_path.is_file():
                depth = read_depth_image(depth_path, depth_scale=depth_scale)
                if depth.shape != size:
                    colour_name = (
                        f"rgb/{colour_path.name}"
                        if self._video is None
                        else f"{colour_path.name} frame {index}"
                    )
                    raise SourceError(
                        f"{depth_path}: expected size {size[1]}x{size[0]} like colour "
                        f"{colour_name}, got {depth.shape[1]}x{depth.shape[0]}"
                    )
            row = self._gripper.get(index)
            yield Frame(
                colour=colour,
                depth=depth,
                stamp_s=row.stamp_s if row is not None else index / fps,
                index=index,
                gripper=row.state if row is not None else None,
                labels=dict(self._labels.get(index, {})),
            )

    def __repr__(self) -> str:
        return f"SequenceSource({str(self._folder)!r})"
