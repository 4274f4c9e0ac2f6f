"""The gripsight ros2 node without ROS 2: its clear error, its options, its pairing."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from gripsight.cli.main import build_parser, main
from gripsight.cli.ros2 import split_ros_args
from gripsight.errors import InputError, UsageError
from gripsight.ros2 import node

no_rclpy = pytest.mark.skipif(
    importlib.util.find_spec("rclpy") is not None, reason="rclpy is installed here"
)


@no_rclpy
def test_missing_rclpy_says_what_to_source(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(UsageError, match=r"source /opt/ros/<distro>/setup\.bash"):
        node.import_rclpy()
    status = main(["ros2", "--rgb-topic", "/rgb", "--depth-topic", "/depth"])
    assert status == 2
    err = capsys.readouterr().err
    assert err.startswith("gripsight: error: gripsight ros2 needs rclpy from a ROS 2 installation")
    assert len(err.strip().splitlines()) == 1


def test_parser_accepts_the_documented_options(tmp_path: Path) -> None:
    args = build_parser().parse_args(
        [
            "ros2",
            "--rgb-topic",
            "/arm/camera/color/image_raw",
            "--depth-topic",
            "/arm/camera/aligned_depth_to_color/image_raw",
            "--config",
            str(tmp_path / "gripsight.toml"),
            "--calibration",
            str(tmp_path / "gripper.toml"),
            "--set",
            "slip.threshold_px=1.5",
            "--camera",
            "eye-in-hand",
            "--slop-s",
            "0.03",
            "--queue-size",
            "20",
            "--node-name",
            "left_watch",
            "--paper",
            "--debug",
        ]
    )
    assert args.rgb_topic == "/arm/camera/color/image_raw"
    assert args.depth_topic == "/arm/camera/aligned_depth_to_color/image_raw"
    assert args.config == tmp_path / "gripsight.toml"
    assert args.calibration == tmp_path / "gripper.toml"
    assert args.overrides == ["slip.threshold_px=1.5"]
    assert (args.camera, args.slop_s, args.queue_size) == ("eye-in-hand", 0.03, 20)
    assert (args.node_name, args.preset, args.debug) == ("left_watch", "paper", True)
    defaults = build_parser().parse_args(["ros2"])
    assert defaults.rgb_topic == "/camera/color/image_raw"
    assert defaults.depth_topic == "/camera/aligned_depth_to_color/image_raw"
    assert (defaults.slop_s, defaults.camera, defaults.preset) == (0.02, "external", "gripsight")
    options = node.NodeOptions()  # the options' defaults are the node's
    assert (defaults.rgb_topic, defaults.depth_topic) == (options.rgb_topic, options.depth_topic)
    assert (defaults.queue_size, defaults.node_name) == (options.queue_size, options.node_name)


def test_ros_args_go_to_rclpy() -> None:
    ours, ros = split_ros_args(["ros2", "--rgb-topic", "/a", "--ros-args", "-r", "__ns:=/left"])
    assert ours == ["ros2", "--rgb-topic", "/a"]
    assert ros == ["--ros-args", "-r", "__ns:=/left"]


def test_stamp_pairer_pairs_nearest_within_slop() -> None:
    pairer = node.StampPairer(slop_s=0.02, queue_size=3)
    assert pairer.add_rgb(1.000, "c0") == []
    assert pairer.add_rgb(1.033, "c1") == []
    assert pairer.add_depth(1.038, "d1") == [("c1", "d1")]  # c0 is older: dropped
    assert pairer.add_depth(1.000, "d0") == []  # nothing left to pair with
    assert pairer.add_depth(1.140, "d3") == []
    assert pairer.add_rgb(1.100, "c3") == []  # 40 ms from d3: too far
    assert pairer.add_rgb(1.133, "c4") == [("c4", "d3")]
    with pytest.raises(InputError, match="slop_s"):
        node.StampPairer(slop_s=0.0, queue_size=3)


def test_bad_pairing_options_are_usage_mistakes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ros2", "--slop-s", "0"]) == 2
    assert "--slop-s: expected a positive number" in capsys.readouterr().err
    assert main(["ros2", "--queue-size", "0"]) == 2
    assert "--queue-size: expected >= 1" in capsys.readouterr().err


def test_the_node_needs_nothing_from_the_command_line() -> None:
    import ast

    tree = ast.parse(Path(node.__file__).read_text(encoding="utf-8"))
    imported = [
        n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module
    ] + [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    assert imported and not [m for m in imported if m.startswith("gripsight.cli")]
