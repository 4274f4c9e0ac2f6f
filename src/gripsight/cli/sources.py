"""Source options shared by every command that reads frames: ROS bag topics and live
RealSense cameras."""

from __future__ import annotations

import argparse
from pathlib import Path

from gripsight.errors import UsageError
from gripsight.sources import Source, open_camera, open_source

__all__ = ["add_source_options", "open_args_source", "SOURCE_HELP"]

#: What SOURCE may be, for help texts.
SOURCE_HELP = (
    "sequence folder, video, image folder, RealSense recording (.bag), ROS bag (.bag, or a "
    "ROS 2 bag folder / .db3 / .mcap); omit with --realsense"
)


def add_source_options(parser: argparse.ArgumentParser) -> None:
    """``--rgb-topic``, ``--depth-topic``, ``--gripper-topic``, ``--pair-tolerance-s``
    (ROS bags) and ``--realsense [SERIAL]`` (a live camera)."""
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
        "--pair-tolerance-s",
        metavar="S",
        type=float,
        help="ROS bag: colour and depth pair when their stamps are this close (default 0.02)",
    )
    group.add_argument(
        "--realsense",
        metavar="SERIAL",
        nargs="?",
        const="",
        help="read a live RealSense camera instead of SOURCE (the first one "
        "found, or the one with this serial number)",
    )


def open_args_source(args: argparse.Namespace, path: Path | None) -> Source:
    """The source the command line names: ``path``, or a live camera with ``--realsense``."""
    realsense = getattr(args, "realsense", None)
    if realsense is not None:
        if path is not None:
            raise UsageError("--realsense reads a live camera: give no SOURCE with it")
        return open_camera(realsense or None)
    if path is None:
        raise UsageError("expected SOURCE (or --realsense for a live camera)")
    return open_source(
        path,
        rgb_topic=getattr(args, "rgb_topic", None),
        depth_topic=getattr(args, "depth_topic", None),
        gripper_topic=getattr(args, "gripper_topic", None),
        tolerance_s=getattr(args, "pair_tolerance_s", None),
    )
