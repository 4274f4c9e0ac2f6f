"""The ``gripsight`` command line: argument parsing only; the work is in the library."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

try:  # Ctrl-C while the command is still starting: one line, as later on
    from gripsight import __version__
    from gripsight.cli.common import (
        add_config_options,
        add_rerun_options,
        debug_parent,
        load_args_config,
        progress_bar,
        rerun_sink_from_args,
        run_handler,
    )
    from gripsight.cli.evaluate import add_evaluate_parser
    from gripsight.cli.grasp import add_grasp_parsers
    from gripsight.cli.info import add_info_parsers
    from gripsight.cli.motion import add_motion_parser
    from gripsight.cli.ros2 import add_ros2_parser, split_ros_args
    from gripsight.cli.simulate import add_simulate_parser
    from gripsight.cli.sources import SOURCE_HELP, add_source_options, open_args_source
    from gripsight.cli.tactile import add_tactile_parser
    from gripsight.cli.tune import add_tune_parser
    from gripsight.config import Config, config_to_toml
    from gripsight.errors import SourceError, UsageError
except KeyboardInterrupt:  # pragma: no cover - tested in a subprocess
    print("gripsight: interrupted", file=sys.stderr)
    raise SystemExit(130) from None

if TYPE_CHECKING:  # the detectors are imported when a command runs, not to parse it
    from gripsight.runner import SlipSummary
    from gripsight.sources.base import Source

__all__ = ["main", "build_parser", "DEMO_CONFIG_NAME"]

#: The configuration file ``demo --save DIR`` writes into DIR (the sequence format has
#: no place for a configuration; readers of the format ignore the file).
DEMO_CONFIG_NAME = "gripsight.toml"


def _add_output_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--events",
        metavar="OUT.jsonl",
        type=Path,
        help="write one JSON object per frame (flushed per line)",
    )
    parser.add_argument("--csv", metavar="OUT.csv", type=Path, help="write one CSV row per frame")
    parser.add_argument(
        "--video",
        metavar="OUT.mp4",
        type=Path,
        help="write an annotated video: object ellipse, slip arrow and HSV flow panel",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    add_rerun_options(parser)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``gripsight`` command."""
    parser = argparse.ArgumentParser(
        prog="gripsight",
        description=(
            "Is the object in the gripper still held, is it slipping, how does it move?\n"
            "Slip detection from an RGB-D camera (S0), grasp-status monitoring from a\n"
            "camera that sees the gripper (S2), marker tracking on an optical tactile skin\n"
            "(S1), and the object's rigid motion from slip sensors or RGB-D (S3).\n"
            "--paper on any command runs the published pipelines as written."
        ),
        epilog=(
            "Exit status: 0 success, 1 unreadable or bad data, 2 usage or configuration "
            "mistake. Examples:\n"
            "  gripsight demo --video demo.mp4\n"
            "  gripsight slip recording/ --events slip.jsonl --set slip.threshold_px=1.5\n"
            "  gripsight grasp recording/ --calibration gripper.toml --video held.mp4\n"
            "  gripsight watch recording/ --events state.jsonl\n"
            "  gripsight tactile gelsight_clip/ --out tracks.csv --video tracks.mp4\n"
            "  gripsight motion readings.csv --geometry sensors.toml --out track.csv\n"
            "  gripsight evaluate dataset/ --optimize recall2 --report report/\n"
            "  gripsight tune dataset/ --trials 100 > tuned.toml\n"
            "  gripsight simulate sim/ --trials 50 --workers 2\n"
            "  gripsight info recording.bag\n"
            "  gripsight convert recording.bag sequence/ --rgb-topic /camera/color/image_raw\n"
            "  gripsight config show > gripsight.toml"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"gripsight {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback when something fails"
    )
    common = debug_parent()
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    slip = commands.add_parser(
        "slip",
        parents=[common],
        help="detect slip in a recording",
        description=(
            "Stream SOURCE through the S0 slip detector and print a summary. SOURCE is a "
            "sequence folder (with sequence.json, see docs/sequence-format.md), a video "
            "file, a folder of images, a RealSense recording or a ROS bag (pick its topics "
            "with --rgb-topic/--depth-topic; `gripsight info BAG` lists them); --realsense "
            "reads a live camera. Without depth the whole image is judged (no background "
            "removal)."
        ),
    )
    slip.add_argument("source", metavar="SOURCE", type=Path, nargs="?", help=SOURCE_HELP)
    _add_output_options(slip)
    add_source_options(slip)
    add_config_options(slip)
    slip.set_defaults(handler=_cmd_slip)

    demo = commands.add_parser(
        "demo",
        parents=[common],
        help="run the slip detector on the built-in sample",
        description=(
            "Run the slip detector on a built-in, procedurally generated RGB-D grasp "
            "(fixed seed): a textured object lifted off a textured table, with clutter "
            "moving behind it, that slips down part way through. Needs no files."
        ),
    )
    _add_output_options(demo)
    demo.add_argument(
        "--save",
        metavar="DIR",
        type=Path,
        help="also write the sample as a sequence folder, with the configuration the demo "
        f"ran with as DIR/{DEMO_CONFIG_NAME}: `gripsight slip DIR --config "
        f"DIR/{DEMO_CONFIG_NAME}` gives the demo's result",
    )
    demo.add_argument(
        "--overwrite",
        action="store_true",
        help="with --save: replace a sequence saved in DIR before (DIR must otherwise be "
        "empty or new)",
    )
    add_config_options(demo)
    demo.set_defaults(handler=_cmd_demo)

    add_grasp_parsers(commands, common)
    add_tactile_parser(commands, common)
    add_motion_parser(commands, common)
    add_info_parsers(commands, common)
    add_simulate_parser(commands, common)

    add_ros2_parser(commands, common)
    add_evaluate_parser(commands, common)
    add_tune_parser(commands, common)

    config = commands.add_parser(
        "config",
        help="show the effective configuration",
        description="Configuration commands.",
    )
    config_commands = config.add_subparsers(dest="config_command", metavar="ACTION")
    show = config_commands.add_parser(
        "show",
        parents=[common],
        help="print the effective configuration as TOML",
        description=(
            "Print the configuration that --config and --set give, as TOML that --config "
            "reads back. Without options: every key with its default."
        ),
    )
    add_config_options(show)
    show.set_defaults(handler=_cmd_config_show)
    config.set_defaults(handler=lambda args: _missing(config))
    return parser


def _missing(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def _print_summary(summary: SlipSummary, args: argparse.Namespace) -> None:
    first = "none"
    if summary.first_slip_frame is not None:
        first = f"{summary.first_slip_frame} (t = {summary.first_slip_stamp_s:.3f} s)"
    lines = [
        f"frames            {summary.frames}",
        f"valid frames      {summary.valid_frames}",
    ]
    if summary.invalid_reasons:
        why = ", ".join(f"{reason} ({n})" for reason, n in summary.invalid_reasons.items())
        lines.append(f"not judged        {why}")
    lines += [
        f"slip frames       {summary.slip_frames}",
        f"first slip frame  {first}",
        f"detector fps      {summary.fps:.1f}",
    ]
    for name in ("events", "csv", "video", "rerun"):
        path = getattr(args, name, None)
        if path is not None:
            lines.append(f"{name + ' written':<17} {path}")
    print("\n".join(lines))


def _run(source: Source, config: Config, args: argparse.Namespace) -> SlipSummary:
    with progress_bar(source.info.frames, "frames", enabled=not args.quiet) as update:
        from gripsight.runner import run_slip

        return run_slip(
            source,
            config.slip,
            events_path=args.events,
            csv_path=args.csv,
            video_path=args.video,
            progress=update,
            rerun=rerun_sink_from_args(args),
        )


def _cmd_slip(args: argparse.Namespace) -> int:

    config = load_args_config(args)
    source = open_args_source(args, args.source)
    summary = _run(source, config, args)
    print(f"source            {args.source or 'RealSense camera'}")
    _print_summary(summary, args)
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene, finger_calibration

    config = load_args_config(args)
    scene = demo_scene()
    fingers = config.slip.fingers
    if not fingers.left_closure_to_x_px and not fingers.right_closure_to_x_px:
        left, right = finger_calibration(scene)
        fingers = dataclasses.replace(
            fingers, left_closure_to_x_px=left, right_closure_to_x_px=right
        )
        config = dataclasses.replace(config, slip=dataclasses.replace(config.slip, fingers=fingers))
    source = SyntheticGraspSource(scene)
    if args.save is not None:
        _save_demo(source, config, args.save, overwrite=args.overwrite)
    summary = _run(source, config, args)
    onset = source.info.label.onset_frame
    print(
        f"sample            built-in synthetic grasp, {scene.width}x{scene.height} "
        f"at {scene.fps:g} fps (seed {scene.seed})"
    )
    _print_summary(summary, args)
    print(f"slip starts at    frame {onset} in the sample (ground truth)")
    if summary.first_slip_frame is not None and onset is not None:
        delay = summary.first_slip_frame - onset
        print(f"detection delay   {delay} frames ({delay / scene.fps:.3f} s)")
    if args.save is not None:
        replay = f"gripsight slip {args.save} --config {args.save / DEMO_CONFIG_NAME}"
        print(f"sample saved to   {args.save}  (the same result: {replay})")
    return 0


def _check_save_folder(folder: Path, *, overwrite: bool) -> None:
    """Refuse a ``--save`` folder that is a file, or holds files, unless ``overwrite``."""
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"--save {folder}: expected a folder, got a file")
    if folder.is_dir() and any(folder.iterdir()) and not overwrite:
        raise UsageError(
            f"--save {folder}: the folder is not empty; give a new or empty folder, or "
            "--overwrite to replace a sequence saved there"
        )


def _save_demo(source: Source, config: Config, folder: Path, *, overwrite: bool) -> None:
    """Write the demo's sample and the configuration it runs with into ``folder``."""
    from gripsight.sinks.sequence import SequenceWriter

    _check_save_folder(folder, overwrite=overwrite)
    info = source.info
    with SequenceWriter(
        folder,
        fps=info.fps,
        intrinsics=info.intrinsics,
        camera=info.camera,
        label=info.label,
        object=info.object,
        overwrite=overwrite,
    ) as writer:
        for frame in source:
            writer.write(frame)
    target = folder / DEMO_CONFIG_NAME
    header = (
        "# The configuration `gripsight demo` ran with, the sample's finger calibration\n"
        f"# included: gripsight slip {folder} --config {target}\n"
    )
    try:
        target.write_text(header + config_to_toml(config), encoding="utf-8")
    except OSError as err:
        raise SourceError(f"{target}: cannot write: {err.strerror or err}") from err


def _cmd_config_show(args: argparse.Namespace) -> int:
    sys.stdout.write(config_to_toml(load_args_config(args)))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gripsight`` command; returns the exit status."""
    try:
        parser = build_parser()
        items = list(sys.argv[1:] if argv is None else argv)
        ros_args: list[str] = []
        if items[:1] == ["ros2"]:  # everything from --ros-args on is rclpy's
            items, ros_args = split_ros_args(items)
        args = parser.parse_args(items)
    except KeyboardInterrupt:
        print("gripsight: interrupted", file=sys.stderr)
        return 130
    args.ros_args = ros_args
    if not hasattr(args, "handler"):
        parser.print_help(sys.stderr)
        return 2
    return run_handler(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
