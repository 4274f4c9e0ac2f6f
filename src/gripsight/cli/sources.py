"""Source options shared by every command that reads frames: ROS bag topics and live
RealSense cameras."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from gripsight.errors import UsageError
from gripsight.sources import BAG_EXTENSIONS, Source, open_camera, open_source

__all__ = ["add_source_options", "open_args_source", "SOURCE_HELP"]

#: What SOURCE may be, for help texts.
SOURCE_HELP = (
    "sequence folder, video, image folder, RealSense recording (.bag), ROS bag (.bag, or a "
    "ROS 2 bag folder / .db3 / .mcap); omit with --realsense"
)

#: The ROS bag options: argparse destination -> option, in the order they are checked.
_BAG_FLAGS: dict[str, str] = {
    "rgb_topic": "--rgb-topic",
    "depth_topic": "--depth-topic",
    "gripper_topic": "--gripper-topic",
    "camera_info_topic": "--camera-info-topic",
    "pair_tolerance_s": "--pair-tolerance-s",
    "gripper_open": "--gripper-open",
    "gripper_closed": "--gripper-closed",
}


def add_source_options(parser: argparse.ArgumentParser) -> None:
    """``--rgb-topic``, ``--depth-topic``, ``--gripper-topic``, ``--camera-info-topic``,
    ``--pair-tolerance-s``, ``--gripper-open`` / ``--gripper-closed`` (ROS bags) and
    ``--realsense [SERIAL]`` (a live camera)."""
    group = parser.add_argument_group("ROS bags and cameras")
    group.add_argument(
        "--rgb-topic",
        metavar="TOPIC",
        help="ROS bag: the colour topic (default: the image topic found; "
        "`gripsight info BAG` lists them)",
    )
    group.add_argument(
        "--depth-topic",
        metavar="TOPIC",
        help="ROS bag: the depth topic (16UC1 in mm or 32FC1 in m)",
    )
    group.add_argument(
        "--gripper-topic", metavar="TOPIC", help="ROS bag: sensor_msgs/JointState finger positions"
    )
    group.add_argument(
        "--camera-info-topic",
        metavar="TOPIC",
        help="ROS bag: sensor_msgs/CameraInfo of the colour camera, for the intrinsics "
        "(default: camera_info beside the colour topic; '' for none)",
    )
    group.add_argument(
        "--pair-tolerance-s",
        metavar="S",
        type=float,
        help="ROS bag: colour and depth pair when their stamps are this close (default 0.02)",
    )
    group.add_argument(
        "--gripper-open",
        metavar="POS",
        type=float,
        help="ROS bag: joint position of the open gripper, closure 0 (the joint's unit, "
        "m or rad; default: the largest position seen)",
    )
    group.add_argument(
        "--gripper-closed",
        metavar="POS",
        type=float,
        help="ROS bag: joint position of the closed gripper, closure 1 (default: the "
        "position seen farthest from the open one; give one of the two for a gripper "
        "whose position grows as it closes)",
    )
    group.add_argument(
        "--realsense",
        metavar="SERIAL",
        nargs="?",
        const="",
        help="read a live RealSense camera instead of SOURCE (the first one "
        "found, or the one with this serial number)",
    )


def _may_be_bag(path: Path) -> bool:
    """What :func:`gripsight.sources.open_source` would hand to a bag reader."""
    if path.is_file():
        return path.suffix.lower() in BAG_EXTENSIONS
    if path.is_dir() and not (path / "sequence.json").is_file():
        try:
            return (path / "metadata.yaml").is_file() or any(
                p.suffix in (".db3", ".mcap") for p in path.iterdir()
            )
        except OSError:
            return False
    return False


def _bag_options(args: argparse.Namespace) -> dict[str, Any]:
    """The ROS bag options given, checked; the keywords of the bag reader."""
    given = {dest: getattr(args, dest, None) for dest in _BAG_FLAGS}
    tolerance = given["pair_tolerance_s"]
    if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0):
        raise UsageError(
            f"--pair-tolerance-s: expected a positive number of seconds, got {tolerance}"
        )
    for dest in ("gripper_open", "gripper_closed"):
        value = given[dest]
        if value is not None and not math.isfinite(value):
            raise UsageError(f"{_BAG_FLAGS[dest]}: expected a finite joint position, got {value}")
    if given["gripper_open"] is not None and given["gripper_open"] == given["gripper_closed"]:
        raise UsageError(
            f"--gripper-open and --gripper-closed: expected two positions, got "
            f"{given['gripper_open']:g} for both"
        )
    return {
        "rgb_topic": given["rgb_topic"],
        "depth_topic": given["depth_topic"],
        "gripper_topic": given["gripper_topic"],
        "camera_info_topic": given["camera_info_topic"],
        "tolerance_s": tolerance,
        "gripper_open_m": given["gripper_open"],
        "gripper_closed_m": given["gripper_closed"],
    }


def open_args_source(args: argparse.Namespace, path: Path | None) -> Source:
    """The source the command line names: ``path``, or a live camera with ``--realsense``."""
    realsense = getattr(args, "realsense", None)
    if realsense is not None:
        if path is not None:
            raise UsageError("--realsense reads a live camera: give no SOURCE with it")
        return open_camera(realsense or None)
    if path is None:
        raise UsageError("expected SOURCE (or --realsense for a live camera)")
    options = _bag_options(args)
    if path.exists() and not _may_be_bag(path):
        given = [flag for dest, flag in _BAG_FLAGS.items() if getattr(args, dest, None) is not None]
        if given:
            raise UsageError(f"{', '.join(given)}: apply to ROS bags only; {path} is not one")
    return open_source(path, **options)
