"""``gripsight info`` (what a source holds) and ``gripsight convert`` (any source into a
sequence folder)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from gripsight.cli.common import progress_bar
from gripsight.cli.sources import SOURCE_HELP, add_source_options, open_args_source

__all__ = ["add_info_parsers", "describe_source", "DEPTH_SCALE_RANGE_M"]

#: ``--depth-scale`` accepted, metres per unit: from 10 µm (16 bits then reach 0.65 m) to
#: 1 cm (655 m). Cameras write 0.0001 to 0.001 (RealSense D400 0.001 by default, L515
#: 0.00025, TUM RGB-D 0.0002).
DEPTH_SCALE_RANGE_M = (1e-5, 0.01)


def add_info_parsers(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
    common: argparse.ArgumentParser,
) -> None:
    """Declare ``gripsight info`` and ``gripsight convert``."""
    info = commands.add_parser(
        "info",
        parents=[common],
        help="what a source holds: streams, size, fps, frames, depth scale, topics",
        description=(
            "Print what SOURCE holds before anything is processed: its kind, streams, "
            "resolution, fps, frame count, depth scale, intrinsics, labels and, for ROS "
            "bags, every topic with its message type and count (pick --rgb-topic and "
            "--depth-topic from them). --count reads every frame to count them and to "
            "report dropped frames, repeated or unordered timestamps and frames without "
            "depth."
        ),
    )
    info.add_argument("source", metavar="SOURCE", type=Path, nargs="?", help=SOURCE_HELP)
    info.add_argument(
        "--count", action="store_true", help="read every frame: exact count and input problems"
    )
    add_source_options(info)
    info.set_defaults(handler=_cmd_info)

    convert = commands.add_parser(
        "convert",
        parents=[common],
        help="write any source as a sequence folder (to label and evaluate it)",
        description=(
            "Read SOURCE (any kind gripsight reads, a ROS bag's topics chosen with "
            "--rgb-topic/--depth-topic/--gripper-topic) and write OUT_SEQUENCE in the "
            "sequence format (docs/sequence-format.md): rgb/ PNGs, 16-bit depth PNGs at "
            "--depth-scale, gripper.csv, sequence.json with fps and intrinsics (a ROS "
            "bag's CameraInfo), and for a ROS bag stamps.csv with every frame's header "
            "stamp. The sequence is written beside OUT_SEQUENCE and moved there when "
            "complete; a conversion that fails mid-way says where its frames are. Add a "
            "label to sequence.json and labels.csv by hand or with your tools to evaluate it."
        ),
    )
    convert.add_argument("source", metavar="SOURCE", type=Path, nargs="?", help=SOURCE_HELP)
    convert.add_argument("output", metavar="OUT_SEQUENCE", type=Path, help="folder to write")
    convert.add_argument(
        "--depth-scale",
        type=float,
        default=0.001,
        metavar="M",
        help="metres per depth unit in the PNGs (default 0.001: millimetres; "
        f"{DEPTH_SCALE_RANGE_M[0]:g} to {DEPTH_SCALE_RANGE_M[1]:g})",
    )
    convert.add_argument(
        "--camera",
        choices=["eye-in-hand", "external"],
        help="camera placement to record (default: the source's)",
    )
    convert.add_argument(
        "--max-frames", type=int, metavar="N", help="stop after N frames (a live camera needs it)"
    )
    convert.add_argument("--overwrite", action="store_true", help="replace OUT_SEQUENCE")
    convert.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    add_source_options(convert)
    convert.set_defaults(handler=_cmd_convert)


def describe_source(source: Any) -> list[tuple[str, str]]:
    """``(key, value)`` lines describing a source's :class:`SourceInfo`."""
    info = source.info
    rows = [("kind", type(source).__name__), ("path", str(info.path) if info.path else "-")]
    rows.append(("frames", "unknown" if info.frames is None else str(info.frames)))
    rows.append(("fps", f"{info.fps:g}"))
    size = f"{info.width}x{info.height}" if info.width and info.height else "unknown"
    rows.append(("colour", size))
    rows.append(("depth", "yes" if info.has_depth else "no"))
    if info.has_depth and info.depth_scale is not None:
        rows.append(("depth scale", f"{info.depth_scale:g} m per unit"))
    if info.intrinsics is not None:
        k = info.intrinsics
        rows.append(
            ("intrinsics", f"{k.width}x{k.height} fx {k.fx:g} fy {k.fy:g} cx {k.cx:g} cy {k.cy:g}")
        )
    rows.append(("camera", info.camera))
    label = info.label
    if label.slip is not None or label.onset_frame is not None:
        rows.append(
            (
                "label",
                f"slip {label.slip}, onset {label.onset_frame}, held at end {label.held_at_end}",
            )
        )
    for key, value in info.extra.items():
        if key == "topics" and isinstance(value, list):
            for topic in value:
                rows.append(("topic", _topic_text(topic)))
        else:
            rows.append((str(key).replace("_", " "), _plain(value)))
    return rows


def _topic_text(topic: Any) -> str:
    if isinstance(topic, dict):
        return " ".join(str(v) for v in topic.values())
    fields = [getattr(topic, n) for n in ("name", "msgtype", "count") if hasattr(topic, n)]
    return "  ".join(str(f) for f in fields) if fields else str(topic)


def _plain(value: Any) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k} {v}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return ", ".join(map(str, value))
    return str(value)


def _cmd_info(args: argparse.Namespace) -> int:
    source = open_args_source(args, args.source)
    rows = describe_source(source)
    if args.count:
        frames = with_depth = 0
        for frame in source:
            frames += 1
            with_depth += frame.depth is not None
        rows.append(("frames read", str(frames)))
        rows.append(("with depth", str(with_depth)))
        report = getattr(source, "report", None)
        if isinstance(report, dict):
            for key, value in report.items():
                rows.append((str(key).replace("_", " "), _plain(value)))
    width = max(len(k) for k, _ in rows) + 2
    print("\n".join(f"{k:<{width}}{v}" for k, v in rows))
    return 0


def _check_depth_scale(depth_scale: float) -> None:
    from gripsight.errors import UsageError

    low, high = DEPTH_SCALE_RANGE_M
    if not (math.isfinite(depth_scale) and depth_scale > 0):
        raise UsageError(
            f"--depth-scale: expected a positive number of metres per unit, got {depth_scale:g}"
        )
    if not low <= depth_scale <= high:
        raise UsageError(
            f"--depth-scale: {depth_scale:g} m per unit is implausible; expected {low:g} to "
            f"{high:g} (0.001 for millimetres)"
        )


def _intrinsics_text(info: Any) -> str:
    k = info.intrinsics
    if k is not None:
        return f"{k.width}x{k.height} fx {k.fx:g} fy {k.fy:g} cx {k.cx:g} cy {k.cy:g}"
    note = info.extra.get("camera_info_note")
    return f"none ({note})" if note else "none"


def _gripper_text(info: Any, with_gripper: int, written: int) -> str | None:
    topic = info.extra.get("gripper_topic")
    note = info.extra.get("gripper_note")
    if topic is None and note is None:
        return f"{with_gripper} of {written} frames" if with_gripper else None
    if with_gripper == 0:
        return f"none written: {note}" if note else "none written: no frame had a reading"
    text = f"{with_gripper} of {written} frames"
    if with_gripper < written:
        text += " (the others had no reading within the pair tolerance)"
    return text


def _cmd_convert(args: argparse.Namespace) -> int:
    from gripsight.errors import UsageError
    from gripsight.sinks.sequence import SequenceWriter

    if args.max_frames is not None and args.max_frames < 1:
        raise UsageError(f"--max-frames: expected >= 1, got {args.max_frames}")
    _check_depth_scale(args.depth_scale)
    out = Path(args.output)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not args.overwrite:
        raise UsageError(f"{out}: exists and is not empty; --overwrite replaces it")
    source = open_args_source(args, args.source)
    info = source.info
    if info.path is None and args.max_frames is None and info.frames is None:
        raise UsageError("convert: a live source needs --max-frames")
    total = (
        info.frames
        if args.max_frames is None
        else min(args.max_frames, info.frames or args.max_frames)
    )
    origin = info.extra.get("start_stamp_ns")
    written = with_gripper = 0
    with (
        progress_bar(total, "frames", enabled=not args.quiet) as update,
        SequenceWriter(
            args.output,
            fps=info.fps,
            depth_scale=args.depth_scale,
            intrinsics=info.intrinsics,
            camera=args.camera or info.camera,
            # a cut recording keeps no sequence label: its onset may lie past the cut
            label=info.label if args.max_frames is None else None,
            object=info.object,
            overwrite=args.overwrite,
            stamp_origin_ns=origin if isinstance(origin, int) else None,
        ) as writer,
    ):
        for frame in source:
            writer.write(frame)
            written += 1
            with_gripper += frame.gripper is not None
            update(written, total)
            if args.max_frames is not None and written >= args.max_frames:
                break
    rows = [
        ("source", str(args.source) if args.source else "RealSense camera"),
        ("frames written", str(written)),
        ("sequence written", str(args.output)),
        ("intrinsics", _intrinsics_text(info)),
    ]
    gripper = _gripper_text(info, with_gripper, written)
    if gripper is not None:
        rows.append(("gripper", gripper))
    report = getattr(source, "report", None)
    if isinstance(report, dict):
        for key, value in report.items():
            rows.append((str(key).replace("_", " "), _plain(value)))
    width = max(len(k) for k, _ in rows) + 2
    print("\n".join(f"{k:<{width}}{v}" for k, v in rows))
    return 0
