"""Write frames as a recorded sequence folder (format ``gripsight-sequence/1``).

:class:`~gripsight.sources.sequence.SequenceSource` reads back exactly what
:class:`SequenceWriter` writes: colour bit for bit, depth to within half a depth unit,
missing depth readings as NaN, gripper readings, per-frame labels and the sequence info.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from dataclasses import asdict
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.errors import GripsightError, InputError, SourceError
from gripsight.frames import CameraPlacement, DepthImage, Frame, Intrinsics
from gripsight.sinks.base import Sink
from gripsight.sources.base import ObjectInfo, SequenceLabel
from gripsight.sources.sequence import (
    DEFAULT_DEPTH_SCALE_M,
    GRIPPER_COLUMNS,
    GRIPPER_MASS_COLUMN,
    LABEL_COLUMNS,
    SEQUENCE_FORMAT,
    SEQUENCE_VIDEO_NAMES,
)

__all__ = [
    "SequenceWriter",
    "depth_units_from_metres",
    "round_fps",
    "STAMPS_FILE",
    "write_calibration_images",
]

#: Per-frame absolute times, written beside the sequence when the writer is given
#: ``stamp_origin_ns`` (no reader needs it): ``frame,stamp_s,stamp_ns``.
STAMPS_FILE = "stamps.csv"
#: Frame rates a camera is set to, fps; an estimate within :data:`FPS_SNAP_RELATIVE` of one
#: is written as it. The NTSC rates (24000/1001, 30000/1001, 60000/1001) are written to
#: 5 digits, as cameras name them.
COMMON_FPS: tuple[float, ...] = (
    1.0, 2.0, 5.0, 6.0, 10.0, 12.0, 15.0, 20.0, 23.976, 24.0, 25.0, 29.97, 30.0,
    48.0, 50.0, 59.94, 60.0, 90.0, 100.0, 120.0, 200.0, 240.0,
)
#: 0.01 %: far below the 0.1 % between 30 and 29.97 fps, far above the rounding of
#: nanosecond stamps (1 ns in a 33.3 ms period is 0.000003 %).
FPS_SNAP_RELATIVE = 1e-4

#: Largest value a 16-bit depth PNG holds.
_DEPTH_MAX_UNITS = np.iinfo(np.uint16).max
#: What the writer creates (and what ``overwrite=True`` removes first).
_WRITTEN_ENTRIES: tuple[str, ...] = (
    "sequence.json",
    "rgb",
    "depth",
    "gripper.csv",
    "labels.csv",
    STAMPS_FILE,
    *SEQUENCE_VIDEO_NAMES,
)


def depth_units_from_metres(depth_m: DepthImage, *, depth_scale: float) -> NDArray[np.uint16]:
    """Convert depth in metres to 16-bit depth units, 0 for no reading.

    Parameters
    ----------
    depth_m : ndarray, shape (H, W), float32
        Depth in metres, NaN where there is no reading.
    depth_scale : float
        Metres per depth unit.

    Returns
    -------
    ndarray, shape (H, W), uint16
        ``round(depth_m / depth_scale)``; 0 where the depth is NaN, infinite, negative or
        beyond ``65535 * depth_scale`` (and so also where it rounds to 0).

    Examples
    --------
    >>> depth = np.array([[0.5, np.nan]], dtype=np.float32)
    >>> depth_units_from_metres(depth, depth_scale=0.001).tolist()
    [[500, 0]]
    """
    units = np.rint(depth_m.astype(np.float64) / depth_scale)
    valid = np.isfinite(units) & (units >= 0) & (units <= _DEPTH_MAX_UNITS)
    return np.where(valid, units, 0).astype(np.uint16)


def round_fps(fps: float) -> float:
    """A frame rate as written: a common rate when within 0.01 % of one, else 6 digits.

    Parameters
    ----------
    fps : float
        Frames per second, positive; often an estimate from stamps.

    Returns
    -------
    float

    Examples
    --------
    >>> round_fps(30.000000300000004)
    30.0
    >>> round_fps(30000 / 1001)
    29.97
    >>> round_fps(12.3456789)
    12.3457
    """
    for common in COMMON_FPS:
        if abs(fps - common) <= FPS_SNAP_RELATIVE * common:
            return common
    return float(f"{fps:.6g}")


def _format_float(value: float) -> str:
    # repr round-trips a float exactly.
    return repr(float(value))


def _check_positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not math.isfinite(value) or value <= 0:
        raise InputError(f"{name}: expected a positive number, got {value}")


class SequenceWriter(Sink):
    """Write frames to a sequence folder, one at a time; use as a context manager.

    Layout written: ``rgb/NNNNNN.png`` (8-bit, lossless), ``depth/NNNNNN.png`` (16-bit,
    only for frames with depth), ``gripper.csv`` (only if some frame has gripper state;
    ``object_mass_kg`` column only if some frame has a mass), ``labels.csv`` (only if
    some frame has labels), ``stamps.csv`` (only with ``stamp_origin_ns``) and, on
    :meth:`close`, ``sequence.json`` with the frame count.

    Frames go into a folder beside ``path`` (``<name>.partial-XXXXXXXX``), moved to
    ``path`` by :meth:`close` once everything is written, so ``path`` never holds a
    sequence cut short. When the ``with`` block ends in a gripsight error (a source that
    fails mid-way), nothing is moved: the folder stays, without ``sequence.json``, and
    the error is raised again (same kind) with how many frames it holds and its path.
    Any other exception (an interrupt) removes it, as does a failure before the first
    frame.

    Parameters
    ----------
    path : str or path-like
        The sequence folder; created if missing. It must be empty or missing unless
        ``overwrite`` is true.
    fps : float
        Frame rate in frames per second; written as :func:`round_fps` gives it (an
        estimate such as ``30.000000300000004`` is written as 30.0).
    depth_scale : float
        Metres per depth unit in the 16-bit depth PNGs.
    intrinsics : Intrinsics, optional
        Camera intrinsics to record.
    camera : {"eye-in-hand", "external"}
        Where the camera is mounted.
    label : SequenceLabel, optional
        Sequence-level ground truth.
    object : ObjectInfo, optional
        What is known of the grasped object.
    overwrite : bool
        Replace an existing sequence's files (``sequence.json``, ``rgb/``, ``depth/``,
        the CSV files, ``rgb.*`` videos) in ``path`` instead of refusing; other files
        there are kept. They are replaced on :meth:`close`: a failed write leaves the old
        sequence as it was.
    stamp_origin_ns : int, optional
        Absolute time of ``stamp_s == 0`` in nanoseconds (a ROS bag's first header
        stamp): ``stamps.csv`` is written with every frame's ``stamp_s`` and
        ``stamp_ns = stamp_origin_ns + round(stamp_s * 1e9)``.

    Raises
    ------
    InputError
        For a bad argument, a non-empty folder without ``overwrite``, a frame whose size
        differs from the first, a label other than ``slipping``/``held`` or not 0/1,
        writing after :meth:`close`.
    SourceError
        When a file cannot be written; the message starts with its path.

    Notes
    -----
    Frames are numbered in the order written; ``Frame.index`` is not used. ``stamp_s`` is
    stored in ``gripper.csv`` (and ``stamps.csv``, which no reader reads), so it survives
    the round trip only for frames with gripper state (others read back as
    ``index / fps``). Depth that rounds to 0 units reads back
    as NaN.

    Examples
    --------
    >>> with SequenceWriter("out/grasp-001", fps=30.0) as writer:  # doctest: +SKIP
    ...     for frame in source:
    ...         writer.write(frame)
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        fps: float,
        depth_scale: float = DEFAULT_DEPTH_SCALE_M,
        intrinsics: Intrinsics | None = None,
        camera: CameraPlacement = "eye-in-hand",
        label: SequenceLabel | None = None,
        object: ObjectInfo | None = None,
        overwrite: bool = False,
        stamp_origin_ns: int | None = None,
    ) -> None:
        _check_positive("fps", fps)
        if stamp_origin_ns is not None and (
            isinstance(stamp_origin_ns, bool) or not isinstance(stamp_origin_ns, int | np.integer)
        ):
            raise InputError(
                f"stamp_origin_ns: expected an integer, got {type(stamp_origin_ns).__name__}"
            )
        _check_positive("depth_scale", depth_scale)
        if camera not in ("eye-in-hand", "external"):
            raise InputError(f"camera: expected 'eye-in-hand' or 'external', got {camera!r}")
        if intrinsics is not None and not isinstance(intrinsics, Intrinsics):
            raise InputError(f"intrinsics: expected Intrinsics, got {type(intrinsics).__name__}")
        if label is not None and not isinstance(label, SequenceLabel):
            raise InputError(f"label: expected SequenceLabel, got {type(label).__name__}")
        if object is not None and not isinstance(object, ObjectInfo):
            raise InputError(f"object: expected ObjectInfo, got {type(object).__name__}")
        self._path = Path(path)
        self._fps = float(fps)
        self._depth_scale = float(depth_scale)
        self._intrinsics = intrinsics
        self._camera = camera
        self._label = label
        self._object = object
        self._overwrite = overwrite
        self._origin_ns = None if stamp_origin_ns is None else int(stamp_origin_ns)
        self._check_target()
        self._work = self._make_work_folder()
        self._count = 0
        self._size: tuple[int, int] | None = None
        # Small per-frame records (a few numbers each), written to CSV on close.
        self._gripper_rows: list[tuple[int, float, float, float, float | None]] = []
        self._label_rows: list[tuple[int, dict[str, int]]] = []
        self._stamps_s: list[float] = []
        self._closed = False

    @property
    def path(self) -> Path:
        """The sequence folder (it holds the sequence once :meth:`close` returns)."""
        return self._path

    @property
    def partial_path(self) -> Path:
        """The folder beside :attr:`path` that the frames are written into until
        :meth:`close` moves them."""
        return self._work

    @property
    def frames_written(self) -> int:
        """How many frames have been written so far."""
        return self._count

    def _check_target(self) -> None:
        path = self._path
        if path.exists() and not path.is_dir():
            raise InputError(f"{path}: expected a folder to write a sequence into, got a file")
        try:
            full = path.is_dir() and any(path.iterdir())
        except OSError as err:
            raise SourceError(f"{path}: cannot list folder: {err.strerror or err}") from err
        if full and not self._overwrite:
            raise InputError(
                f"{path}: expected an empty or missing folder, got one with files "
                "(pass overwrite=True to replace a sequence)"
            )

    def _make_work_folder(self) -> Path:
        parent = self._path.absolute().parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            work = Path(tempfile.mkdtemp(prefix=f"{self._path.name}.partial-", dir=parent))
            (work / "rgb").mkdir()
        except OSError as err:
            raise SourceError(
                f"{self._path}: cannot make a folder to write into beside it: "
                f"{err.strerror or err}"
            ) from err
        return work

    def _move_into_place(self) -> None:
        """Move the finished sequence from the work folder to :attr:`path`."""
        work, path = self._work, self._path
        try:
            if path.is_dir() and not any(path.iterdir()):
                path.rmdir()
            if not path.exists():
                os.rename(work, path)
                return
            if not path.is_dir() or not self._overwrite:
                raise SourceError(
                    f"{path}: files appeared there while the sequence was written; it is "
                    f"left in {work}"
                )
            for name in _WRITTEN_ENTRIES:
                entry = path / name
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry)
                elif entry.exists() or entry.is_symlink():
                    entry.unlink()
            # sequence.json last: the folder is a sequence only when all of it is there
            names = sorted(p.name for p in work.iterdir() if p.name != "sequence.json")
            for name in [*names, "sequence.json"]:
                os.replace(work / name, path / name)
            work.rmdir()
        except OSError as err:
            raise SourceError(
                f"{path}: cannot move the written sequence there from {work}: "
                f"{err.strerror or err}"
            ) from err

    def _write_bytes(self, target: Path, data: bytes) -> None:
        try:
            target.write_bytes(data)
        except OSError as err:
            raise SourceError(f"{target}: cannot write: {err.strerror or err}") from err

    def _write_text(self, target: Path, text: str) -> None:
        # Write beside the target, then rename: a reader never sees half a file.
        partial = target.with_name(target.name + ".partial")
        try:
            partial.write_text(text, encoding="utf-8", newline="\n")
            os.replace(partial, target)
        except OSError as err:
            raise SourceError(f"{target}: cannot write: {err.strerror or err}") from err

    def write(self, frame: Frame) -> None:
        """Append one frame.

        Parameters
        ----------
        frame : Frame
            Colour, and optionally depth, gripper state and labels, to store as the next
            frame number.
        """
        if self._closed:
            raise InputError(f"{self._path}: cannot write a frame after close()")
        if not isinstance(frame, Frame):
            raise InputError(f"frame: expected Frame, got {type(frame).__name__}")
        size = (frame.height, frame.width)
        if self._size is None:
            self._size = size
        elif size != self._size:
            raise InputError(
                f"frame {self._count}: expected size {self._size[1]}x{self._size[0]} like "
                f"frame 0, got {size[1]}x{size[0]}"
            )
        unknown = sorted(set(frame.labels) - set(LABEL_COLUMNS))
        if unknown:
            raise InputError(
                f"frame {self._count}: labels: expected keys among {list(LABEL_COLUMNS)}, "
                f"got {unknown}"
            )
        for key, value in frame.labels.items():
            if isinstance(value, bool) or value not in (0, 1):
                raise InputError(
                    f"frame {self._count}: labels[{key!r}]: expected 0 or 1, got {value!r}"
                )
        index = self._count
        name = f"{index:06d}.png"

        bgr = np.ascontiguousarray(frame.colour[:, :, ::-1])
        ok, encoded = cv2.imencode(".png", bgr)
        if not ok:
            raise SourceError(f"{self._work / 'rgb' / name}: cannot encode colour as PNG")
        self._write_bytes(self._work / "rgb" / name, encoded.tobytes())

        if frame.depth is not None:
            units = depth_units_from_metres(frame.depth, depth_scale=self._depth_scale)
            depth_dir = self._work / "depth"
            try:
                depth_dir.mkdir(exist_ok=True)
            except OSError as err:
                raise SourceError(f"{depth_dir}: cannot create: {err.strerror or err}") from err
            ok, encoded = cv2.imencode(".png", units)
            if not ok:
                raise SourceError(f"{depth_dir / name}: cannot encode depth as PNG")
            self._write_bytes(depth_dir / name, encoded.tobytes())

        if frame.gripper is not None:
            state = frame.gripper
            self._gripper_rows.append(
                (
                    index,
                    float(frame.stamp_s),
                    state.left_closure,
                    state.right_closure,
                    state.object_mass_kg,
                )
            )
        if frame.labels:
            self._label_rows.append((index, {key: int(v) for key, v in frame.labels.items()}))
        if self._origin_ns is not None:
            self._stamps_s.append(float(frame.stamp_s))
        self._count += 1

    def _gripper_csv(self) -> str:
        with_mass = any(row[4] is not None for row in self._gripper_rows)
        header = [*GRIPPER_COLUMNS, GRIPPER_MASS_COLUMN] if with_mass else list(GRIPPER_COLUMNS)
        lines = [",".join(header)]
        for index, stamp_s, left, right, mass_kg in self._gripper_rows:
            cells = [str(index), _format_float(stamp_s), _format_float(left), _format_float(right)]
            if with_mass:
                cells.append("" if mass_kg is None else _format_float(mass_kg))
            lines.append(",".join(cells))
        return "\n".join(lines) + "\n"

    def _labels_csv(self) -> str:
        present = {key for _, labels in self._label_rows for key in labels}
        columns = [key for key in LABEL_COLUMNS if key in present]
        lines = [",".join(["frame", *columns])]
        for index, labels in self._label_rows:
            cells = [str(labels[key]) if key in labels else "" for key in columns]
            lines.append(",".join([str(index), *cells]))
        return "\n".join(lines) + "\n"

    def _stamps_csv(self) -> str:
        assert self._origin_ns is not None
        lines = ["frame,stamp_s,stamp_ns"]
        for index, stamp_s in enumerate(self._stamps_s):
            stamp_ns = self._origin_ns + round(stamp_s * 1e9)
            lines.append(f"{index},{_format_float(stamp_s)},{stamp_ns}")
        return "\n".join(lines) + "\n"

    def _sequence_json(self) -> str:
        document: dict[str, Any] = {
            "format": SEQUENCE_FORMAT,
            "fps": round_fps(self._fps),
            "frames": self._count,
            "depth_scale": self._depth_scale,
        }
        if self._intrinsics is not None:
            document["intrinsics"] = asdict(self._intrinsics)
        document["camera"] = self._camera
        if self._label is not None:
            document["label"] = asdict(self._label)
        if self._object is not None:
            document["object"] = asdict(self._object)
        return json.dumps(document, indent=2) + "\n"

    def close(self) -> None:
        """Write the CSV files and ``sequence.json`` and move the sequence to :attr:`path`;
        later calls do nothing."""
        if self._closed:
            return
        self._closed = True
        work = self._work
        if self._gripper_rows:
            self._write_text(work / "gripper.csv", self._gripper_csv())
        if self._label_rows:
            self._write_text(work / "labels.csv", self._labels_csv())
        if self._origin_ns is not None:
            self._write_text(work / STAMPS_FILE, self._stamps_csv())
        self._write_text(work / "sequence.json", self._sequence_json())
        self._move_into_place()

    def abandon(self, reason: BaseException | None = None) -> GripsightError | None:
        """Stop without finishing: :attr:`path` is left untouched.

        Parameters
        ----------
        reason : exception, optional
            What stopped the writing. For a gripsight error, with frames written, the
            work folder is kept (without ``sequence.json``) and the returned error
            says so; otherwise the folder is removed.

        Returns
        -------
        GripsightError or None
            ``reason`` told again, of the same kind, with the frames written and where
            they are; None when the folder was removed.
        """
        if self._closed:
            return None
        self._closed = True
        if isinstance(reason, GripsightError) and self._count > 0:
            told = (
                f"{reason}; the {self._count} frame(s) written before it are in "
                f"{self._work}, unfinished (no sequence.json); {self._path} was not written"
            )
            try:
                return type(reason)(told)
            except TypeError:  # an error class with another signature
                return SourceError(told)
        shutil.rmtree(self._work, ignore_errors=True)
        return None

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is None:
            self.close()
            return
        told = self.abandon(exc)
        if told is not None:
            raise told from exc


    def __repr__(self) -> str:
        return f"SequenceWriter({str(self._path)!r}, fps={self._fps}, frames={self._count})"


def write_calibration_images(
    folder: str | Path,
    pairs: list[tuple[NDArray[np.uint8], NDArray[np.uint8]]],
) -> Path:
    """Write gripper images and masks as a sequence's ``calibration/`` folder.

    Parameters
    ----------
    folder : path
        The sequence folder (``calibration/`` is made in it).
    pairs : list of (image, mask)
        ``image`` ``(H, W, 3)`` uint8 RGB; ``mask`` ``(H, W)`` uint8, 255 = gripper.
        Written as ``000.png`` and ``000_mask.png``, ``001.png`` ...

    Returns
    -------
    Path
        The ``calibration/`` folder.
    """
    target = Path(folder) / "calibration"
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SourceError(f"{target}: cannot create: {err.strerror or err}") from err
    for i, (image, mask) in enumerate(pairs):
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise InputError(f"calibration image {i}: expected (H, W, 3) uint8, "
                             f"got {image.dtype} {image.shape}")
        if mask.shape != image.shape[:2] or mask.dtype != np.uint8:
            raise InputError(f"calibration mask {i}: expected {image.shape[:2]} uint8 like "
                             f"its image, got {mask.dtype} {mask.shape}")
        for name, data in ((f"{i:03d}.png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR)),
                           (f"{i:03d}_mask.png", mask)):
            ok, encoded = cv2.imencode(".png", data)
            if not ok:
                raise SourceError(f"{target / name}: cannot encode PNG")
            try:
                (target / name).write_bytes(encoded.tobytes())
            except OSError as err:
                raise SourceError(f"{target / name}: cannot write: {err.strerror}") from err
    return target
