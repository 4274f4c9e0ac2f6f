"""gripsight events as ``std_msgs`` messages, and ROS images as frames (no rclpy needed).

Each event becomes a plain frozen record shaped like its ``std_msgs`` message
(:class:`StringMessage`, :class:`BoolMessage`: one ``data`` field). The node copies them
into rclpy messages; :func:`to_rosbags_message` builds the same message as a rosbags
typestore object, so it can be serialised with ``typestore.serialize_cdr`` (tests) or
written to a bag.

Topics of ``gripsight ros2``:

- ``~/events``: ``std_msgs/msg/String``, the JSON of ``event.to_dict()``
  (:func:`event_to_string_data`);
- ``~/slip``: ``std_msgs/msg/Bool``, the event's ``slip``;
- ``~/held``: ``std_msgs/msg/Bool``, the event's ``held`` (nothing when it is unknown).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, ClassVar, cast

from gripsight.errors import InputError, SourceError
from gripsight.events import GraspEvent, SlipEvent, TactileEvent, WatchEvent
from gripsight.frames import ColourImage, DepthImage, Frame
from gripsight.sources.rosbag import ImageMessage, image_from_message

__all__ = [
    "Event",
    "StringMessage",
    "BoolMessage",
    "event_to_string_data",
    "string_message",
    "slip_message",
    "held_message",
    "to_rosbags_message",
    "image_from_ros2_image",
    "stamp_s_of",
    "frame_from_ros2_images",
]

#: The events gripsight's detectors emit.
Event = SlipEvent | GraspEvent | WatchEvent | TactileEvent


@dataclass(frozen=True)
class StringMessage:
    """A ``std_msgs/msg/String``."""

    MSGTYPE: ClassVar[str] = "std_msgs/msg/String"
    data: str


@dataclass(frozen=True)
class BoolMessage:
    """A ``std_msgs/msg/Bool``."""

    MSGTYPE: ClassVar[str] = "std_msgs/msg/Bool"
    data: bool


def _json_ready(value: Any) -> Any:
    """NaN and infinities become null: the JSON stays standard."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def event_to_string_data(event: Event) -> str:
    """The event as one line of JSON: ``event.to_dict()`` in its field order.

    Parameters
    ----------
    event : SlipEvent, GraspEvent, WatchEvent or TactileEvent

    Returns
    -------
    str
        Standard JSON (non-finite numbers as ``null``).

    Examples
    --------
    >>> event_to_string_data(SlipEvent.invalid(0, 0.0, "first frame"))
    '{"frame": 0, "stamp_s": 0.0, "slip": false, "magnitude_px": null, "direction_deg": null, \
"layer": null, "valid": false, "reason": "first frame"}'
    """
    fields = {key: _json_ready(value) for key, value in event.to_dict().items()}
    return json.dumps(fields, allow_nan=False)


def string_message(event: Event) -> StringMessage:
    """``std_msgs/String`` carrying :func:`event_to_string_data`."""
    return StringMessage(event_to_string_data(event))


def slip_message(event: SlipEvent | WatchEvent) -> BoolMessage:
    """``std_msgs/Bool``: is the object slipping on this frame."""
    if not isinstance(event, SlipEvent | WatchEvent):
        raise InputError(f"event: expected a SlipEvent or WatchEvent, got {type(event).__name__}")
    return BoolMessage(bool(event.slip))


def held_message(event: GraspEvent | WatchEvent) -> BoolMessage | None:
    """``std_msgs/Bool``: is the object held; None when the frame could not be judged.

    A ``std_msgs/Bool`` cannot say "unknown"; the node publishes nothing then (the
    ``state`` on ``~/events`` says ``unknown`` and why).
    """
    if isinstance(event, WatchEvent):
        return None if event.held is None else BoolMessage(bool(event.held))
    if isinstance(event, GraspEvent):
        return BoolMessage(bool(event.held)) if event.valid else None
    raise InputError(f"event: expected a GraspEvent or WatchEvent, got {type(event).__name__}")


def to_rosbags_message(message: StringMessage | BoolMessage, typestore: Any) -> object:
    """The message as an object of a rosbags typestore.

    Parameters
    ----------
    message : StringMessage or BoolMessage
    typestore : rosbags.typesys.store.Typestore
        For example ``get_typestore(Stores.ROS2_HUMBLE)``.

    Returns
    -------
    object
        A ``std_msgs/msg/String`` or ``std_msgs/msg/Bool`` of that typestore, ready for
        ``typestore.serialize_cdr(msg, message.MSGTYPE)``.
    """
    cls = typestore.types[message.MSGTYPE]
    result: object = cls(data=message.data)
    return result


def image_from_ros2_image(
    msg: ImageMessage, *, topic: str | None = None
) -> ColourImage | DepthImage:
    """Decode a ``sensor_msgs/Image`` from rclpy or rosbags (see
    :func:`gripsight.sources.rosbag.image_from_message`: same encodings and errors)."""
    return image_from_message(msg, topic=topic)


def stamp_s_of(msg: Any) -> float:
    """The message's header stamp in seconds."""
    stamp = msg.header.stamp
    return float(stamp.sec) + float(getattr(stamp, "nanosec", 0)) * 1e-9


def frame_from_ros2_images(
    rgb: ImageMessage,
    depth: ImageMessage | None,
    *,
    index: int,
    rgb_topic: str | None = None,
    depth_topic: str | None = None,
) -> Frame:
    """A frame from a colour image and the depth image paired with it.

    Parameters
    ----------
    rgb : sensor_msgs/Image
        Colour (:data:`~gripsight.sources.rosbag.COLOUR_ENCODINGS`).
    depth : sensor_msgs/Image or None
        ``16UC1`` millimetres or ``32FC1`` metres, the size of ``rgb``.
    index : int
        Frame number.
    rgb_topic, depth_topic : str, optional
        Named in error messages.

    Returns
    -------
    Frame
        ``stamp_s`` is the colour header stamp in seconds (ROS time).

    Raises
    ------
    SourceError
        An unsupported encoding, colour on the depth topic or depth on the colour one, or
        depth of another size than colour.
    """
    colour = image_from_message(rgb, topic=rgb_topic)
    if colour.ndim != 3:
        raise SourceError(f"topic {rgb_topic}: encoding {rgb.encoding!r} is depth, not colour")
    depth_m: DepthImage | None = None
    if depth is not None:
        decoded = image_from_message(depth, topic=depth_topic)
        if decoded.ndim != 2:
            raise SourceError(
                f"topic {depth_topic}: encoding {depth.encoding!r} is colour, not depth"
            )
        if decoded.shape != colour.shape[:2]:
            raise SourceError(
                f"topic {depth_topic}: expected {colour.shape[1]}x{colour.shape[0]} like the "
                f"colour image, got {decoded.shape[1]}x{decoded.shape[0]} (use an aligned "
                "depth topic)"
            )
        depth_m = cast(DepthImage, decoded)
    return Frame(
        colour=cast(ColourImage, colour), depth=depth_m, stamp_s=stamp_s_of(rgb), index=index
    )
