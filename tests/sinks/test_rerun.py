"""RerunSink: runs recorded to ``.rrd`` files and read back with Rerun's own reader.

The tests that write recordings need the Rerun SDK (``pip install 'gripsight[rerun]'``)
and are skipped without it; the argument and missing-SDK errors are checked either way.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gripsight.cli.main import main
from gripsight.config import GraspParams, SlipParams
from gripsight.errors import InputError
from gripsight.events import SlipEvent, TactileEvent
from gripsight.frames import Frame
from gripsight.grasp.monitor import GraspMonitor, at_frame_size
from gripsight.runner import run_slip
from gripsight.sinks.rerun import _GRASP_CLASSES, RerunSink, RerunUnavailable
from gripsight.sinks.sequence import SequenceWriter, write_calibration_images
from gripsight.synthetic.grasp import SyntheticGraspSource, demo_scene
from gripsight.synthetic.head import (
    HeadScene,
    SyntheticHeadSource,
    render_calibration_images,
    render_head_view,
)
from gripsight.synthetic.tactile import SyntheticTactileSource, TactileScene
from tests.optional import require

FRAMES = 12
#: The built-in sample, made small: grasped at 2, lifted at 4, slipping from 6 to 11.
SCENE = dataclasses.replace(
    demo_scene(),
    width=320,
    height=240,
    frames=FRAMES,
    grasp_close_frame=2,
    lift_start_frame=4,
    slip_onset_frame=6,
    slip_frames=5,
)
#: The slip event's fields logged as series (``frame`` and ``stamp_s`` are the timelines).
SERIES = ("slip", "magnitude_px", "direction_deg", "layer", "valid")


@pytest.fixture
def rerun_sdk() -> Any:
    """The Rerun SDK, with the ``.rrd`` reader the tests read recordings back with."""
    rerun = require("rerun")
    pytest.importorskip("rerun.chunk", reason="this Rerun SDK has no .rrd reader")
    return rerun


class Recording:
    """The rows of an ``.rrd`` file, by entity path, as Rerun's chunk reader gives them."""

    def __init__(self, path: Path) -> None:
        from rerun.chunk import RrdReader

        reader = RrdReader(path)
        self.stores = reader.recordings()
        self.rows: dict[str, list[dict[str, Any]]] = defaultdict(list)
        self.static: dict[str, list[str]] = defaultdict(list)
        for chunk in reader.stream():
            batch = chunk.to_record_batch()
            data = [n for n in batch.schema.names if ":" in n]
            if chunk.is_static:
                self.static[chunk.entity_path] += data
                continue
            frames = batch.column("frame").to_pylist()
            times = batch.column("time").cast("int64").to_pylist()
            columns = {n: batch.column(n).to_pylist() for n in data}
            for i, frame in enumerate(frames):
                row = {"frame": frame, "time_ns": times[i]}
                row.update({n: v[i] for n, v in columns.items() if v[i] is not None})
                self.rows[chunk.entity_path].append(row)
        for rows in self.rows.values():
            rows.sort(key=lambda r: r["frame"])

    def frames(self, entity: str) -> list[int]:
        return [r["frame"] for r in self.rows[entity]]

    def values(self, entity: str, component: str) -> list[tuple[int, Any]]:
        """``(frame, value)`` of a one-instance component, where it was logged."""
        return [(r["frame"], r[component][0]) for r in self.rows[entity] if component in r]


def slip_run(tmp_path: Path, **sink: Any) -> tuple[Recording, list[dict[str, Any]]]:
    """Run the slip detector on the small sample into a recording and a JSONL file."""
    rrd, jsonl = tmp_path / "slip.rrd", tmp_path / "slip.jsonl"
    # S0's layers: every frame after the first is judged (the default waits for the
    # grasp to settle), and the ellipse and flow are logged.
    params = SlipParams(method="layers")
    run_slip(
        SyntheticGraspSource(SCENE), params, rerun=RerunSink(rrd, **sink), events_path=jsonl
    )
    events = [json.loads(line) for line in jsonl.read_text().splitlines()]
    return Recording(rrd), events


def test_a_slip_run_reads_back_as_logged(rerun_sdk: Any, tmp_path: Path) -> None:
    recording, events = slip_run(tmp_path, lossless=True)
    assert len(events) == FRAMES
    assert (tmp_path / "slip.rrd").read_bytes()[:3] == b"RRF"  # Rerun's file header
    [store] = recording.stores
    assert store.application_id == "gripsight"
    slipping = [e["frame"] for e in events if e["slip"]]
    judged = [e["frame"] for e in events if e["valid"]]
    assert slipping and judged == list(range(1, FRAMES))  # the sample slips; frame 0 is first
    expected = {
        "/camera/colour",
        "/camera/depth",
        "/camera/slip/object",
        "/camera/slip/ellipse",
        "/camera/slip/flow",
        "/camera/slip/direction",
        "/slip/flow_colour",
        "/slip/reason",
        *(f"/slip/{name}" for name in SERIES),
    }
    assert set(recording.rows) == expected
    # One colour and one depth image per frame, at the frame's index and stamp.
    source = SyntheticGraspSource(SCENE)
    frames: list[Frame] = list(source)
    for entity in ("/camera/colour", "/camera/depth"):
        assert recording.frames(entity) == list(range(FRAMES))
    stamps_ns = [r["time_ns"] for r in recording.rows["/camera/colour"]]
    assert stamps_ns == [round(f.stamp_s * 1e9) for f in frames]
    # The pixels are those of the frames (depth in metres, no reading = 0).
    colour = recording.rows["/camera/colour"][5]["Image:buffer"][0]
    np.testing.assert_array_equal(np.asarray(colour, np.uint8), frames[5].colour.ravel())
    depth = recording.rows["/camera/depth"][5]["DepthImage:buffer"][0]
    depth_m = np.frombuffer(bytes(depth), dtype=np.float32)
    assert frames[5].depth is not None
    np.testing.assert_array_equal(depth_m, np.nan_to_num(frames[5].depth, nan=0.0).ravel())
    assert recording.values("/camera/depth", "DepthImage:meter")[0] == (0, 1.0)
    # Every numeric field is a series with one row per frame where it was not None;
    # booleans as 0 and 1.
    for name in SERIES:
        logged = recording.values(f"/slip/{name}", "Scalars:scalars")
        assert logged == [(e["frame"], float(e[name])) for e in events if e[name] is not None]
    assert recording.values("/slip/reason", "TextLog:text") == [(0, "first frame")]
    # The slip arrow on the slipping frames only, the flow from the second frame on; the
    # object (found on every frame) has a named class.
    assert recording.frames("/camera/slip/direction") == slipping
    assert recording.frames("/slip/flow_colour") == judged
    assert recording.static["/camera/slip/object"] == ["AnnotationContext:context"]
    objects = recording.values("/camera/slip/object", "SegmentationImage:buffer")
    assert [frame for frame, _ in objects] == list(range(FRAMES))
    assert all(len(mask) == SCENE.width * SCENE.height for _, mask in objects)


def test_by_default_colour_is_jpeg_and_depth_millimetres(rerun_sdk: Any, tmp_path: Path) -> None:
    import cv2

    plain = tmp_path / "plain"
    plain.mkdir()
    slip_run(plain, lossless=True)
    recording, _ = slip_run(tmp_path)
    frames: list[Frame] = list(SyntheticGraspSource(SCENE))
    assert recording.frames("/camera/colour") == list(range(FRAMES))
    blob = recording.rows["/camera/colour"][5]["EncodedImage:blob"][0]
    colour = cv2.imdecode(np.asarray(blob, np.uint8), cv2.IMREAD_COLOR_RGB)
    assert colour.shape == frames[5].colour.shape
    error = np.abs(colour.astype(np.int16) - frames[5].colour.astype(np.int16))
    assert 0 < error.mean() < 6.0  # lossy, but close (on a fine noise texture)
    depth = recording.rows["/camera/depth"][5]["DepthImage:buffer"][0]
    depth_mm = np.frombuffer(bytes(depth), dtype=np.uint16)
    assert recording.values("/camera/depth", "DepthImage:meter")[0] == (0, 1000.0)
    assert frames[5].depth is not None
    expected_m = np.nan_to_num(frames[5].depth, nan=0.0).ravel()
    np.testing.assert_allclose(depth_mm / 1000.0, expected_m, atol=0.0005 + 1e-7)
    assert (tmp_path / "slip.rrd").stat().st_size < (plain / "slip.rrd").stat().st_size / 3


def test_the_camera_is_a_pinhole_over_its_images(rerun_sdk: Any, tmp_path: Path) -> None:
    recording, _ = slip_run(tmp_path)
    source = SyntheticGraspSource(SCENE)
    intrinsics = source.info.intrinsics
    assert intrinsics is not None
    from rerun.chunk import RrdReader

    pinholes = [
        chunk.to_record_batch()
        for chunk in RrdReader(tmp_path / "slip.rrd").stream()
        if chunk.entity_path == "/camera" and chunk.is_static
    ]
    [batch] = pinholes
    matrix = np.asarray(batch.column("Pinhole:image_from_camera").to_pylist()[0][0])
    # Rerun stores the 3x3 matrix column by column.
    k = matrix.reshape(3, 3).T
    np.testing.assert_allclose(
        k, [[intrinsics.fx, 0, intrinsics.cx], [0, intrinsics.fy, intrinsics.cy], [0, 0, 1]]
    )
    resolution = batch.column("Pinhole:resolution").to_pylist()[0][0]
    assert tuple(resolution) == (intrinsics.width, intrinsics.height)
    # The images are under it: the viewer shows them in 3-D, depth as points.
    assert {"/camera/colour", "/camera/depth"} <= set(recording.rows)


def test_two_sinks_write_two_recordings(rerun_sdk: Any, tmp_path: Path) -> None:
    copy = RerunSink(tmp_path / "copy.rrd", application_id="copy")
    seen: list[SlipEvent] = []

    def on_event(event: SlipEvent) -> None:
        seen.append(event)
        copy.log_event(event, kind="copy")

    source = SyntheticGraspSource(SCENE)
    run_slip(source, rerun=RerunSink(tmp_path / "run.rrd"), on_event=on_event)
    copy.close()
    copy.close()  # closing twice is harmless
    run, copied = Recording(tmp_path / "run.rrd"), Recording(tmp_path / "copy.rrd")
    assert run.stores[0].recording_id != copied.stores[0].recording_id
    assert not any(path.startswith("/copy") for path in run.rows)
    assert {path.split("/")[1] for path in copied.rows} == {"copy"}
    assert copied.frames("/copy/slip") == [e.frame for e in seen] == list(range(FRAMES))


def test_spawn_streams_to_a_viewer_already_listening(rerun_sdk: Any) -> None:
    # A real Rerun gRPC server in this process stands in for the viewer's own.
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    server = rerun_sdk.RecordingStream("server")
    server.serve_grpc(grpc_port=port)
    sink = RerunSink(spawn=True, port=port)
    sink.log_event(SlipEvent.invalid(0, 0.0, "first frame"))
    sink.close()
    server.disconnect()
    assert repr(sink) == "RerunSink(viewer)"


def test_spawn_without_a_display_is_one_line(
    rerun_sdk: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sequence = tmp_path / "seq"
    with SequenceWriter(sequence, fps=30.0) as writer:
        for frame in SyntheticGraspSource(SCENE):
            writer.write(frame)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run(
        [sys.executable, "-m", "gripsight", "slip", str(sequence), "--rerun-spawn"],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert result.returncode == 1
    assert result.stderr == (
        "gripsight: error: --rerun-spawn: no Rerun viewer could be started: no display "
        "(DISPLAY and WAYLAND_DISPLAY are not set); write a recording instead: "
        "--rerun OUT.rrd\n"
    )


def test_log_analysis_refuses_what_it_does_not_know(rerun_sdk: Any, tmp_path: Path) -> None:
    with (
        RerunSink(tmp_path / "x.rrd") as sink,
        pytest.raises(InputError, match="expected a SlipAnalysis.*got str"),
    ):
        sink.log_analysis("slip", "not an analysis")


@pytest.mark.parametrize(
    ("path", "spawn", "message"),
    [
        (None, False, "expected a path to an .rrd file or spawn=True"),
        ("a.rrd", True, "got both"),
        ("a.mp4", False, "a.mp4: expected a file name ending in .rrd"),
    ],
)
def test_bad_arguments(path: str | None, spawn: bool, message: str, tmp_path: Path) -> None:
    target = None if path is None else tmp_path / path
    with pytest.raises(InputError, match=message):
        RerunSink(target, spawn=spawn)


def test_without_the_sdk_the_message_names_the_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun now fails
    with pytest.raises(RerunUnavailable, match=r"pip install 'gripsight\[rerun\]'"):
        RerunSink(tmp_path / "a.rrd")


def write_tactile_sequence(folder: Path, frames: int = 6) -> Path:
    source = SyntheticTactileSource(TactileScene(frames=frames, size_px=(120, 160), pitch_px=16))
    with SequenceWriter(folder, fps=source.info.fps) as writer:
        for frame in source:
            writer.write(frame)
    return folder


def test_cli_refuses_both_options_and_a_missing_sdk(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    sequence = write_tactile_sequence(tmp_path / "seq", frames=2)
    both = ["tactile", str(sequence), "--rerun", str(tmp_path / "a.rrd"), "--rerun-spawn"]
    assert main([*both, "--quiet"]) == 2
    assert capsys.readouterr().err == (
        "gripsight: error: --rerun and --rerun-spawn: give one of them, not both\n"
    )
    monkeypatch.setitem(sys.modules, "rerun", None)
    assert main(both[:-1] + ["--quiet"]) == 2
    assert capsys.readouterr().err == (
        "gripsight: error: --rerun needs the Rerun SDK: pip install 'gripsight[rerun]'\n"
    )
    assert not (tmp_path / "a.rrd").exists()


def test_tactile_command_writes_a_recording(rerun_sdk: Any, tmp_path: Path) -> None:
    sequence = write_tactile_sequence(tmp_path / "seq")
    rrd = tmp_path / "tactile.rrd"
    out = subprocess.run(
        [sys.executable, "-m", "gripsight", "tactile", str(sequence), "--method", "lk",
         "--rerun", str(rrd), "--quiet"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert f"rerun written     {rrd}" in out.stdout
    recording = Recording(rrd)
    assert recording.frames("/camera/colour") == list(range(6))
    assert recording.frames("/camera/tactile/lk/displacement") == list(range(6))
    series = {p for p in recording.rows if p.startswith("/tactile/")}
    lk = [f for f in TactileEvent.FIELDS if f.startswith("lk_")]
    assert series == {f"/tactile/{name}" for name in ("valid", *lk)}
    points = recording.values("/tactile/lk_points", "Scalars:scalars")
    tracked = recording.rows["/camera/tactile/lk/points"]
    assert [(r["frame"], float(len(r["Points2D:positions"]))) for r in tracked] == points


def test_watch_command_writes_a_recording(rerun_sdk: Any, tmp_path: Path) -> None:
    # Held from frame 2, lost at 6: the slip layers are cleared once the box is lost.
    scene = HeadScene(width=320, height=240, frames=10, seed=3, grasp_frame=2, drop_frame=6)
    source = SyntheticHeadSource(scene)
    info = source.info
    sequence = tmp_path / "seq"
    with SequenceWriter(sequence, fps=info.fps, camera=info.camera) as writer:
        for frame in source:
            writer.write(frame)
    write_calibration_images(sequence, render_calibration_images(seed=3))
    rrd, jsonl = tmp_path / "watch.rrd", tmp_path / "watch.jsonl"
    out = subprocess.run(
        [sys.executable, "-m", "gripsight", "watch", str(sequence), "--rerun", str(rrd),
         "--events", str(jsonl), "--quiet"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert f"rerun written     {rrd}" in out.stdout
    events = [json.loads(line) for line in jsonl.read_text().splitlines()]
    states = [e["state"] for e in events]
    # The monitor's hysteresis: held on the second held frame, lost on the third without.
    assert states == ["empty"] * 3 + ["holding"] * 5 + ["lost"] * 2
    recording = Recording(rrd)
    assert recording.frames("/camera/colour") == list(range(10))
    # The state as state changes, the held verdict as a 0/1 series.
    assert recording.values("/watch/state", "StateChange:state") == [
        (0, "empty"), (3, "holding"), (8, "lost")
    ]  # fmt: skip
    assert recording.values("/watch/held", "Scalars:scalars") == [
        (e["frame"], float(e["held"])) for e in events
    ]
    # The grasp masks on every frame; the slip object while held, then one clear.
    assert recording.frames("/camera/watch/grasp/masks") == list(range(10))
    object_rows = recording.rows["/camera/watch/slip/object"]
    # Held from frame 3; the dropped object has no mask from frame 6 (still "holding"
    # until the hysteresis lets go), and the mask is cleared once.
    assert [r["frame"] for r in object_rows if "SegmentationImage:buffer" in r] == [3, 4, 5]
    assert [r["frame"] for r in object_rows if "SegmentationImage:buffer" not in r] == [6]


@pytest.mark.parametrize(("width", "height"), [(320, 240), (321, 241)])
def test_grasp_masks_are_logged_at_the_frames_size(
    rerun_sdk: Any, tmp_path: Path, width: int, height: int
) -> None:
    # The monitor judges every second pixel; the sink draws each judged pixel as its
    # 2 x 2 square, cut to the frame where its size is odd.
    scene = HeadScene(width=width, height=height, frames=2, seed=3, grasp_frame=0)
    source = SyntheticHeadSource(scene)
    monitor = GraspMonitor(GraspParams(pixel_step=2), intrinsics=source.info.intrinsics)
    rrd = tmp_path / "grasp.rrd"
    sink = RerunSink(rrd)
    gripper_masks = []
    for frame in source:
        sink.log_frame(frame)
        analysis = monitor.analyse(frame)
        assert analysis.status.gripper is not None
        gripper_masks.append(at_frame_size(analysis.status.gripper, 2, frame.colour.shape))
        sink.log_analysis("grasp", analysis)
    sink.close()
    rows = Recording(rrd).rows["/camera/grasp/masks"]
    assert [r["frame"] for r in rows] == [0, 1]
    for row, gripper in zip(rows, gripper_masks, strict=True):
        size = row["SegmentationImage:format"][0]
        assert (size["width"], size["height"]) == (width, height)
        labels = np.asarray(row["SegmentationImage:buffer"][0], dtype=np.uint8)
        labels = labels.reshape(height, width)
        # The gripper's class where the gripper is, at the frame's size.
        gripper_class = next(i for i, _, _, n in _GRASP_CLASSES if n == "gripper")
        assert gripper.any()
        assert np.array_equal(labels == gripper_class, gripper)


def test_an_object_held_on_missing_depth_is_logged_as_its_own_class(
    rerun_sdk: Any, tmp_path: Path
) -> None:
    scene = HeadScene(width=320, height=240, frames=1, seed=3, grasp_frame=0)
    source = SyntheticHeadSource(scene)
    frame = next(iter(source))
    assert frame.depth is not None
    depth = frame.depth.copy()
    depth[render_head_view(scene, 0).object_mask] = np.nan  # a transparent object
    frame = dataclasses.replace(frame, depth=depth)
    analysis = GraspMonitor(intrinsics=source.info.intrinsics).analyse(frame)
    assert analysis.status.holes is not None
    holes = at_frame_size(analysis.status.holes, analysis.status.pixel_step, depth.shape)
    rrd = tmp_path / "holes.rrd"
    sink = RerunSink(rrd)
    sink.log_frame(frame)
    sink.log_analysis("grasp", analysis)
    sink.close()
    row = Recording(rrd).rows["/camera/grasp/masks"][0]
    labels = np.asarray(row["SegmentationImage:buffer"][0], dtype=np.uint8).reshape(240, 320)
    hole_class = next(i for i, _, _, n in _GRASP_CLASSES if n == "holes")
    assert holes.any() and np.array_equal(labels == hole_class, holes)
