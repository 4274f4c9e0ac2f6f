"""Events as std_msgs and ROS images as frames, through rosbags' CDR serialisation."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

from tests.optional import require

require("rosbags")

from rosbags.typesys import Stores, get_typestore  # noqa: E402

from gripsight.errors import InputError, SourceError  # noqa: E402
from gripsight.events import GraspEvent, SlipEvent, WatchEvent  # noqa: E402
from gripsight.ros2.messages import (  # noqa: E402
    BoolMessage,
    StringMessage,
    event_to_string_data,
    frame_from_ros2_images,
    held_message,
    image_from_ros2_image,
    slip_message,
    string_message,
    to_rosbags_message,
)

STORE = get_typestore(Stores.ROS2_HUMBLE)

WATCH = WatchEvent(
    frame=12,
    stamp_s=0.4,
    state="slipping",
    held=True,
    slip=True,
    direction_deg=91.5,
    magnitude_px=2.25,
    contact_points=37,
    reason=None,
)
SLIP = SlipEvent(
    frame=3, stamp_s=0.1, slip=False, magnitude_px=0.5, direction_deg=12.0, layer=2, valid=True
)


def cdr_round_trip(msg: object, msgtype: str) -> Any:
    return STORE.deserialize_cdr(STORE.serialize_cdr(msg, msgtype), msgtype)


@pytest.mark.parametrize("event", [WATCH, SLIP], ids=["watch", "slip"])
def test_event_json_round_trips_through_std_msgs_string(event: WatchEvent | SlipEvent) -> None:
    message = string_message(event)
    assert message == StringMessage(event_to_string_data(event))
    back = cdr_round_trip(to_rosbags_message(message, STORE), StringMessage.MSGTYPE)
    fields = json.loads(back.data)
    assert fields == event.to_dict()
    assert list(fields) == list(type(event).FIELDS)
    assert type(event)(**fields) == event


def test_slip_and_held_as_std_msgs_bool() -> None:
    slip = cdr_round_trip(to_rosbags_message(slip_message(WATCH), STORE), BoolMessage.MSGTYPE)
    assert slip.data is True
    assert slip_message(SLIP) == BoolMessage(False)
    held = held_message(WATCH)
    assert held == BoolMessage(True)
    assert cdr_round_trip(to_rosbags_message(held, STORE), BoolMessage.MSGTYPE).data is True
    unknown = WatchEvent(
        frame=0,
        stamp_s=0.0,
        state="unknown",
        held=None,
        slip=False,
        direction_deg=None,
        magnitude_px=None,
        contact_points=0,
        reason="no depth",
    )
    assert held_message(unknown) is None
    assert (
        held_message(
            GraspEvent(
                frame=0,
                stamp_s=0.0,
                held=False,
                contact_points=0,
                gripper_pixels=0,
                valid=False,
                reason="no depth",
            )
        )
        is None
    )
    assert held_message(
        GraspEvent(
            frame=0, stamp_s=0.0, held=True, contact_points=40, gripper_pixels=900, valid=True
        )
    ) == BoolMessage(True)
    with pytest.raises(InputError, match="expected a GraspEvent or WatchEvent"):
        held_message(SLIP)  # type: ignore[arg-type]


def test_non_finite_numbers_become_null() -> None:
    event = SlipEvent(
        frame=0,
        stamp_s=0.0,
        slip=False,
        magnitude_px=math.nan,
        direction_deg=math.inf,
        layer=None,
        valid=True,
    )
    fields = json.loads(event_to_string_data(event))
    assert fields["magnitude_px"] is None and fields["direction_deg"] is None


def ros2_image(stamp_s: float, pixels: np.ndarray, encoding: str, pad_bytes: int = 0) -> Any:
    height, width = pixels.shape[:2]
    rows = np.ascontiguousarray(pixels).reshape(height, -1).view(np.uint8)
    rows = np.concatenate([rows, np.zeros((height, pad_bytes), np.uint8)], axis=1)
    time = STORE.types["builtin_interfaces/msg/Time"]
    header = STORE.types["std_msgs/msg/Header"](
        stamp=time(sec=int(stamp_s), nanosec=round((stamp_s % 1) * 1e9)), frame_id="camera"
    )
    return STORE.types["sensor_msgs/msg/Image"](
        header=header,
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=0,
        step=rows.shape[1],
        data=rows.reshape(-1).copy(),
    )


def test_sensor_msgs_image_round_trips_through_cdr_and_decoding() -> None:
    rng = np.random.default_rng(5)
    rgb = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    depth_mm = rng.integers(1, 3000, (4, 5), dtype=np.uint16)
    depth_mm[2, 2] = 0
    rgb_msg = cdr_round_trip(ros2_image(12.25, rgb[:, :, ::-1], "bgr8", 3), "sensor_msgs/msg/Image")
    depth_msg = cdr_round_trip(ros2_image(12.25, depth_mm, "16UC1"), "sensor_msgs/msg/Image")
    np.testing.assert_array_equal(image_from_ros2_image(rgb_msg), rgb)
    frame = frame_from_ros2_images(rgb_msg, depth_msg, index=7)
    np.testing.assert_array_equal(frame.colour, rgb)
    assert frame.depth is not None
    expected = depth_mm.astype(np.float64) / 1000.0
    expected[2, 2] = np.nan
    np.testing.assert_allclose(frame.depth, expected, rtol=1e-6)
    assert frame.stamp_s == pytest.approx(12.25)
    assert frame.index == 7
    # An rclpy message carries its pixels as array.array('B'); bytes work the same way.
    as_bytes = ros2_image(0.0, rgb, "rgb8")
    as_bytes.data = bytes(as_bytes.data)
    np.testing.assert_array_equal(image_from_ros2_image(as_bytes), rgb)


def test_frame_from_images_refuses_swapped_or_unaligned_topics() -> None:
    rgb = ros2_image(0.0, np.zeros((4, 5, 3), np.uint8), "rgb8")
    depth = ros2_image(0.0, np.ones((4, 5), np.uint16), "16UC1")
    small = ros2_image(0.0, np.ones((2, 2), np.uint16), "16UC1")
    with pytest.raises(SourceError, match="topic /depth: encoding 'rgb8' is colour"):
        frame_from_ros2_images(rgb, rgb, index=0, depth_topic="/depth")
    with pytest.raises(SourceError, match="is depth, not colour"):
        frame_from_ros2_images(depth, None, index=0)
    with pytest.raises(SourceError, match="expected 5x4 like the colour image, got 2x2"):
        frame_from_ros2_images(rgb, small, index=0)
