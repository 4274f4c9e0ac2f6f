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

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from gripsight.errors import InputError, SourceError, UsageError
from gripsight.frames import CameraPlacement

if TYPE_CHECKING:
    from gripsight.config import Config
    from gripsight.events import WatchEvent

__all__ = [
    "ROS_HINT",
    "NodeOptions",
    "StampPairer",
    "import_rclpy",
    "run_node",
]

#: Where rclpy comes from.
ROS_HINT = "a ROS 2 installation (source /opt/ros/<distro>/setup.bash)"

@dataclass(frozen=True, kw_only=True)
class NodeOptions:
    """What the node subscribes to, how it pairs the topics, and its name.

    Parameters
    ----------
    rgb_topic : str
        Colour ``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8, mono8).
    depth_topic : str
        Depth ``sensor_msgs/Image`` aligned to colour (16UC1 mm or 32FC1 m).
    camera : {"external", "eye-in-hand"}
        Where the camera is mounted.
    slop_s : float
        Colour and depth pair when their stamps are this close, seconds.
    queue_size : int
        Messages kept per topic while pairing.
    node_name : str
        The node's name, and so its topics' namespace.
    """

    rgb_topic: str = "/camera/color/image_raw"
    depth_topic: str = "/camera/aligned_depth_to_color/image_raw"
    camera: CameraPlacement = "external"
    slop_s: float = 0.02
    queue_size: int = 10
    node_name: str = "gripsight"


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
            raise InputError(f"slop_s: expected a positive number of seconds, got {slop_s}")
        if queue_size < 1:
            raise InputError(f"queue_size: expected >= 1, got {queue_size}")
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


class _Publishers:
    """The event sink of the node: each record to ``~/events``, ``~/slip`` and ``~/held``."""

    def __init__(self, events: Any, slip: Any, held: Any) -> None:
        from std_msgs.msg import Bool, String

        self._bool, self._string = Bool, String
        self._events, self._slip, self._held = events, slip, held

    def write(self, event: WatchEvent) -> None:
        from gripsight.ros2.messages import held_message, slip_message, string_message

        self._events.publish(self._string(data=string_message(event).data))
        self._slip.publish(self._bool(data=slip_message(event).data))
        held = held_message(event)
        if held is not None:
            self._held.publish(self._bool(data=held.data))

    def close(self) -> None:
        """Nothing to flush: the node destroys its publishers."""


def run_node(
    config: Config,
    options: NodeOptions = NodeOptions(),
    *,
    ros_args: Sequence[str] = (),
    colour_from: str = "configuration",
) -> int:
    """Start the node and spin until shutdown; the exit status.

    Each colour and depth pair becomes a frame that the grasp watcher
    (:class:`~gripsight.fusion.Watcher`) judges through the pipeline's push side
    (:class:`gripsight.pipeline.Pipe`), whose event sink publishes the record.

    Parameters
    ----------
    config : Config
        ``grasp`` (with the gripper colour resolved) and ``slip`` parameters.
    options : NodeOptions
    ros_args : sequence of str
        ``--ros-args ...`` for rclpy.
    colour_from : str
        Where the gripper colour came from, for the start-up log line.

    Raises
    ------
    UsageError
        rclpy cannot be imported.
    """
    rclpy = import_rclpy()
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image
    from std_msgs.msg import Bool, String

    from gripsight.fusion import Watcher
    from gripsight.pipeline import Pipe
    from gripsight.ros2.messages import frame_from_ros2_images, stamp_s_of

    pairer = StampPairer(slop_s=options.slop_s, queue_size=options.queue_size)
    rclpy.init(args=["gripsight", *ros_args])
    node = rclpy.create_node(options.node_name)
    logger = node.get_logger()
    publishers = _Publishers(
        node.create_publisher(String, "~/events", 10),
        node.create_publisher(Bool, "~/slip", 10),
        node.create_publisher(Bool, "~/held", 10),
    )
    pipe = Pipe(Watcher(config, camera=options.camera), event_sinks=[publishers])
    reported: set[str] = set()

    def on_pair(rgb: Any, depth: Any) -> None:
        try:
            frame = frame_from_ros2_images(
                rgb,
                depth,
                index=pipe.frames,
                rgb_topic=options.rgb_topic,
                depth_topic=options.depth_topic,
            )
        except SourceError as err:
            if str(err) not in reported:  # say each problem once, not at frame rate
                reported.add(str(err))
                logger.error(f"skipping frames: {err}")
            return
        pipe.push(frame)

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
            subscribe(options.rgb_topic, pairer.add_rgb),
            subscribe(options.depth_topic, pairer.add_depth),
        ]
        pairing = f"own stamp pairing, slop {options.slop_s} s"
    else:
        subscribers = [
            message_filters.Subscriber(node, Image, topic, qos_profile=qos_profile_sensor_data)
            for topic in (options.rgb_topic, options.depth_topic)
        ]
        sync = message_filters.ApproximateTimeSynchronizer(
            subscribers, options.queue_size, options.slop_s
        )
        sync.registerCallback(on_pair)
        keep += [*subscribers, sync]
        pairing = f"message_filters ApproximateTimeSynchronizer, slop {options.slop_s} s"
    logger.info(
        f"watching {options.rgb_topic} + {options.depth_topic} ({pairing}); gripper colour "
        f"from {colour_from}; publishing ~/events, ~/slip, ~/held"
    )
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):  # Ctrl-C, or ros2 shutdown
        pass
    finally:
        pipe.close()
        keep.clear()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
