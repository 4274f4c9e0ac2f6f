"""``gripsight ros2``: the options of the ROS 2 node; the node is :mod:`gripsight.ros2.node`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from gripsight.cli.common import add_config_options, load_args_config
from gripsight.errors import UsageError

__all__ = ["add_ros2_parser", "add_ros2_arguments", "split_ros_args"]

_DESCRIPTION = """\
Run the grasp watcher (S2 grasp monitor and S0 slip detector, as `gripsight watch`) on a
live colour and depth stream and publish, per frame pair:
  ~/events  std_msgs/String  JSON: frame, stamp_s, state, held, slip, direction_deg,
                             magnitude_px, contact_points, reason
  ~/slip    std_msgs/Bool    slipping
  ~/held    std_msgs/Bool    held (not published while the monitor cannot judge)
It needs a sourced ROS 2 installation (see docs/ros2.md). The depth topic must be aligned
to the colour one (same size). ROS arguments follow --ros-args and go to rclpy, e.g.
`--ros-args -r __ns:=/left_arm`."""


def add_ros2_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``gripsight ros2`` (on top of a parser's own ``--debug``)."""
    from gripsight.ros2.node import NodeOptions

    defaults = NodeOptions()
    parser.add_argument(
        "--rgb-topic",
        metavar="TOPIC",
        default=defaults.rgb_topic,
        help="colour sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8, mono8; default %(default)s)",
    )
    parser.add_argument(
        "--depth-topic",
        metavar="TOPIC",
        default=defaults.depth_topic,
        help="depth sensor_msgs/Image aligned to colour (16UC1 mm or 32FC1 m; default %(default)s)",
    )
    parser.add_argument(
        "--calibration",
        metavar="gripper.toml",
        type=Path,
        help="the gripper's Lab colour range, as written by `gripsight grasp calibrate` "
        "(or set [grasp.gripper_lab] in --config)",
    )
    parser.add_argument(
        "--camera",
        choices=("external", "eye-in-hand"),
        default=defaults.camera,
        help="where the camera is mounted (default %(default)s: it sees the gripper)",
    )
    parser.add_argument(
        "--slop-s",
        metavar="S",
        type=float,
        default=defaults.slop_s,
        help="colour and depth pair when their stamps are this close (default %(default)s)",
    )
    parser.add_argument(
        "--queue-size",
        metavar="N",
        type=int,
        default=defaults.queue_size,
        help="messages kept per topic while pairing (default %(default)s)",
    )
    parser.add_argument(
        "--node-name", metavar="NAME", default=defaults.node_name, help="default %(default)s"
    )
    add_config_options(parser)


def add_ros2_parser(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
    common: argparse.ArgumentParser,
) -> None:
    """Add ``gripsight ros2``."""
    ros2 = commands.add_parser(
        "ros2",
        parents=[common],
        help="a ROS 2 node: subscribes to image topics, publishes slip and held events",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_ros2_arguments(ros2)
    ros2.set_defaults(handler=_cmd_ros2)


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """gripsight's arguments, and ``--ros-args ...`` (with everything after it)."""
    items = list(argv)
    if "--ros-args" in items:
        at = items.index("--ros-args")
        return items[:at], items[at:]
    return items, []


def _cmd_ros2(args: argparse.Namespace) -> int:
    from gripsight.cli.grasp import resolve_gripper_colour
    from gripsight.ros2.node import NodeOptions, import_rclpy, run_node

    if not args.slop_s > 0:
        raise UsageError(f"--slop-s: expected a positive number of seconds, got {args.slop_s}")
    if args.queue_size < 1:
        raise UsageError(f"--queue-size: expected >= 1, got {args.queue_size}")
    import_rclpy()  # before the colour: without ROS 2 nothing else matters
    config, colour_from = resolve_gripper_colour(load_args_config(args), args.calibration, None)
    options = NodeOptions(
        rgb_topic=args.rgb_topic,
        depth_topic=args.depth_topic,
        camera=args.camera,
        slop_s=args.slop_s,
        queue_size=args.queue_size,
        node_name=args.node_name,
    )
    return run_node(
        config, options, ros_args=getattr(args, "ros_args", ()), colour_from=colour_from
    )
