"""``gripsight ros2``: a ROS 2 node that watches a grasp and publishes held and slip.

It subscribes to a colour and a depth ``sensor_msgs/Image`` topic, pairs them by header
stamp (``message_filters.ApproximateTimeSynchronizer`` when message_filters is installed,
otherwise :class:`StampPairer`), runs :class:`~gripsight.fusion.Watcher` on each pair and
publishes ``~/events`` (``std_msgs/String``, JSON), ``~/slip`` and ``~/held``
(``std_msgs/Bool``); see :mod:`gripsight.ros2.messages` and ``docs/ros2.md``.

rclpy is imported only when the node starts; it comes with a ROS 2 installation
(``source /opt/ros/<distro>/setup.bash``), not from pip.
"""

from __future__ import annotations

import argparse
import sys
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from gripsight.errors import SourceError, UsageError

__all__ = [
    "ROS_HINT",
    "StampPairer",
    "add_ros2_arguments",
    "build_parser",
    "import_rclpy",
    "main",
    "run",
]

#: Where rclpy comes from.
ROS_HINT = "a ROS 2 installation (source /opt/ros/<distro>/setup.bash)"

_DESCRIPTION = """\
Run the grasp watcher (S2 grasp monitor and S0 slip detector, as `gripsight watch`) on a
live colour and depth stream and publish, per frame pair:
  ~/events  std_msgs/String  JSON: frame, stamp_s, state, held, slip, direction_deg,
                             magnitude_px, contact_points, reason
  ~/slip    std_msgs/Bool    slipping
  ~/held    std_msgs/Bool    held (not published while the monitor cannot judge)
The depth topic must be aligned to the colour one (same size). ROS arguments follow
--ros-args, e.g. `--ros-args -r __ns:=/left_arm`."""


def add_ros2_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``gripsight ros2`` (on top of a parser's own ``--debug``)."""
    from gripsight.cli.common import add_config_options

    parser.add_argument(
        "--rgb-topic",
        metavar="TOPIC",
        default="/camera/color/image_raw",
        help="colour sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8, mono8; default %(default)s)",
    )
    parser.add_argument(
        "--depth-topic",
        metavar="TOPIC",
        default="/camera/aligned_depth_to_color/image_raw",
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
        default="external",
        help="where the camera is mounted (default %(default)s: it sees the gripper)",
    )
    parser.add_argument(
        "--slop-s",
        metavar="S",
        type=float,
        default=0.02,
        help="colour and depth pair when their stamps are this close (default %(default)s)",
    )
    parser.add_argument(
        "--queue-size",
        metavar="N",
        type=int,
        default=10,
        help="messages kept per topic while pairing (default %(default)s)",
    )
    parser.add_argument(
        "--node-name", metavar="NAME", default="gripsight", help="default %(default)s"
    )
    add_config_options(parser)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``gripsight ros2``."""
    from gripsight.cli.common import debug_parent

    parser = argparse.ArgumentParser(
        prog="gripsight ros2",
        description=_DESCRIPTION,
        parents=[debug_parent()],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_ros2_arguments(parser)
    return parser


def import_rclpy() -> Any:
    """rclpy, or a :class:`UsageError` saying where it comes from."""
    try:
        import rclpy
    except ImportError as err:
        raise UsageError(
            f"gripsight ros2 needs rclpy from {ROS_HINT}, with gripsight installed into "
            f"that Python ({err})"
        ) from err
    return rclpy


class StampPairer:
    """Pairs colour and depth messages by stamp (used when message_filters is missing).

    A message pairs with the waiting message of the other topic nearest in stamp, if it
    is within ``slop_s``; the older waiting messages of that topic are then dropped.
    Unpaired messages wait, at most ``queue_size`` per topic.

    Parameters
    ----------
    slop_s : float
        Largest stamp difference of a pair, seconds.
    queue_size : int
        Messages kept waiting per topic.

    Examples
    --------
    >>> pairer = StampPairer(slop_s=0.02, queue_size=4)
    >>> pairer.add_rgb(1.000, "c0"), pairer.add_depth(1.005, "d0")
    ([], [('c0', 'd0')])
    >>> pairer.add_depth(2.0, "d1"), pairer.add_rgb(1.5, "c1")
    ([], [])
    """

    def __init__(self, *, slop_s: float, queue_size: int) -> None:
        if not slop_s > 0:
            raise UsageError(f"--slop-s: expected a positive number, got {slop_s}")
        if queue_size < 1:
            raise UsageError(f"--queue-size: expected >= 1, got {queue_size}")
        self.slop_s = slop_s
        self._rgb: deque[tuple[float, Any]] = deque(maxlen=queue_size)
        self._depth: deque[tuple[float, Any]] = deque(maxlen=queue_size)

    def _match(
        self,
        stamp_s: float,
        item: Any,
        others: deque[tuple[float, Any]],
        own: deque[tuple[float, Any]],
    ) -> Any | None:
        best = min(range(len(others)), key=lambda i: abs(others[i][0] - stamp_s), default=None)
        if best is None or abs(others[best][0] - stamp_s) > self.slop_s:
            own.append((stamp_s, item))
            return None
        match = others[best][1]
        for _ in range(best + 1):
            others.popleft()
        return match

    def add_rgb(self, stamp_s: float, msg: Any) -> list[tuple[Any, Any]]:
        """Add a colour message; the pairs it completes, ``(rgb, depth)``."""
        depth = self._match(stamp_s, msg, self._depth, self._rgb)
        return [] if depth is None else [(msg, depth)]

    def add_depth(self, stamp_s: float, msg: Any) -> list[tuple[Any, Any]]:
        """Add a depth message; the pairs it completes, ``(rgb, depth)``."""
        rgb = self._match(stamp_s, msg, self._rgb, self._depth)
        return [] if rgb is None else [(rgb, msg)]


def _split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """gripsight's arguments, and ``--ros-args ...`` (with everything after it)."""
    items = list(argv)
    if "--ros-args" in items:
        at = items.index("--ros-args")
        return items[:at], items[at:]
    return items, []


def run(args: argparse.Namespace, ros_args: Sequence[str] = ()) -> int:
    """Start the node and spin until shutdown; the exit status."""
    rclpy = import_rclpy()
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image
    from std_msgs.msg import Bool, String

    from gripsight.cli.common import load_args_config
    from gripsight.cli.grasp import resolve_gripper_colour
    from gripsight.fusion import Watcher
    from gripsight.ros2.messages import (
        frame_from_ros2_images,
        held_message,
        slip_message,
        stamp_s_of,
        string_message,
    )

    pairer = StampPairer(slop_s=args.slop_s, queue_size=args.queue_size)  # checks both
    config, colour_from = resolve_gripper_colour(load_args_config(args), args.calibration, None)
    watcher = Watcher(config, camera=args.camera)

    rclpy.init(args=["gripsight", *ros_args])
    node = rclpy.create_node(args.node_name)
    logger = node.get_logger()
    events = node.create_publisher(String, "~/events", 10)
    slip = node.create_publisher(Bool, "~/slip", 10)
    held = node.create_publisher(Bool, "~/held", 10)
    reported: set[str] = set()
    index = 0

    def on_pair(rgb: Any, depth: Any) -> None:
        nonlocal index
        try:
            frame = frame_from_ros2_images(
                rgb, depth, index=index, rgb_topic=args.rgb_topic, depth_topic=args.depth_topic
            )
        except SourceError as err:
            if str(err) not in reported:  # say each problem once, not at frame rate
                reported.add(str(err))
                logger.error(f"skipping frames: {err}")
            return
        event = watcher.update(frame)
        index += 1
        events.publish(String(data=string_message(event).data))
        slip.publish(Bool(data=slip_message(event).data))
        held_msg = held_message(event)
        if held_msg is not None:
            held.publish(Bool(data=held_msg.data))

    keep: list[Any] = []  # subscriptions and synchronizer live as long as the node
    try:
        import message_filters
    except ImportError:

        def subscribe(topic: str, add: Callable[[float, Any], list[tuple[Any, Any]]]) -> Any:
            def callback(msg: Any) -> None:
                for pair in add(stamp_s_of(msg), msg):
                    on_pair(*pair)

            return node.create_subscription(Image, topic, callback, qos_profile_sensor_data)

        keep += [
            subscribe(args.rgb_topic, pairer.add_rgb),
            subscribe(args.depth_topic, pairer.add_depth),
        ]
        pairing = f"own stamp pairing, slop {args.slop_s} s"
    else:
        subscribers = [
            message_filters.Subscriber(node, Image, topic, qos_profile=qos_profile_sensor_data)
            for topic in (args.rgb_topic, args.depth_topic)
        ]
        sync = message_filters.ApproximateTimeSynchronizer(
            subscribers, args.queue_size, args.slop_s
        )
        sync.registerCallback(on_pair)
        keep += [*subscribers, sync]
        pairing = f"message_filters ApproximateTimeSynchronizer, slop {args.slop_s} s"
    logger.info(
        f"watching {args.rgb_topic} + {args.depth_topic} ({pairing}); gripper colour from "
        f"{colour_from}; publishing ~/events, ~/slip, ~/held"
    )
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):  # Ctrl-C, or ros2 shutdown
        pass
    finally:
        keep.clear()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``gripsight ros2``; returns the exit status.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after ``gripsight ros2`` (default ``sys.argv[1:]``); everything
        from ``--ros-args`` on goes to rclpy.
    """
    from gripsight.cli.common import run_handler

    ours, ros_args = _split_ros_args(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(ours)
    args.handler = lambda parsed: run(parsed, ros_args)
    return run_handler(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
