"""``gripsight motion``: the object's rigid motion in the hand (S3), from slip sensors or
from an RGB-D camera."""

from __future__ import annotations

import argparse
import csv
import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from gripsight.cli.common import add_config_options, load_args_config, progress_bar
from gripsight.errors import SourceError, UsageError

if TYPE_CHECKING:
    from gripsight.config import MotionParams
    from gripsight.motion.track import TrackRow

__all__ = ["add_motion_parser"]

_DESCRIPTION = """\
How did the object move in the hand? From slip sensors at known contact points (S3):

  gripsight motion READINGS.csv --geometry sensors.toml --out track.csv [--plot track.png]

READINGS.csv has a header and one row per state change and sensor, either
state,sensor,dx_m,dy_m (displacement along the sensor's x and y axes) or
state,sensor,displacement_m,direction_deg (S3's L and θ, θ from the x axis towards y).
Row state = k is the slip between state k-1 and state k (k >= 1). sensors.toml has one
[[sensor]] table per sensor, in the gripper frame:

  [[sensor]]
  name = "left_top"
  position_m = [0.0, 0.034, 0.012]   # contact point
  x_axis = [1.0, 0.0, 0.0]           # the sensor's in-plane measuring axes
  y_axis = [0.0, 0.0, 1.0]
  scale = [1.0, 1.0]                 # optional; from `gripsight motion calibrate`

Each state change is registered (S3: SVD, or Horn's unit quaternion with --method horn)
on the contact points and where they slid to, then (gripsight, off with --paper) refined
on the sensors' in-plane model. --out writes one row per state from 0 (the identity):
state,rx_deg,ry_deg,rz_deg,tx_m,ty_m,tz_m,residual_m, the object's pose relative to
state 0 in the gripper frame: angles about x, y, z in the --euler sequence (scipy's
convention, lower case extrinsic; default xyz), the translation of the point that was at
the gripper origin, and the step's residual.

  gripsight motion calibrate RUN.csv --geometry sensors.toml -o calibrated.toml

fits each sensor's scale factors (S3 "Calibration of slip sensor") from a run with known
displacements: RUN.csv has sensor,known_dx_m,known_dy_m,dx_m,dy_m, a row per trial.

  gripsight motion --rgbd SEQUENCE --out track.csv [--plot track.png]

(gripsight, beyond S3) tracks corners on the near object of an RGB-D sequence (depth
and intrinsics needed), back-projects them and registers successive 3-D point sets with
RANSAC: the same columns, the object's motion relative to the camera (an eye-in-hand
camera: relative to the hand), from the first frame.
"""


def add_motion_parser(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
    common: argparse.ArgumentParser,
) -> None:
    """Declare ``gripsight motion`` on the main parser's sub-commands."""
    parser = commands.add_parser(
        "motion",
        parents=[common],
        help="the object's rigid motion in the hand (S3): from slip sensors or RGB-D",
        usage="gripsight motion READINGS.csv --geometry sensors.toml --out track.csv\n"
        "       gripsight motion calibrate RUN.csv --geometry sensors.toml -o FILE\n"
        "       gripsight motion --rgbd SEQUENCE --out track.csv",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "readings",
        metavar="READINGS.csv",
        type=Path,
        nargs="?",
        help="slip readings (or the word calibrate)",
    )
    parser.add_argument(
        "run", metavar="RUN.csv", type=Path, nargs="?", help="with calibrate: the calibration run"
    )
    parser.add_argument(
        "--geometry", metavar="sensors.toml", type=Path, help="the sensors' positions and axes"
    )
    parser.add_argument(
        "--rgbd",
        metavar="SEQUENCE",
        type=Path,
        help="estimate the motion from an RGB-D sequence instead",
    )
    parser.add_argument(
        "--method", choices=["svd", "horn"], help="registration (default motion.method, svd)"
    )
    parser.add_argument(
        "--euler",
        metavar="SEQ",
        help="Euler sequence of the angles (default motion.euler_sequence, xyz)",
    )
    parser.add_argument("--out", metavar="track.csv", type=Path, help="the track table")
    parser.add_argument("--plot", metavar="track.png", type=Path, help="a picture of the track")
    parser.add_argument(
        "-o", "--output", metavar="FILE", type=Path, help="with calibrate: the calibrated geometry"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    add_config_options(parser)
    parser.set_defaults(handler=_cmd_motion)


def _write_track(path: Path, rows: Sequence[TrackRow]) -> None:
    from gripsight.motion.track import TRACK_COLUMNS

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(TRACK_COLUMNS)
            for row in rows:
                writer.writerow(
                    [f"{v:.9g}" if isinstance(v, float) else v for v in row.to_dict().values()]
                )
    except OSError as err:
        raise SourceError(f"{path}: cannot write: {err.strerror}") from err


def _check_plot(path: Path | None) -> None:
    """Refuse a ``--plot`` path that cannot be written, before any work."""
    if path is None:
        return
    from gripsight.motion.plot import check_plot_path

    try:
        check_plot_path(path)
    except UsageError as err:
        if "matplotlib is not installed" in str(err):
            raise UsageError(f"--plot: {err}") from err
        raise


def _cmd_motion(args: argparse.Namespace) -> int:
    config = load_args_config(args)
    _check_plot(args.plot)
    params = config.motion
    if args.method is not None:
        params = dataclasses.replace(params, method=args.method)
    if args.euler is not None:
        params = dataclasses.replace(params, euler_sequence=args.euler)  # validated there
    if args.readings is not None and str(args.readings) == "calibrate":
        return _cmd_calibrate(args)
    if args.run is not None or args.output is not None:
        raise UsageError("motion: RUN.csv and -o belong to `gripsight motion calibrate`")
    if args.rgbd is not None:
        if args.readings is not None or args.geometry is not None:
            raise UsageError("motion: --rgbd takes a sequence, not READINGS.csv or --geometry")
        return _cmd_rgbd(args, params)
    if args.readings is None or args.geometry is None:
        raise UsageError(
            "motion: expected READINGS.csv --geometry sensors.toml, or --rgbd SEQUENCE"
        )
    from gripsight.motion.sensors import check_sensor_layout
    from gripsight.motion.track import sensor_track, track_rows
    from gripsight.sources.sensors import read_geometry, read_readings

    sensors = read_geometry(args.geometry)
    check_sensor_layout(sensors, source=args.geometry)
    readings = read_readings(args.readings, sensors)
    steps, poses = sensor_track(sensors, readings, params=params)
    rows = track_rows(poses, steps, euler_sequence=params.euler_sequence)
    last = rows[-1]
    lines = [
        f"readings          {args.readings}: {len(steps)} state changes, {len(sensors)} sensors",
        f"solver            {params.method}{' + in-plane refinement' if params.refine else ''}",
        f"last state        {last.state}: rotation ({last.rx_deg:.2f}, {last.ry_deg:.2f}, "
        f"{last.rz_deg:.2f}) deg ({params.euler_sequence}), translation "
        f"({1000 * last.tx_m:.2f}, {1000 * last.ty_m:.2f}, {1000 * last.tz_m:.2f}) mm",
        f"largest residual  {1000 * max(r.residual_m for r in rows):.3f} mm",
    ]
    if args.out is not None:
        _write_track(args.out, rows)
        lines.append(f"track written     {args.out}")
    if args.plot is not None:
        import numpy as np

        from gripsight.motion.plot import plot_track

        plot_track(
            args.plot,
            rows,
            points_m=np.stack([s.position_m for s in sensors]),
            poses=[p.as_matrix() for p in poses],
            title=str(args.readings),
        )
        lines.append(f"plot written      {args.plot}")
    print("\n".join(lines))
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from gripsight.motion.sensors import calibrate_scales
    from gripsight.sinks.sensors import write_geometry
    from gripsight.sources.sensors import read_calibration_run, read_geometry

    if args.run is None or args.geometry is None or args.output is None:
        raise UsageError(
            "motion calibrate: expected `gripsight motion calibrate RUN.csv "
            "--geometry sensors.toml -o calibrated.toml`"
        )
    sensors = read_geometry(args.geometry)
    trials = read_calibration_run(args.run, sensors)
    calibrated, report = calibrate_scales(sensors, trials)
    write_geometry(
        args.output,
        calibrated,
        comment=f"scales fitted by `gripsight motion calibrate` from {args.run}",
    )
    print(f"calibration run   {args.run}: {len(trials)} trials")
    for name, r in report.items():
        before = "-" if r["rms_error_before_m"] is None else f"{1000 * r['rms_error_before_m']:.3f}"
        after = "-" if r["rms_error_after_m"] is None else f"{1000 * r['rms_error_after_m']:.3f}"
        sx, sy = r["scale"]
        print(
            f"{name:<18}{r['trials']:>3} trials  scale x {sx:.4f}  y {sy:.4f}  "
            f"RMS error {before} -> {after} mm"
        )
    print(f"written           {args.output}")
    return 0


def _cmd_rgbd(args: argparse.Namespace, params: MotionParams) -> int:
    from gripsight.motion.track import track_rows
    from gripsight.motion.vision import VisionMotionTracker
    from gripsight.sources import open_source

    source = open_source(args.rgbd)
    intrinsics = source.info.intrinsics
    if intrinsics is None:
        raise SourceError(
            f'{args.rgbd}: the vision path needs the camera intrinsics (sequence.json "intrinsics")'
        )
    if not source.info.has_depth:
        raise SourceError(f"{args.rgbd}: the vision path needs depth")
    tracker = VisionMotionTracker(intrinsics, params.vision)
    steps = []
    invalid = 0
    with progress_bar(source.info.frames, "frames", enabled=not args.quiet) as update:
        for i, frame in enumerate(source):
            step = tracker.update(frame)
            if i > 0:
                steps.append(step)
                invalid += not step.valid
            update(i + 1, source.info.frames)
    from gripsight.motion.registration import RigidMotion
    from gripsight.motion.track import compose_track

    motions = [
        s.motion if s.valid and s.motion is not None else RigidMotion.identity() for s in steps
    ]
    poses = compose_track(motions)
    rows = track_rows(poses, motions, euler_sequence=params.euler_sequence)
    last = rows[-1]
    lines = [
        f"sequence          {args.rgbd}: {len(poses)} frames",
        f"frames not judged {invalid} (counted as no motion)",
        f"last frame        rotation ({last.rx_deg:.2f}, {last.ry_deg:.2f}, {last.rz_deg:.2f}) "
        f"deg, translation ({1000 * last.tx_m:.2f}, {1000 * last.ty_m:.2f}, "
        f"{1000 * last.tz_m:.2f}) mm (camera frame)",
    ]
    if args.out is not None:
        _write_track(args.out, rows)
        lines.append(f"track written     {args.out}")
    if args.plot is not None:
        from gripsight.motion.plot import plot_track

        plot_track(args.plot, rows, title=str(args.rgbd))
        lines.append(f"plot written      {args.plot}")
    print("\n".join(lines))
    return 0
