"""Frames, what the detectors saw and their events, logged to Rerun (an ``.rrd`` file or a
viewer).

The Rerun SDK is optional: ``pip install 'gripsight[rerun]'``. Each :class:`RerunSink`
logs through its own recording stream (never Rerun's global one), so two sinks in one
process write two separate recordings.

Entity paths, for a run of kind ``K`` (``slip``, ``grasp``, ``watch``, ``tactile``):

- ``camera``: the camera's intrinsics as a Pinhole (when the source knows them), so
  the viewer shows a 3-D view with the depth as points;
- ``camera/colour`` (Image, JPEG of quality 90 by default) and ``camera/depth``
  (DepthImage; 16-bit millimetres by default, float32 metres with ``lossless=True``;
  no reading = 0);
- ``camera/K/...``: what the detector saw, drawn over the frame: segmentation masks,
  the object ellipse, flow and slip arrows, contact and tracked points
  (see :meth:`RerunSink.log_analysis`); ``K/flow_colour``: the flow as colours;
- ``K/FIELD``: each numeric or boolean field of the event as a time series (booleans
  as 0 and 1); ``K/reason`` as a text log and ``K/state`` as state changes, logged
  when they change.

Everything is on two timelines: ``frame`` (the frame index) and ``time`` (the frame's
``stamp_s``, as a duration).
"""

from __future__ import annotations

import math
import os
import socket
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from gripsight.errors import InputError, SourceError, UsageError
from gripsight.events import GraspEvent, SlipEvent, TactileEvent, WatchEvent
from gripsight.frames import Frame, Intrinsics
from gripsight.sinks.base import Sink, check_output_path

if TYPE_CHECKING:
    import rerun as rr

    from gripsight.grasp.monitor import GraspStatus
    from gripsight.slip.detector import SlipAnalysis
    from gripsight.tactile.tracker import TactileAnalysis

__all__ = ["RerunSink", "RerunUnavailable", "DEFAULT_JPEG_QUALITY"]

_INSTALL_HINT = "pip install 'gripsight[rerun]'"

#: The default kind of each event type (the first part of its entity paths).
_KINDS: dict[type, str] = {
    SlipEvent: "slip",
    GraspEvent: "grasp",
    WatchEvent: "watch",
    TactileEvent: "tactile",
}
#: Fields that are the timelines, not series.
_TIME_FIELDS = ("frame", "stamp_s")

#: Grasp monitor masks as segmentation classes, painted in this order (a later class
#: wins where two overlap): (class id, name, RGB, GraspStatus attribute).
_GRASP_CLASSES: tuple[tuple[int, str, tuple[int, int, int], str], ...] = (
    (1, "gripper colour", (150, 150, 150), "lab_mask"),
    (2, "arm contour", (90, 90, 220), "arm"),
    (3, "between the fingers", (240, 210, 40), "between"),
    (4, "gripper", (40, 200, 60), "gripper"),
    (5, "object", (230, 120, 40), "objects"),
    (6, "object without depth", (255, 150, 40), "holes"),
)
_RED = (230, 40, 40)
_GREEN = (40, 200, 60)
_YELLOW = (240, 210, 40)
_CYAN = (40, 200, 230)
#: Flow arrows: at most this many along the longer side of the flow box.
_FLOW_ARROWS_PER_SIDE = 24
#: The slip direction arrow is this fraction of the image's shorter side (as draw_slip).
_SLIP_ARROW_FRACTION = 0.2
#: Points of the polyline drawn for an ellipse.
_ELLIPSE_POINTS = 72
#: JPEG quality of the colour frames unless told otherwise: about 20 times smaller
#: than raw RGB on the demo (docs/sources.md), without visible loss at 640x480.
DEFAULT_JPEG_QUALITY = 90
#: Depth unit of the 16-bit depth images (1 mm: RealSense's own z16 unit and the
#: sequence format's default ``depth_scale``).
DEPTH_UNIT_M = 0.001
#: Port the Rerun viewer listens on (Rerun's default).
DEFAULT_VIEWER_PORT = 9876


class RerunUnavailable(UsageError):
    """The Rerun SDK is not installed."""


def _import_rerun() -> Any:
    try:
        import rerun
    except ImportError as err:
        raise RerunUnavailable(f"the Rerun sink needs the Rerun SDK: {_INSTALL_HINT}") from err
    return rerun


class RerunSink(Sink):
    """Logs frames, detector analyses and events to a Rerun recording.

    Parameters
    ----------
    path : str or Path or None
        The ``.rrd`` file to write (its folder must exist); replaced if it exists.
    spawn : bool
        Instead of a file, start a Rerun viewer and stream to it.
    application_id : str
        The application the recording belongs to in the viewer.
    recording_id : str or None
        The recording's id; a new random one when None.
    jpeg_quality : int or None
        Store the colour frames and the flow colours as JPEG of this quality (1-100):
        far smaller files, lossy. None: as they are (raw RGB).
    lossless : bool
        Store colour as raw RGB and depth as float32 metres (``jpeg_quality`` is then
        ignored); by default depth is 16-bit millimetres, half the size.
    port : int
        With ``spawn``: the port of the viewer (one already listening there is used).

    Raises
    ------
    RerunUnavailable
        The Rerun SDK is not installed (a :class:`~gripsight.errors.UsageError`).
    InputError
        Neither or both of ``path`` and ``spawn``, ``path`` does not end in ``.rrd``, or
        ``jpeg_quality`` is not in 1-100.
    SourceError
        The file cannot be created, or no viewer can be started (no display, no
        ``rerun`` executable, the viewer did not start listening).

    Examples
    --------
    >>> from gripsight.runner import run_slip
    >>> run_slip(source, rerun=RerunSink("slip.rrd"))  # doctest: +SKIP

    The streaming runners close the sink when the run ends; logging a frame by hand:

    >>> with RerunSink("frames.rrd") as sink:  # doctest: +SKIP
    ...     for frame in source:
    ...         sink.log_frame(frame)
    """

    def __init__(
        self,
        path: str | Path | None = None,
        *,
        spawn: bool = False,
        application_id: str = "gripsight",
        recording_id: str | None = None,
        jpeg_quality: int | None = DEFAULT_JPEG_QUALITY,
        lossless: bool = False,
        port: int = DEFAULT_VIEWER_PORT,
    ) -> None:
        if path is not None and spawn:
            raise InputError("RerunSink: expected a path or spawn=True, got both")
        if path is None and not spawn:
            raise InputError("RerunSink: expected a path to an .rrd file or spawn=True")
        self.path = None if path is None else Path(path)
        if self.path is not None and self.path.suffix.lower() != ".rrd":
            raise InputError(f"{self.path}: expected a file name ending in .rrd")
        if jpeg_quality is not None and not 1 <= jpeg_quality <= 100:
            raise InputError(f"jpeg_quality: expected 1-100 or None, got {jpeg_quality}")
        self.jpeg_quality = None if lossless else jpeg_quality
        self.lossless = lossless
        rerun = _import_rerun()
        self._rec: rr.RecordingStream = rerun.RecordingStream(
            application_id, recording_id=recording_id
        )
        if self.path is not None:
            check_output_path(self.path)
            try:
                self._rec.save(self.path)
            except OSError as err:
                raise SourceError(f"{self.path}: cannot write: {err.strerror}") from err
            except RuntimeError as err:  # what the SDK raises for a file it cannot create
                raise SourceError(f"{self.path}: cannot write: {err}") from err
        else:
            _spawn_viewer(self._rec, port)
        self._closed = False
        #: Entity paths currently showing something that a frame may need to clear.
        self._shown: set[str] = set()
        #: Entity paths whose segmentation classes were logged.
        self._contexts: set[str] = set()
        #: Last text per entity path (reasons and states are logged when they change).
        self._texts: dict[str, str | None] = {}
        #: ``(H, W)`` of the last frame logged.
        self._frame_shape: tuple[int, ...] | None = None

    # ----------------------------------------------------------------------------------
    # What the streaming runner calls

    def log_frame(self, frame: Frame) -> None:
        """Log ``frame``'s colour and depth at its time (``frame.index``, ``stamp_s``).

        Depth is logged with missing readings as 0 (Rerun's "no depth"): 16-bit
        millimetres (``meter=1000``), or float32 metres (``meter=1``) when lossless.
        """
        import rerun as rr

        self._set_time(frame.index, frame.stamp_s)
        self._frame_shape = frame.colour.shape[:2]
        self._rec.log("camera/colour", self._colour(rr.Image(frame.colour)))
        if frame.depth is not None:
            depth = np.nan_to_num(frame.depth, nan=0.0, posinf=0.0, neginf=0.0)
            if self.lossless:
                self._rec.log("camera/depth", rr.DepthImage(depth, meter=1.0))
            else:
                units = np.clip(np.rint(depth / DEPTH_UNIT_M), 0, np.iinfo(np.uint16).max)
                image = rr.DepthImage(units.astype(np.uint16), meter=1.0 / DEPTH_UNIT_M)
                self._rec.log("camera/depth", image)
        else:
            self._clear("camera/depth")

    def log_camera(self, intrinsics: Intrinsics) -> None:
        """Log the camera as a Pinhole at ``camera`` (static), for the viewer's 3-D view.

        The camera looks along +Z with X right and Y down (OpenCV's convention); the
        colour and depth images under it are its image plane, and the depth shows as
        points in 3-D.
        """
        import rerun as rr

        pinhole = rr.Pinhole(
            focal_length=[intrinsics.fx, intrinsics.fy],
            principal_point=[intrinsics.cx, intrinsics.cy],
            width=intrinsics.width,
            height=intrinsics.height,
            camera_xyz=rr.ViewCoordinates.RDF,
        )
        self._rec.log("camera", pinhole, static=True)

    def log_analysis(self, kind: str, analysis: object) -> None:
        """Log what a detector saw on the current frame, under ``camera/<kind>/``.

        Parameters
        ----------
        kind : str
            The first part of the entity paths (``"slip"``, ``"grasp"``, ...).
        analysis : SlipAnalysis, GraspAnalysis, WatchAnalysis or TactileAnalysis
            - slip: ``object`` (segmentation), ``ellipse`` (line), ``flow`` (arrows in
              full-size pixels, at most 24 along the flow box's longer side) and
              ``direction`` (an arrow from the object's centre while slipping), and
              ``<kind>/flow_colour`` (hue = direction, brightness = magnitude);
            - grasp: ``masks`` (segmentation: gripper colour, arm contour, between the
              fingers, gripper, object, object without depth) and ``contacts``
              (points);
            - watch: the grasp part under ``grasp/``, the slip part under ``slip/``
              (cleared, with ``<kind>/flow_colour``, while the object is not held);
            - tactile: ``image`` (what the trackers saw), ``lk/points``,
              ``lk/displacement``, ``blob/points``, ``blob/displacement`` (arrows from
              the reference position).

        Raises
        ------
        InputError
            ``analysis`` is none of these.
        """
        base = f"camera/{kind}"
        # The detectors are imported here, not at the top: the command line builds its
        # options from this module without paying for the algorithms' imports.
        from gripsight.fusion import WatchAnalysis
        from gripsight.grasp.monitor import GraspAnalysis
        from gripsight.slip.detector import SlipAnalysis
        from gripsight.tactile.tracker import TactileAnalysis

        if isinstance(analysis, SlipAnalysis):
            self._log_slip(base, kind, analysis)
        elif isinstance(analysis, GraspAnalysis):
            self._log_grasp(base, analysis.status)
        elif isinstance(analysis, WatchAnalysis):
            self._log_grasp(f"{base}/grasp", analysis.grasp.status)
            if analysis.slip is not None:
                self._log_slip(f"{base}/slip", kind, analysis.slip)
            else:
                self._clear_all(f"{base}/slip", f"{kind}/flow_colour")
        elif isinstance(analysis, TactileAnalysis):
            self._log_tactile(base, analysis)
        else:
            raise InputError(
                "analysis: expected a SlipAnalysis, GraspAnalysis, WatchAnalysis or "
                f"TactileAnalysis, got {type(analysis).__name__}"
            )

    def log_event(self, event: Any, *, kind: str | None = None) -> None:
        """Log every field of ``event.to_dict()`` under ``<kind>/``.

        Numbers are scalar time series and booleans 0 or 1; None is not logged (a gap).
        ``reason`` (and any other text field) is a text log, and ``state`` a state
        change, logged when the text changes. The ``frame`` and ``stamp_s`` fields set
        the time.

        Parameters
        ----------
        event : SlipEvent, GraspEvent, WatchEvent, TactileEvent or any record
            Anything with ``to_dict()``.
        kind : str or None
            The first part of the entity paths; by default from the event's type
            (``slip``, ``grasp``, ``watch``, ``tactile``; ``events`` for others).
        """
        import rerun as rr

        if kind is None:
            kind = _KINDS.get(type(event), "events")
        data: dict[str, Any] = event.to_dict()
        if "frame" in data:
            stamp = data.get("stamp_s")
            self._set_time(int(data["frame"]), None if stamp is None else float(stamp))
        for name, value in data.items():
            path = f"{kind}/{name}"
            if name in _TIME_FIELDS:
                continue
            if value is None:
                if path in self._texts:
                    self._texts[path] = None  # the same text again is a change
                continue
            if isinstance(value, bool | np.bool_):
                self._rec.log(path, rr.Scalars(float(value)))
            elif isinstance(value, int | float | np.integer | np.floating):
                if math.isfinite(float(value)):
                    self._rec.log(path, rr.Scalars(float(value)))
            elif isinstance(value, str):
                self._log_text(path, value, state=name == "state")

    def close(self) -> None:
        """Flush and finish the recording (the file gets its footer); safe to repeat."""
        if self._closed:
            return
        self._closed = True
        try:
            self._rec.flush()
            self._rec.disconnect()
        except RuntimeError as err:  # the viewer went away
            where = "the Rerun viewer" if self.path is None else str(self.path)
            raise SourceError(f"{where}: cannot send the recording: {err}") from err

    def __repr__(self) -> str:
        where = "viewer" if self.path is None else str(self.path)
        return f"RerunSink({where})"

    # ----------------------------------------------------------------------------------
    # Helpers

    def _colour(self, image: rr.Image) -> Any:
        """``image``, JPEG-compressed with ``jpeg_quality`` when that is set."""
        return image if self.jpeg_quality is None else image.compress(self.jpeg_quality)

    def _set_time(self, index: int, stamp_s: float | None) -> None:
        self._rec.set_time("frame", sequence=index)
        if stamp_s is not None and math.isfinite(stamp_s):
            self._rec.set_time("time", duration=stamp_s)

    def _put(self, path: str, archetype: Any) -> None:
        """Log ``archetype`` at ``path``; None clears what ``path`` showed."""
        if archetype is None:
            self._clear(path)
            return
        self._rec.log(path, archetype)
        self._shown.add(path)

    def _clear(self, path: str) -> None:
        """Clear ``path`` if it shows something (so it does not linger on later frames)."""
        import rerun as rr

        if path in self._shown:
            self._rec.log(path, rr.Clear(recursive=False))
            self._shown.discard(path)

    def _clear_all(self, *prefixes: str) -> None:
        for path in sorted(self._shown):
            if any(path == p or path.startswith(p + "/") for p in prefixes):
                self._clear(path)

    def _log_text(self, path: str, text: str, *, state: bool) -> None:
        import rerun as rr

        if self._texts.get(path) == text:
            return
        self._texts[path] = text
        state_change = getattr(rr, "StateChange", None)
        if state and state_change is not None:
            self._rec.log(path, state_change(state=text))
        else:
            self._rec.log(path, rr.TextLog(text))

    def _annotate(
        self, path: str, classes: tuple[tuple[int, str, tuple[int, int, int]], ...]
    ) -> None:
        """Name and colour the segmentation classes of ``path`` (once, static)."""
        import rerun as rr

        if path in self._contexts:
            return
        self._contexts.add(path)
        context = [rr.AnnotationInfo(id=i, label=label, color=rgb) for i, label, rgb in classes]
        self._rec.log(path, rr.AnnotationContext(context), static=True)

    def _log_slip(self, base: str, kind: str, analysis: SlipAnalysis) -> None:
        import rerun as rr

        event = analysis.event
        obj = analysis.object
        mask = None if obj is None else obj.mask
        if mask is not None:
            self._annotate(f"{base}/object", ((1, "object", _GREEN),))
        self._put(
            f"{base}/object",
            None if mask is None else rr.SegmentationImage(mask.astype(np.uint8), opacity=0.4),
        )
        ellipse = None if obj is None else obj.ellipse
        self._put(
            f"{base}/ellipse",
            None
            if ellipse is None
            else rr.LineStrips2D(
                [_ellipse_polyline(ellipse.centre_px, ellipse.axes_px, ellipse.angle_deg)],
                colors=[_RED if event.slip else _GREEN],
                radii=1.0,
            ),
        )
        flow = analysis.flow
        box = analysis.flow_box
        if flow is not None and box is not None:
            origins, vectors = _flow_arrows(flow, box, analysis.flow_scale)
            self._put(
                f"{base}/flow",
                rr.Arrows2D(origins=origins, vectors=vectors, colors=[_CYAN], radii=0.5)
                if len(origins)
                else None,
            )
            picture = _flow_image(flow, box, analysis.flow_scale, self._frame_shape)
            self._put(f"{kind}/flow_colour", None if picture is None else self._colour(picture))
        else:
            self._put(f"{base}/flow", None)
            self._put(f"{kind}/flow_colour", None)
        arrow = None
        if event.slip and event.direction_deg is not None and mask is not None and mask.any():
            ys, xs = np.nonzero(mask)
            length = _SLIP_ARROW_FRACTION * min(mask.shape)
            rad = math.radians(event.direction_deg)
            label = None if event.magnitude_px is None else f"{event.magnitude_px:.2f} px"
            arrow = rr.Arrows2D(
                origins=[(float(xs.mean()), float(ys.mean()))],
                vectors=[(length * math.cos(rad), length * math.sin(rad))],
                colors=[_RED],
                radii=3.0,
                labels=None if label is None else [label],
            )
        self._put(f"{base}/direction", arrow)

    def _log_grasp(self, base: str, status: GraspStatus) -> None:
        import rerun as rr

        from gripsight.grasp.monitor import at_frame_size

        masks = [(i, getattr(status, name)) for i, _, _, name in _GRASP_CLASSES]
        present = [(i, m) for i, m in masks if m is not None]
        labels = None
        if present:
            # The masks are at the monitor's resolution (every pixel_step-th pixel): drawn
            # at the image's, or at the step's multiple when no image was logged.
            step = status.pixel_step
            rows, cols = present[0][1].shape
            shape = self._frame_shape or (rows * step, cols * step)
            labels = np.zeros(shape[:2], dtype=np.uint8)
            for i, m in present:
                labels[at_frame_size(m, step, shape)] = i
            self._annotate(f"{base}/masks", tuple((i, n, c) for i, n, c, _ in _GRASP_CLASSES))
        self._put(
            f"{base}/masks", None if labels is None else rr.SegmentationImage(labels, opacity=0.5)
        )
        contacts = None
        if status.contacts is not None and status.contacts.any():
            ys, xs = np.nonzero(status.contacts)
            step = status.pixel_step  # the frame's pixel of each (i, j)
            contacts = rr.Points2D(np.column_stack((xs, ys)) * step, colors=[_RED], radii=1.5)
        self._put(f"{base}/contacts", contacts)

    def _log_tactile(self, base: str, analysis: TactileAnalysis) -> None:
        import rerun as rr

        self._put(f"{base}/image", rr.Image(analysis.image))
        for name, found, colour in (("lk", analysis.lk, _GREEN), ("blob", analysis.blob, _YELLOW)):
            if found is None or len(found) == 0:
                self._put(f"{base}/{name}/points", None)
                self._put(f"{base}/{name}/displacement", None)
                continue
            self._put(
                f"{base}/{name}/points",
                rr.Points2D(found.current_xy, colors=[colour], radii=2.0),
            )
            self._put(
                f"{base}/{name}/displacement",
                rr.Arrows2D(
                    origins=found.reference_xy,
                    vectors=found.displacement_px,
                    colors=[_RED],
                    radii=0.75,
                ),
            )


def _listening(port: int) -> bool:
    """True if something accepts TCP connections on ``localhost:port``."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=1.0):
            return True
    except OSError:
        return False


def _spawn_viewer(rec: rr.RecordingStream, port: int) -> None:
    """Connect ``rec`` to a viewer on ``port``, starting one if none listens there.

    Raises
    ------
    SourceError
        No display to open a window on (Linux without ``DISPLAY`` or
        ``WAYLAND_DISPLAY``), no ``rerun`` executable, or the viewer started but is not
        listening (it could not open its window).
    """
    if not _listening(port):
        display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        if sys.platform.startswith("linux") and not display:
            raise SourceError(
                "no Rerun viewer could be started: no display (DISPLAY and "
                "WAYLAND_DISPLAY are not set)"
            )
        try:
            rec.spawn(port=port, connect=False)
        except (OSError, RuntimeError) as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise SourceError(f"no Rerun viewer could be started: {first}") from err
        if not _listening(port):
            raise SourceError(
                f"no Rerun viewer could be started: it is not listening on port {port} "
                "(it could not open a window?)"
            )
    try:
        rec.connect_grpc(f"rerun+http://127.0.0.1:{port}/proxy")
    except (OSError, RuntimeError) as err:
        raise SourceError(f"no Rerun viewer could be reached on port {port}: {err}") from err


def _ellipse_polyline(
    centre_px: tuple[float, float], axes_px: tuple[float, float], angle_deg: float
) -> NDArray[np.float64]:
    """Closed polyline ``(N, 2)`` of an ellipse given as :func:`cv2.fitEllipse` does."""
    t = np.linspace(0.0, 2.0 * np.pi, _ELLIPSE_POINTS + 1)
    a, b = axes_px[0] / 2.0, axes_px[1] / 2.0
    rad = math.radians(angle_deg)
    cos, sin = math.cos(rad), math.sin(rad)
    x, y = a * np.cos(t), b * np.sin(t)
    return np.column_stack((centre_px[0] + cos * x - sin * y, centre_px[1] + sin * x + cos * y))


def _flow_arrows(
    flow: NDArray[np.float32], box: tuple[int, int, int, int], scale: float
) -> tuple[NDArray[np.float64], NDArray[np.float32]]:
    """Arrows on a grid over the flow box, in full-size pixels, where the flow is not 0."""
    height, width = flow.shape[:2]
    step = max(1, math.ceil(max(height, width) / _FLOW_ARROWS_PER_SIDE))
    rows, cols = np.mgrid[step // 2 : height : step, step // 2 : width : step]
    vectors = flow[rows, cols].reshape(-1, 2)
    keep = np.any(vectors != 0.0, axis=1)
    x0, y0 = box[0], box[1]
    origins = np.column_stack(((x0 + cols.ravel()) / scale, (y0 + rows.ravel()) / scale)).astype(
        np.float64
    )
    return origins[keep], np.asarray(vectors[keep], dtype=np.float32)


def _flow_image(
    flow: NDArray[np.float32],
    box: tuple[int, int, int, int],
    scale: float,
    shape: tuple[int, ...] | None,
) -> Any:
    """The flow as an RGB image (hue = direction), placed in a full-size black frame."""
    import cv2
    import rerun as rr

    from gripsight.slip.draw import flow_to_hsv

    panel = flow_to_hsv(flow)
    x, y, w, h = (round(v / scale) for v in box)
    if shape is None:
        return rr.Image(panel)
    height, width = shape[:2]
    w, h = min(w, width - x), min(h, height - y)
    if w <= 0 or h <= 0:
        return None
    if panel.shape[:2] != (h, w):
        panel = np.asarray(cv2.resize(panel, (w, h), interpolation=cv2.INTER_NEAREST))
    image = np.zeros((height, width, 3), dtype=np.uint8)
    image[y : y + h, x : x + w] = panel
    return rr.Image(image)
