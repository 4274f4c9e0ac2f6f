"""``gripsight tactile``: motion on an optical tactile skin from its markers (S1)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from gripsight.cli.common import (
    add_config_options,
    add_rerun_options,
    load_args_config,
    progress_bar,
    rerun_sink_from_args,
)
from gripsight.cli.sources import SOURCE_HELP, add_source_options, open_args_source
from gripsight.events import TACTILE_METHODS, TactileMethod

__all__ = ["add_tactile_parser"]

_DESCRIPTION = """\
How does what presses on a tactile skin move? Stream SOURCE (a sequence folder, a video
or an image folder from a camera watching a marker or pin array: S1's pillow, a TacTip,
a GelSight Mini) through S1's trackers, each against a reference frame (the first
unless --reference-frame):

  lk          Shi-Tomasi corners followed by Lucas-Kanade: mean and median displacement
  blob        SimpleBlobDetector markers matched to the reference: median displacement
  brightness  mean grey level in the marker region (S1's proxy for press depth)

Preprocessing (S1 §2.3) is set in [tactile.preprocess]: brightening, a rectangular or
circular region, and --binary frames (threshold 100 and a 4 x 4 opening and closing,
S1's webcam; S1's fibrescope used 50 and 2). Displacements are in pixels, x right and y
down.

Output: --out writes one CSV row per frame, frame,stamp_s and the method's columns
(dx_px,dy_px,[median_dx_px,median_dy_px,]points or brightness; with several methods
prefixed lk_ and blob_). --points writes every Lucas-Kanade track, --video draws them
(S1 Fig. 8). --rerun writes a Rerun recording of the frames, the tracked points with
their displacement arrows, and every column as a time series.

Examples:
  gripsight tactile clip/ --method lk --out tracks.csv --video tracks.mp4
  gripsight tactile pillow.mp4 --binary --set tactile.preprocess.threshold=50 \\
      --set tactile.preprocess.kernel_px=2 --set tactile.preprocess.region.shape=\\"circle\\"
"""


def add_tactile_parser(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
    common: argparse.ArgumentParser,
) -> None:
    """Declare ``gripsight tactile`` on the main parser's sub-commands."""
    parser = commands.add_parser(
        "tactile",
        parents=[common],
        help="track the markers of an optical tactile skin (S1): LK, blobs, brightness",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("source", metavar="SOURCE", type=Path, nargs="?", help=SOURCE_HELP)
    parser.add_argument(
        "--method",
        choices=[*TACTILE_METHODS, "all"],
        default="all",
        help="which tracker to run (default: all)",
    )
    parser.add_argument(
        "--reference-frame",
        metavar="N",
        type=int,
        help="measure displacements from frame N (default "
        "tactile.reference_frame, 0: the first frame, as S1)",
    )
    parser.add_argument(
        "--binary",
        action="store_true",
        help="track binarised frames (S1 §2.3) instead of grey levels",
    )
    parser.add_argument(
        "--out",
        metavar="tracks.csv",
        type=Path,
        help="one CSV row per frame with the methods' columns",
    )
    parser.add_argument(
        "--events", metavar="OUT.jsonl", type=Path, help="the same rows as JSON lines"
    )
    parser.add_argument(
        "--points",
        metavar="points.csv",
        type=Path,
        help="every Lucas-Kanade track: frame,stamp_s,id,ref_x_px,ref_y_px,x_px,y_px",
    )
    parser.add_argument(
        "--video", metavar="OUT.mp4", type=Path, help="a video with the tracks drawn (S1 Fig. 8)"
    )
    parser.add_argument(
        "--video-gain",
        metavar="G",
        type=float,
        default=1.0,
        help="draw displacement lines G times their length (default 1)",
    )
    add_rerun_options(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    add_source_options(parser)
    add_config_options(parser)
    parser.set_defaults(handler=_cmd_tactile)


def _cmd_tactile(args: argparse.Namespace) -> int:
    from gripsight.errors import UsageError
    from gripsight.runner import run_tactile

    source = open_args_source(args, args.source)
    config = load_args_config(args)
    params = config.tactile
    if args.reference_frame is not None:
        if args.reference_frame < 0:
            raise UsageError(f"--reference-frame: expected >= 0, got {args.reference_frame}")
        params = dataclasses.replace(params, reference_frame=args.reference_frame)
    if args.binary:
        params = dataclasses.replace(
            params, preprocess=dataclasses.replace(params.preprocess, binary=True)
        )
    if args.video_gain <= 0:
        raise UsageError(f"--video-gain: expected > 0, got {args.video_gain}")
    frames = source.info.frames
    if frames is not None and params.reference_frame >= frames:
        raise UsageError(
            f"--reference-frame: expected a frame of the source (0..{frames - 1}), "
            f"got {params.reference_frame}"
        )
    methods: tuple[TactileMethod, ...] = TACTILE_METHODS if args.method == "all" else (args.method,)
    rerun = rerun_sink_from_args(args)
    with progress_bar(frames, "frames", enabled=not args.quiet) as update:
        summary = run_tactile(
            source,
            params,
            methods=methods,
            csv_path=args.out,
            events_path=args.events,
            points_path=args.points,
            video_path=args.video,
            video_gain=args.video_gain,
            progress=update,
            rerun=rerun,
        )
    lines = [
        f"source            {args.source or 'RealSense camera'}",
        f"methods           {', '.join(methods)}",
        f"frames            {summary.frames}",
        f"reference frame   {summary.reference_frame}",
        f"measured frames   {summary.valid_frames}",
    ]
    if summary.invalid_reasons:
        why = ", ".join(f"{r} ({n})" for r, n in summary.invalid_reasons.items())
        lines.append(f"not measured      {why}")
    if summary.lk_points_initial is not None:
        kept = summary.lk_points_final or 0
        share = kept / summary.lk_points_initial if summary.lk_points_initial else 0.0
        lines.append(
            f"LK points         {summary.lk_points_initial} on the reference, {kept} at the "
            f"end ({100 * share:.0f} %), {summary.lk_points_lost} lost, "
            f"{summary.lk_points_added} re-detected"
        )
    if summary.blob_markers is not None:
        lines.append(
            f"blob markers      {summary.blob_markers} on the reference, "
            f"{summary.blob_markers_final} matched at the end"
        )
    lines.append(f"tracker fps       {summary.fps:.1f}")
    for name, path in (
        ("csv", args.out),
        ("events", args.events),
        ("points", args.points),
        ("video", args.video),
        ("rerun", args.rerun),
    ):
        if path is not None:
            lines.append(f"{name + ' written':<17} {path}")
    print("\n".join(lines))
    return 0
