"""``gripsight grasp``, ``gripsight grasp calibrate`` and ``gripsight watch``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gripsight.cli.common import (
    add_config_options,
    add_rerun_options,
    load_args_config,
    progress_bar,
    rerun_sink_from_args,
)
from gripsight.cli.sources import SOURCE_HELP, add_source_options, open_args_source
from gripsight.config import Config
from gripsight.errors import UsageError

__all__ = ["add_grasp_parsers", "resolve_gripper_colour"]

_GRASP_DESCRIPTION = """\
Is the gripper holding an object? Stream SOURCE (an RGB-D sequence folder from a camera
that sees the gripper, such as a robot's head camera with the arm entering from the
image bottom) through the S2 grasp monitor: Lab colour segmentation of the gripper,
depth edges (a jump of more than 1 cm, and every border of missing depth), the
gripper-coloured regions on the contours that start at the image bottom (where there are
none, the largest gripper-coloured region: grasp.gripper_isolation; "colour" skips the
contours and is the fastest), and the contact between the gripper and an object
contained between its fingers. A frame is held when that contact, measured in metres
along the gripper's boundary where object and gripper lie at one depth, is at least
grasp.min_contact_length_m long (--paper: S2's count of contact pixels); the reported
state changes after grasp.enter_frames held or grasp.leave_frames not-held frames in a
row. A frame whose gripper looks lighter or darker than its calibration says so in
reason.

Where the source has the gripper's finger readings (gripper.csv, a ROS bag's gripper
topic), they decide by default: held while the fingers stand stopped between open and
closed (neither closing nor opening fast), as a parallel gripper does on an object it
holds; the camera's verdict is still computed (frames it cannot judge say "camera: ..."
in reason). --set grasp.closure.mode=confirm needs both; =ignore (and --paper) uses the
camera alone.

The gripper's colour comes from, in this order: --calibration FILE (written by
`gripsight grasp calibrate`), the sequence's own calibration/ folder, or a
[grasp.gripper_lab] table in --config. With none of them the command stops with an
error: a colour range is specific to a gripper and its lighting.

  gripsight grasp calibrate DIR -o gripper.toml
derives the range from DIR's images and masks (NNN.png and NNN_mask.png, 255 = gripper;
DIR may be a sequence folder holding calibration/), robustly (1st to 99th percentile of
the gripper pixels per channel, widened by their spread), and prints how well it
separates gripper from background on those images."""

_WATCH_DESCRIPTION = """\
One record per frame for a robot controller: the S2 grasp monitor says whether the
object is held, and while it is, the slip detector judges the object the monitor
found between the fingers. state is holding, slipping, lost (not held after having
been held), empty (not held yet) or unknown (the monitor could not judge the frame).
Where the frames carry finger readings, a held grip that gives way (the closure moves
more than grasp.closure.give_way_change from where the fingers settled) is slipping
too, with reason "the grip gave way ..."; from a head camera (an external camera)
this is the only slip cue counted: S0's stabilised detector still runs and gives
magnitude_px, but fired on stable lifts as often as on slips there, so it counts only
with --set slip.watch_external=true (or --paper) (docs/grasp.md). The gripper colour
is found as for `gripsight grasp`."""


def add_grasp_parsers(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
    common: argparse.ArgumentParser,
) -> None:
    """Declare ``gripsight grasp`` and ``gripsight watch`` on the main sub-commands."""
    grasp = commands.add_parser(
        "grasp",
        parents=[common],
        help="is the gripper holding an object (S2); `grasp calibrate` for its colour",
        usage="gripsight grasp SOURCE [options]\n"
        "       gripsight grasp calibrate DIR -o gripper.toml",
        description=_GRASP_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    grasp.add_argument(
        "source",
        metavar="SOURCE",
        type=Path,
        nargs="?",
        help="RGB-D source: sequence folder, RealSense recording or ROS bag (or the word "
        "calibrate); omit with --realsense",
    )
    grasp.add_argument(
        "folder",
        metavar="DIR",
        type=Path,
        nargs="?",
        help="with calibrate: the calibration images and masks",
    )
    grasp.add_argument(
        "-o",
        "--output",
        metavar="gripper.toml",
        type=Path,
        help="with calibrate: where to write the calibrated range",
    )
    _add_calibration_option(grasp)
    grasp.add_argument(
        "--events",
        metavar="OUT.jsonl",
        type=Path,
        help="write one JSON line per frame: frame, stamp_s, held, "
        "contact_points, gripper_pixels, valid, reason",
    )
    grasp.add_argument("--csv", metavar="OUT.csv", type=Path, help="write the same records as CSV")
    grasp.add_argument(
        "--video",
        metavar="OUT.mp4",
        type=Path,
        help="write a video with the Lab mask, the arm contour and the "
        "contact points drawn (as S2 Fig. 10)",
    )
    add_rerun_options(grasp)
    grasp.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    add_source_options(grasp)
    add_config_options(grasp)
    grasp.set_defaults(handler=_cmd_grasp)

    watch = commands.add_parser(
        "watch",
        parents=[common],
        help="held, slipping or lost, per frame (grasp monitor and slip detector joined)",
        description=_WATCH_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    watch.add_argument("source", metavar="SOURCE", type=Path, nargs="?", help=SOURCE_HELP)
    _add_calibration_option(watch)
    watch.add_argument(
        "--events",
        metavar="OUT.jsonl",
        type=Path,
        help="write one JSON line per frame: frame, stamp_s, state, held, "
        "slip, direction_deg, magnitude_px, contact_points, reason",
    )
    watch.add_argument("--csv", metavar="OUT.csv", type=Path, help="the same records as CSV")
    add_rerun_options(watch)
    watch.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    add_source_options(watch)
    add_config_options(watch)
    watch.set_defaults(handler=_cmd_watch)


def _add_calibration_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--calibration",
        metavar="gripper.toml",
        type=Path,
        help="the gripper's Lab colour range, as written by `gripsight grasp calibrate`",
    )


def resolve_gripper_colour(
    config: Config, calibration: Path | None, source: Path | None
) -> tuple[Config, str]:
    """The configuration with the gripper colour to use, and where it came from.

    :func:`gripsight.sources.calibration.resolve_gripper_colour` with the command line's
    words: ``calibration`` is ``--calibration``, ``source`` the sequence folder.

    Raises
    ------
    UsageError
        None of the three gives a colour.
    ConfigError, SourceError
        The calibration file or folder cannot be used.
    """
    import dataclasses

    from gripsight.sources.calibration import NoGripperColour
    from gripsight.sources.calibration import resolve_gripper_colour as resolve

    try:
        lab, where = resolve(config.grasp, calibration=calibration, sequence=source)
    except NoGripperColour as err:
        raise UsageError(
            "no gripper colour: give --calibration gripper.toml (from `gripsight grasp "
            "calibrate DIR -o gripper.toml`), add a calibration/ folder to the sequence, "
            "or set [grasp.gripper_lab] in --config"
        ) from err
    grasp = dataclasses.replace(config.grasp, gripper_lab=lab)
    return dataclasses.replace(config, grasp=grasp), where


def _cmd_grasp(args: argparse.Namespace) -> int:
    if str(args.source) == "calibrate":
        return _cmd_calibrate(args)
    if args.folder is not None or args.output is not None:
        raise UsageError("grasp: DIR and -o belong to `gripsight grasp calibrate DIR -o FILE`")
    from gripsight.runner import run_grasp

    source = open_args_source(args, args.source)  # an unreadable source is said first
    config, where = resolve_gripper_colour(load_args_config(args), args.calibration, args.source)
    rerun = rerun_sink_from_args(args)
    with progress_bar(source.info.frames, "frames", enabled=not args.quiet) as update:
        summary = run_grasp(
            source,
            config.grasp,
            events_path=args.events,
            csv_path=args.csv,
            video_path=args.video,
            progress=update,
            rerun=rerun,
        )
    changes = (
        ", ".join(f"{frame}: {'held' if held else 'not held'}" for frame, held in summary.changes)
        or "none"
    )
    lines = [
        f"source            {args.source or 'RealSense camera'}",
        f"gripper colour    {where}",
        f"frames            {summary.frames}",
        f"valid frames      {summary.valid_frames}",
    ]
    if summary.invalid_reasons:
        why = ", ".join(f"{r} ({n})" for r, n in summary.invalid_reasons.items())
        lines.append(f"not judged        {why}")
    if summary.readings_frames:
        lines.append(
            f"decided by        finger readings on {summary.readings_frames} frames "
            f"(the camera agreed on {summary.camera_agreed_frames})"
        )
    if summary.hole_frames:
        lines.append(
            f"on missing depth  {summary.hole_frames} frames held by the camera on a region "
            "without depth between the fingers (a transparent object?)"
        )
    lines += [
        f"held frames       {summary.held_frames}",
        f"changes           {changes}",
        f"ms per frame      {summary.ms_per_frame:.2f}",
    ]
    for name in ("events", "csv", "video", "rerun"):
        path = getattr(args, name)
        if path is not None:
            lines.append(f"{name + ' written':<17} {path}")
    print("\n".join(lines))
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from gripsight.sinks.calibration import write_calibration
    from gripsight.sources.calibration import calibrate_folder

    if args.folder is None or args.output is None:
        raise UsageError("grasp calibrate: expected `gripsight grasp calibrate DIR -o FILE`")
    config = load_args_config(args)
    lab, report, images = calibrate_folder(args.folder, params=config.grasp.calibration)
    write_calibration(args.output, lab, report, names=images.names, source=images.folder)
    tpr, fpr = 100 * report.true_positive_rate, 100 * report.false_positive_rate
    lines = [
        f"calibration images  {len(images)} in {images.folder}",
        f"Lab range           L {lab.l_min}-{lab.l_max}, a {lab.a_min}-{lab.a_max}, "
        f"b {lab.b_min}-{lab.b_max} (OpenCV 8-bit Lab)",
        f"gripper in range    {tpr:.2f} % of gripper pixels",
        f"background in range {fpr:.2f} % of background pixels",
        f"IoU with the masks  {report.iou:.3f}",
        f"written             {args.output}",
    ]
    print("\n".join(lines))
    if report.iou < 0.5:
        print(
            "warning: the range separates gripper from background poorly on these "
            "images; check the masks, or add images",
            file=sys.stderr,
        )
    return 0


def _cmd_watch(args: argparse.Namespace) -> int:
    from gripsight.runner import run_watch

    source = open_args_source(args, args.source)  # an unreadable source is said first
    config, where = resolve_gripper_colour(load_args_config(args), args.calibration, args.source)
    rerun = rerun_sink_from_args(args)
    with progress_bar(source.info.frames, "frames", enabled=not args.quiet) as update:
        summary = run_watch(
            source, config, events_path=args.events, csv_path=args.csv, progress=update, rerun=rerun
        )
    states = ", ".join(f"{state} {n}" for state, n in summary.states.items())
    changes = ", ".join(f"{frame}: {state}" for frame, state in summary.changes) or "none"
    lines = [
        f"source            {args.source or 'RealSense camera'}",
        f"gripper colour    {where}",
        f"frames            {summary.frames}",
        f"states            {states}",
        f"changes           {changes}",
        f"ms per frame      {summary.ms_per_frame:.2f}",
    ]
    for name in ("events", "csv", "rerun"):
        path = getattr(args, name)
        if path is not None:
            lines.append(f"{name + ' written':<17} {path}")
    print("\n".join(lines))
    return 0
