"""Run simulated trials and write them as a labelled dataset in the sequence format.

Each trial is simulated twice from the same start: once for the physics alone (about a
twentieth of a second), which gives the labels, and once more to render the cameras
frame by frame and write them. PyBullet is deterministic, so the second run repeats the
first exactly; :func:`simulate_trial` checks that it does.

Layout written (``CAMERA`` is ``wrist`` or ``head``)::

    OUT/
      gripper.toml            the wrist camera's finger calibration (S0 §2.2), for --config
                              (preset world only: in worlds A and B the camera differs
                              per trial, and each wrist trial folder has its own)
      trials.csv              one row per trial: kind, labels, how far the object moved
                              (written once every trial is)
      INCOMPLETE.json         only while unfinished (running, or stopped early): the
                              settings, the trials finished and those missing
      CAMERA/trial-0000/      a sequence (docs/sequence-format.md) with, besides,
        object_pose.csv       the object's pose in the palm at every frame
        simulation.json       everything the trial was drawn with (``world``: its look in
                              worlds A and B), and its labels
        gripper.toml          worlds A and B, wrist camera: this trial's finger calibration
        calibration/          head camera: gripper images and masks (S2's calibration)

A trial's folders appear under their final names only when whole (each sequence is
written beside, as ``trial-NNNN.partial-XXXXXXXX``, and moved into place at the end).
"""

from __future__ import annotations

import csv
import io
import json
import math
import multiprocessing
import os
import shutil
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gripsight.errors import InputError, SourceError
from gripsight.frames import Frame, GripperState, Intrinsics
from gripsight.sinks.sequence import SequenceWriter, write_calibration_images
from gripsight.sources.base import ObjectInfo, SequenceLabel
from gripsight.synthetic.physics.depth import DepthSensorParams, apply_depth_model
from gripsight.synthetic.physics.labels import LabelParams, TrialLabels, label_trial
from gripsight.synthetic.physics.scenario import TRIAL_KINDS, WORLD_NAMES, TrialSpec, draw_trial
from gripsight.synthetic.physics.world import (
    CameraView,
    GraspWorld,
    Rendered,
    WorldState,
    finger_calibration,
    import_pybullet,
    intrinsics_for,
)
from gripsight.synthetic.physics.worlds import TrialLook, draw_look

__all__ = [
    "CameraName",
    "CAMERA_NAMES",
    "SimulationParams",
    "TrialResult",
    "simulate_trial",
    "simulate_dataset",
    "write_dataset_files",
    "TRIALS_CSV_COLUMNS",
    "INCOMPLETE_FILE",
    "dataset_settings",
    "read_unfinished",
]

CameraName = Literal["wrist", "head"]
CAMERA_NAMES: tuple[CameraName, ...] = ("wrist", "head")
_PLACEMENT = {"wrist": "eye-in-hand", "head": "external"}
TRIALS_CSV_COLUMNS = (
    "trial",
    "kind",
    "slip",
    "onset_frame",
    "held_at_end",
    "max_displacement_mm",
    "max_rotation_deg",
    "object",
    "textured",
    "mass_kg",
    "grip_force_n",
    "seconds",
)
#: In a dataset folder from the start of a run until every trial is written: the
#: settings, and which trials are finished and missing (JSON).
INCOMPLETE_FILE = "INCOMPLETE.json"


@dataclass(frozen=True)
class SimulationParams:
    """How trials are simulated and recorded.

    Parameters
    ----------
    width, height : int
        Image size in pixels (both cameras).
    vertical_fov_deg : float
        The cameras' vertical field of view: 42°, a RealSense D435's colour camera.
    cameras : tuple of {"wrist", "head"}
        Which cameras to record: the wrist camera (``eye-in-hand``, S0's view) and the
        head camera (``external``, S2's view, with ``calibration/``).
    duration_s, fps : float
        Length of a trial and the cameras' frame rate.
    depth_scale : float
        Metres per unit of the 16-bit depth PNGs (a D435's 1 mm).
    colour_noise_std : float
        Gaussian noise added to the colour images, in grey levels.
    depth : DepthSensorParams
        The depth-sensor model.
    labels : LabelParams
        When the physics counts as slip.
    calibration_images : int
        Head camera: how many frames (spread over the trial) go into ``calibration/``.
    world : {"preset", "A", "B"}
        The look of the trials (:mod:`~gripsight.synthetic.physics.worlds`): ``preset``,
        one fixed camera, gripper look and depth model (``vertical_fov_deg``,
        ``colour_noise_std`` and ``depth`` apply); ``A`` or ``B``, drawn per trial (the
        wrist camera's field of view, the colour noise and the depth model are drawn).
    """

    width: int = 640
    height: int = 480
    vertical_fov_deg: float = 42.0
    cameras: tuple[CameraName, ...] = ("wrist",)
    duration_s: float = 3.0
    fps: float = 30.0
    depth_scale: float = 0.001
    colour_noise_std: float = 2.0
    depth: DepthSensorParams = field(default_factory=DepthSensorParams)
    labels: LabelParams = field(default_factory=LabelParams)
    calibration_images: int = 3
    world: str = "preset"

    def __post_init__(self) -> None:
        if self.world not in WORLD_NAMES:
            raise InputError(f"world: expected one of {list(WORLD_NAMES)}, got {self.world!r}")
        if self.width < 64 or self.height < 48:
            raise InputError(f"size: expected at least 64x48, got {self.width}x{self.height}")
        if not self.cameras or any(c not in CAMERA_NAMES for c in self.cameras):
            raise InputError(
                f"cameras: expected some of {list(CAMERA_NAMES)}, got {list(self.cameras)}"
            )
        if len(set(self.cameras)) != len(self.cameras):
            raise InputError(f"cameras: expected each camera once, got {list(self.cameras)}")
        if not 10.0 <= self.vertical_fov_deg <= 120.0:
            raise InputError(f"vertical_fov_deg: expected 10 to 120, got {self.vertical_fov_deg}")
        if self.colour_noise_std < 0:
            raise InputError(f"colour_noise_std: expected >= 0, got {self.colour_noise_std}")
        if not self.depth_scale > 0:
            raise InputError(f"depth_scale: expected > 0, got {self.depth_scale}")
        if self.calibration_images < 1:
            raise InputError(f"calibration_images: expected >= 1, got {self.calibration_images}")

    @property
    def intrinsics(self) -> Intrinsics:
        """The cameras' pinhole intrinsics."""
        return intrinsics_for(self.width, self.height, self.vertical_fov_deg)


@dataclass(frozen=True)
class TrialResult:
    """What one trial came to.

    Attributes
    ----------
    slip : bool
    onset_frame : int or None
    held_at_end : bool
    max_displacement_m, max_rotation_deg : float
        Largest motion of the object in the palm after the lift started.
    seconds : float
        Wall time to simulate, render and write the trial.
    sequences : tuple of Path
        The sequence folders written (one per camera).
    spec : TrialSpec
    look : TrialLook or None
        Its look in world A or B (None: the preset world).
    """

    slip: bool
    onset_frame: int | None
    held_at_end: bool
    max_displacement_m: float
    max_rotation_deg: float
    seconds: float
    sequences: tuple[Path, ...]
    spec: TrialSpec
    look: TrialLook | None = None

    @property
    def name(self) -> str:
        """The trial's folder name (``spec.name``)."""
        return self.spec.name

    @property
    def kind(self) -> str:
        """What the physics was set up for (``spec.kind``)."""
        return self.spec.kind

    @property
    def frames(self) -> int:
        """Frames per camera (``spec.frames``)."""
        return self.spec.frames

    def row(self) -> dict[str, str]:
        """This trial as a row of ``trials.csv``."""
        obj = self.spec.object
        name, textured = obj.name, obj.texture is not None
        if self.look is not None:
            name, textured = self.look.object_name(self.spec), self.look.object_texture is not None
        return {
            "trial": self.name,
            "kind": self.kind,
            "slip": str(int(self.slip)),
            "onset_frame": "" if self.onset_frame is None else str(self.onset_frame),
            "held_at_end": str(int(self.held_at_end)),
            "max_displacement_mm": f"{self.max_displacement_m * 1000:.2f}",
            "max_rotation_deg": f"{self.max_rotation_deg:.2f}",
            "object": name,
            "textured": str(int(textured)),
            "mass_kg": f"{obj.mass_kg:.3f}",
            "grip_force_n": f"{self.spec.grip_force_n:.3f}",
            "seconds": f"{self.seconds:.2f}",
        }


def _frame_times(spec: TrialSpec) -> NDArray[np.float64]:
    return np.arange(spec.frames, dtype=np.float64) / spec.fps


def _params_document(params: SimulationParams) -> dict[str, object]:
    """``params`` as recorded; the preset world's without ``world``, as before worlds were."""
    document = asdict(params)
    if params.world == "preset":
        del document["world"]
    return document


def _run_physics(spec: TrialSpec, look: TrialLook | None = None) -> list[WorldState]:
    with GraspWorld(spec, look) as world:
        states = []
        for t in _frame_times(spec):
            world.step_to(float(t))
            states.append(world.state())
    return states


def _labels(spec: TrialSpec, states: Sequence[WorldState], params: LabelParams) -> TrialLabels:
    return label_trial(
        np.array([s.time_s for s in states]),
        np.stack([s.palm2world for s in states]),
        np.stack([s.object2world for s in states]),
        np.array([[s.left_contact, s.right_contact] for s in states]),
        lift_start_s=spec.lift_start_s,
        params=params,
    )


def _pose_csv(times: NDArray[np.float64], object2palm: NDArray[np.float64]) -> str:
    quats = Rotation.from_matrix(object2palm[:, :3, :3]).as_quat()
    out = io.StringIO()
    out.write("frame,stamp_s,x_m,y_m,z_m,qx,qy,qz,qw\n")
    for i, (t, pose, q) in enumerate(zip(times, object2palm, quats, strict=True)):
        cells = [f"{v:.9g}" for v in (*pose[:3, 3], *q)]
        out.write(f"{i},{float(t)!r},{','.join(cells)}\n")
    return out.getvalue()


class _ColourNoise:
    """Gaussian colour noise, drawn once per camera and cut at a random place each frame.

    Drawing 0.9 million normal numbers a frame costs more than rendering's read-back;
    a window at a random offset into a buffer four times the image's size gives
    independent-looking noise per frame at the cost of an addition.
    """

    def __init__(self, rng: np.random.Generator, shape: tuple[int, ...], std: float) -> None:
        self._rng = rng
        self._shape = shape
        self._std = std
        if std > 0:
            big = (shape[0] * 2, shape[1] * 2, shape[2])
            self._buffer = np.rint(rng.standard_normal(size=big) * std).astype(np.int16)

    def __call__(self, colour: NDArray[np.uint8]) -> NDArray[np.uint8]:
        if self._std <= 0:
            return colour
        h, w = self._shape[:2]
        y = int(self._rng.integers(0, h + 1))
        x = int(self._rng.integers(0, w + 1))
        out = colour.astype(np.int16)
        out += self._buffer[y : y + h, x : x + w]
        return np.clip(out, 0, 255).astype(np.uint8)


def _write_text(path: Path, text: str) -> None:
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as err:
        raise SourceError(f"{path}: cannot write: {err.strerror or err}") from err


def _spec_document(spec: TrialSpec) -> dict[str, object]:
    document = asdict(spec)
    document["object"]["name"] = spec.object.name
    return document


def _see_through(
    world: GraspWorld,
    view: CameraView,
    look: TrialLook,
    rng: np.random.Generator,
    *,
    light: float,
) -> Rendered:
    """A transparent object as a stereo RGB-D camera sees it.

    Colour: what is behind it (the frame rendered without it), shifted a little as by
    refraction, with a faint tint of its own render inside and a brighter rim. Depth:
    inside it, most pixels read nothing (in blobs), some read what is behind it, a few
    its surface.
    """
    assert look.transparent is not None
    clear = look.transparent
    seen = world.render(view, light=light, masks=True)
    behind = world.render(view, light=light, without_object=True)
    mask = seen.object_mask
    if mask is None or not mask.any():
        return Rendered(behind.colour, behind.depth_m, seen.gripper_mask, mask)
    height, width = mask.shape
    shift = int(round(clear.refraction_px * width / 640))
    shifted = np.roll(behind.colour, shift, axis=1)
    rim = mask & ~np.asarray(cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    alpha = np.where(rim, clear.edge_alpha, clear.tint_alpha).astype(np.float32)[:, :, None]
    own = seen.colour.astype(np.float32)
    mixed = (1 - alpha) * shifted.astype(np.float32) + alpha * own
    colour = np.where(mask[:, :, None], np.clip(np.rint(mixed), 0, 255), behind.colour)
    # Blobs of missing depth: coarse uniform noise, smoothed up to the image's size.
    coarse = rng.random((max(2, height // 8), max(2, width // 8))).astype(np.float32)
    blobs = np.asarray(cv2.resize(coarse, (width, height), interpolation=cv2.INTER_LINEAR))
    order = np.argsort(np.argsort(blobs[mask]))  # ranks inside the mask
    rank = order.astype(np.float32) / max(order.size - 1, 1)
    pick = np.full(mask.shape, np.inf, dtype=np.float32)
    pick[mask] = rank
    surface = rng.random(mask.shape) < clear.surface_fraction
    depth = behind.depth_m.copy()
    depth[mask & surface] = seen.depth_m[mask & surface]
    depth[pick < clear.missing_fraction] = np.nan
    return Rendered(np.ascontiguousarray(colour.astype(np.uint8)), depth, seen.gripper_mask, mask)


def _gripper_toml(intrinsics: Intrinsics, look: TrialLook | None, comment: str) -> str:
    left, right = finger_calibration(intrinsics, look=look)

    def pairs(values: tuple[tuple[float, float], ...]) -> str:
        return "[" + ", ".join(f"[{c:g}, {x:.2f}]" for c, x in values) + "]"

    return (
        comment + "[slip.fingers]\n"
        f"left_closure_to_x_px = {pairs(left)}\n"
        f"right_closure_to_x_px = {pairs(right)}\n"
    )


def simulate_trial(
    spec: TrialSpec,
    out: str | os.PathLike[str],
    params: SimulationParams | None = None,
    *,
    overwrite: bool = False,
    on_frame: Callable[[int], None] | None = None,
) -> TrialResult:
    """Simulate one trial and write one sequence per camera under ``out``.

    Parameters
    ----------
    spec : TrialSpec
        From :func:`~gripsight.synthetic.physics.scenario.draw_trial`.
    out : path
        The dataset folder; the trial goes to ``out/CAMERA/<spec.name>``.
    params : SimulationParams, optional
    overwrite : bool
        Replace sequences that exist already.
    on_frame : callable, optional
        Called with the frame number after each frame is written (for progress).

    Returns
    -------
    TrialResult

    Raises
    ------
    InputError
        When ``spec``'s duration or frame rate differ from ``params``'.
    SourceError
        When a file cannot be written, or the rendering run's physics differs from the
        labelling run's (it should not: PyBullet is deterministic).
    """
    params = params if params is not None else SimulationParams()
    started = time.perf_counter()
    if not (
        math.isclose(spec.fps, params.fps) and math.isclose(spec.duration_s, params.duration_s)
    ):
        raise InputError(
            f"spec: expected {params.duration_s} s at {params.fps} fps like the "
            f"simulation, got {spec.duration_s} s at {spec.fps} fps"
        )
    look = draw_look(spec, params.world)
    states = _run_physics(spec, look)
    labels = _labels(spec, states, params.labels)
    times = _frame_times(spec)
    intrinsics = params.intrinsics
    wrist_intrinsics = (
        intrinsics
        if look is None
        else intrinsics_for(params.width, params.height, look.mount.vertical_fov_deg)
    )
    head_intrinsics = (
        intrinsics
        if look is None
        else intrinsics_for(params.width, params.height, look.head.vertical_fov_deg)
    )
    camera_intrinsics = {"wrist": wrist_intrinsics, "head": head_intrinsics}
    label = SequenceLabel(
        slip=labels.slip, onset_frame=labels.onset_frame, held_at_end=labels.held_at_end
    )
    if look is None:
        info = ObjectInfo(
            name=spec.object.name,
            textured=spec.object.texture is not None,
            transparent=False,
            compliant=False,
        )
    else:
        info = ObjectInfo(
            name=look.object_name(spec),
            textured=look.object_texture is not None,
            transparent=look.transparent is not None,
            compliant=False,
        )
    depth_params = params.depth if look is None else look.depth
    noise_std = params.colour_noise_std if look is None else look.colour_noise_std
    root = Path(out)
    folders = {camera: root / camera / spec.name for camera in params.cameras}
    rngs = {
        camera: np.random.default_rng([spec.seed, spec.index, 2, i])
        for i, camera in enumerate(CAMERA_NAMES)
    }
    shape = (intrinsics.height, intrinsics.width, 3)
    noises = {camera: _ColourNoise(rngs[camera], shape, noise_std) for camera in params.cameras}
    count = params.calibration_images
    calibration_frames = {int(round(v)) for v in np.linspace(0, spec.frames - 1, count)}
    calibration: list[tuple[NDArray[np.uint8], NDArray[np.uint8]]] = []
    max_displacement_m = float(labels.displacement_m.max())
    max_rotation_deg = float(labels.rotation_deg.max())
    document = {
        "generator": "gripsight simulate",
        "trial": _spec_document(spec),
        "labels": {
            "slip": labels.slip,
            "onset_frame": labels.onset_frame,
            "held_at_end": labels.held_at_end,
            "lift_frame": labels.lift_frame,
            "max_displacement_m": max_displacement_m,
            "max_rotation_deg": max_rotation_deg,
        },
        "simulation": _params_document(params),
    }
    if look is not None:
        calibrated = finger_calibration(wrist_intrinsics, look=look)
        document["world"] = {
            **look.document(),
            "wrist_intrinsics": asdict(wrist_intrinsics),
            "head_intrinsics": asdict(head_intrinsics),
            "wrist_finger_calibration": {"left": calibrated[0], "right": calibrated[1]},
        }
    writers: dict[CameraName, SequenceWriter] = {}
    try:
        for camera, folder in folders.items():
            writers[camera] = SequenceWriter(
                folder,
                fps=spec.fps,
                depth_scale=params.depth_scale,
                intrinsics=camera_intrinsics[camera],
                camera=_PLACEMENT[camera],  # type: ignore[arg-type]
                label=label,
                object=info,
                overwrite=overwrite,
            )
        with GraspWorld(spec, look) as world:
            head_view = world.head_view(head_intrinsics)
            for i, t in enumerate(times):
                world.step_to(float(t))
                state = world.state()
                if not np.allclose(state.object2world, states[i].object2world, atol=1e-9):
                    raise SourceError(
                        f"{spec.name}: the rendering run's physics differs from "
                        f"the labelling run's at frame {i}"
                    )
                left, right = state.closures
                light = spec.light_at(float(t)) if look is None else look.light_at(float(t))
                for camera, writer in writers.items():
                    rng = rngs[camera]
                    if camera == "wrist":
                        view = world.wrist_view(wrist_intrinsics, state.palm2world)
                        want_masks = False
                    else:
                        view = head_view
                        want_masks = i in calibration_frames
                    if look is not None and look.transparent is not None:
                        rendered = _see_through(world, view, look, rng, light=light)
                    else:
                        rendered = world.render(view, light=light, masks=want_masks)
                    colour = noises[camera](rendered.colour)
                    depth = apply_depth_model(rendered.depth_m, rng, depth_params)
                    if want_masks and rendered.gripper_mask is not None:
                        mask = np.where(rendered.gripper_mask, 255, 0).astype(np.uint8)
                        calibration.append((colour, mask))
                    writer.write(
                        Frame(
                            colour=colour,
                            depth=depth,
                            stamp_s=float(t),
                            index=i,
                            gripper=GripperState(left_closure=left, right_closure=right),
                            labels={
                                "slipping": int(labels.slipping[i]),
                                "held": int(labels.held[i]),
                            },
                        )
                    )
                if on_frame is not None:
                    on_frame(i)
        # The trial's own files go in with the frames, so that a folder under its final
        # name is always the whole trial.
        pose_text = _pose_csv(times, labels.object2palm)
        for camera, writer in writers.items():
            document["camera"] = camera
            work = writer.partial_path
            _write_text(work / "simulation.json", json.dumps(document, indent=2) + "\n")
            _write_text(work / "object_pose.csv", pose_text)
            if camera == "head" and calibration:
                write_calibration_images(work, calibration)
            if camera == "wrist" and look is not None:
                _write_text(
                    work / "gripper.toml",
                    _gripper_toml(
                        wrist_intrinsics,
                        look,
                        f"# This trial's finger calibration for its wrist camera (S0 §2.2; world\n"
                        f"# {look.world}: each trial's camera differs), closure -> x in pixels.\n",
                    ),
                )
        for camera, writer in writers.items():
            if overwrite and camera == "head":
                _remove_folder(writer.path / "calibration")  # replaced by the new one
            writer.close()
    except BaseException as err:
        _abandon(writers, err)
        raise
    return TrialResult(
        slip=labels.slip,
        onset_frame=labels.onset_frame,
        held_at_end=labels.held_at_end,
        max_displacement_m=max_displacement_m,
        max_rotation_deg=max_rotation_deg,
        seconds=time.perf_counter() - started,
        sequences=tuple(folders.values()),
        spec=spec,
        look=look,
    )


def _remove_folder(folder: Path) -> None:
    try:
        if folder.is_dir() and not folder.is_symlink():
            shutil.rmtree(folder)
    except OSError as err:
        raise SourceError(f"{folder}: cannot remove: {err.strerror or err}") from err


def _abandon(writers: dict[CameraName, SequenceWriter], err: BaseException) -> None:
    """Stop the unfinished writers as their contract says (after a gripsight error the
    frames written stay in their ``.partial-`` folders; after anything else they are
    removed) and tell, as notes on ``err``, where frames were kept."""
    for writer in writers.values():
        told = writer.abandon(err)
        if told is not None:
            err.add_note(
                f"{writer.path}: not written; the {writer.frames_written} frame(s) made "
                f"before the error are in {writer.partial_path} (no sequence.json)"
            )


def _write_gripper_toml(root: Path, params: SimulationParams) -> None:
    """The dataset's finger calibration: the preset world's only (in worlds A and B each
    trial's camera differs, and each wrist trial folder has its own ``gripper.toml``)."""
    if params.world != "preset":
        return
    _write_text(
        root / "gripper.toml",
        _gripper_toml(
            params.intrinsics,
            None,
            "# The simulated gripper's finger calibration for the wrist camera (S0 §2.2),\n"
            "# closure -> x of each finger's contact in pixels. Use it with --config:\n"
            "#   gripsight evaluate DATASET/wrist --config DATASET/gripper.toml\n",
        ),
    )


def write_dataset_files(
    out: str | os.PathLike[str], results: Sequence[TrialResult], params: SimulationParams
) -> None:
    """Write ``gripper.toml`` (the wrist camera's finger calibration; preset world only)
    and ``trials.csv``."""
    root = Path(out)
    _write_gripper_toml(root, params)
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(TRIALS_CSV_COLUMNS), lineterminator="\n")
    writer.writeheader()
    for result in sorted(results, key=lambda r: r.spec.index):
        writer.writerow(result.row())
    _write_text(root / "trials.csv", text.getvalue())


def dataset_settings(
    trials: int, *, seed: int, params: SimulationParams, kind: str | None
) -> dict[str, object]:
    """What a dataset is made from, as :data:`INCOMPLETE_FILE` records it: a run with the
    same settings writes the same trials (``workers`` does not count)."""
    document = {
        "trials": trials,
        "seed": seed,
        "kind": kind,
        "simulation": _params_document(params),
    }
    # As read back from JSON (tuples become lists), so that the two compare.
    loaded: dict[str, object] = json.loads(json.dumps(document))
    return loaded


def read_unfinished(out: str | os.PathLike[str]) -> dict[str, object] | None:
    """The :data:`INCOMPLETE_FILE` document of an unfinished dataset; None when there is
    none.

    Raises
    ------
    SourceError
        When the file is there but cannot be read as what this module writes.
    """
    path = Path(out) / INCOMPLETE_FILE
    if not path.is_file():
        return None
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise SourceError(f"{path}: cannot read: {err}") from err
    if not isinstance(document, dict) or not isinstance(document.get("settings"), dict):
        raise SourceError(f"{path}: expected the record of an unfinished simulation")
    return document


def _write_unfinished(
    root: Path,
    settings: dict[str, object],
    names: Sequence[str],
    done: dict[int, TrialResult],
    stopped: str | None,
) -> None:
    finished = [done[i].row() for i in sorted(done)]
    missing = [name for i, name in enumerate(names) if i not in done]
    document = {
        "note": (
            f"unfinished: {len(finished)} of {len(names)} trials written. Run the same "
            "gripsight simulate command again to finish it (the finished trials are "
            "kept), or pass --overwrite to start again. trials.csv is written, and this "
            "file removed, once every trial is."
        ),
        "generator": "gripsight simulate",
        "stopped": stopped,
        "settings": settings,
        "finished": finished,
        "missing": missing,
    }
    target = root / INCOMPLETE_FILE
    partial = target.with_name(target.name + ".partial")
    try:  # beside it, then renamed: a reader never sees half of it
        partial.write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")
        os.replace(partial, target)
    except OSError as err:
        raise SourceError(f"{target}: cannot write: {err.strerror or err}") from err


def _finished_trial(
    spec: TrialSpec, root: Path, params: SimulationParams, seconds: float
) -> TrialResult | None:
    """The trial as written by an earlier run, or None when some camera's sequence is
    missing."""
    folders = tuple(root / camera / spec.name for camera in params.cameras)
    if not all((folder / "sequence.json").is_file() for folder in folders):
        return None
    path = folders[0] / "simulation.json"
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
        labels = document["labels"]
        same = document["trial"] == json.loads(json.dumps(_spec_document(spec))) and (
            document["simulation"] == json.loads(json.dumps(_params_document(params)))
        )
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as err:
        raise SourceError(f"{path}: cannot read the trial written before: {err}") from err
    if not same:
        raise InputError(
            f"{path}: written with other settings than this run's; pass --overwrite "
            "to start the dataset again"
        )
    return TrialResult(
        slip=bool(labels["slip"]),
        onset_frame=labels["onset_frame"],
        held_at_end=bool(labels["held_at_end"]),
        max_displacement_m=float(labels["max_displacement_m"]),
        max_rotation_deg=float(labels["max_rotation_deg"]),
        seconds=seconds,
        sequences=folders,
        spec=spec,
        look=draw_look(spec, params.world),
    )


def _simulate_one(
    args: tuple[int, int, str | None, str, SimulationParams, bool],
    on_frame: Callable[[int], None] | None = None,
) -> TrialResult:
    seed, index, kind, out, params, overwrite = args
    spec = draw_trial(seed, index, kind=kind, duration_s=params.duration_s, fps=params.fps)
    return simulate_trial(spec, out, params, overwrite=overwrite, on_frame=on_frame)


def _exit_on_terminate(signum: int, _: object) -> None:
    raise SystemExit(128 + signum)


def _start_worker() -> None:
    # Ctrl-C reaches every process of the terminal: the main one stops the run, and
    # ends the workers with SIGTERM, which unwinds (the trial's writers remove their
    # folders) instead of killing.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_terminate)


def simulate_dataset(
    out: str | os.PathLike[str],
    trials: int,
    *,
    seed: int = 0,
    params: SimulationParams | None = None,
    kind: str | None = None,
    workers: int = 1,
    overwrite: bool = False,
    resume: bool = False,
    on_trial: Callable[[TrialResult], None] | None = None,
    on_frame: Callable[[int], None] | None = None,
) -> list[TrialResult]:
    """Simulate trials ``0 .. trials - 1`` of ``seed`` into the dataset folder ``out``.

    While it runs, and after a run that stopped early, ``out`` holds
    :data:`INCOMPLETE_FILE`, listing the trials finished and missing; ``trials.csv`` is
    written, and that file removed, once every trial is. A trial's folders appear under
    their final names only when whole.

    Parameters
    ----------
    out : path
        The dataset folder: empty or missing, unless ``overwrite`` or ``resume``.
    trials : int
        How many trials.
    seed : int
        Trial ``i`` is drawn from ``(seed, i)``: the same whatever ``workers`` is.
    params : SimulationParams, optional
    kind : str, optional
        Make every trial this kind (one of
        :data:`~gripsight.synthetic.physics.scenario.TRIAL_KINDS`).
    workers : int
        Processes to simulate in (1: this one).
    overwrite : bool
        Write into a folder that has files, replacing trials that exist.
    resume : bool
        When ``out`` is an unfinished dataset (it holds :data:`INCOMPLETE_FILE`) of the
        same settings, keep the trials it finished and simulate the others (their
        left-over ``.partial-`` folders are removed). Other settings are refused.
    on_trial : callable, optional
        Called with each :class:`TrialResult` as it finishes (for progress); when
        resuming, first with each trial found finished.
    on_frame : callable, optional
        With ``workers == 1`` only: called with the frame number after each frame of
        the trial being made is written.

    Returns
    -------
    list of TrialResult
        In trial order.

    Raises
    ------
    InputError
        A bad argument; a folder with files (neither ``overwrite`` nor a ``resume`` of
        the same settings).
    SourceError
        A file that cannot be written. An error or interrupt during the run is raised
        again after :data:`INCOMPLETE_FILE` is written, with a note saying how far it got.
    """
    params = params if params is not None else SimulationParams()
    if trials < 1:
        raise InputError(f"trials: expected >= 1, got {trials}")
    if seed < 0:
        raise InputError(f"seed: expected >= 0, got {seed}")
    if workers < 1:
        raise InputError(f"workers: expected >= 1, got {workers}")
    if kind is not None and kind not in TRIAL_KINDS:
        raise InputError(f"kind: expected one of {list(TRIAL_KINDS)}, got {kind!r}")
    import_pybullet()  # before anything is written: say which extra is missing
    root = Path(out)
    settings = dataset_settings(trials, seed=seed, params=params, kind=kind)
    if root.exists() and not root.is_dir():
        raise InputError(f"{root}: expected a folder for the dataset, got a file")
    unfinished = read_unfinished(root) if root.is_dir() and not overwrite else None
    if unfinished is not None and resume and unfinished["settings"] != settings:
        raise InputError(
            f"{root}: an unfinished dataset of other settings ({root / INCOMPLETE_FILE}); "
            "give its settings to finish it, or pass --overwrite to start again"
        )
    if root.is_dir() and any(root.iterdir()) and not overwrite and not (resume and unfinished):
        raise InputError(
            f"{root}: expected an empty or missing folder, got one with files "
            "(pass --overwrite to write into it)"
        )
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SourceError(f"{root}: cannot create: {err.strerror or err}") from err
    specs = [
        draw_trial(seed, i, kind=kind, duration_s=params.duration_s, fps=params.fps)
        for i in range(trials)
    ]
    names = [spec.name for spec in specs]
    done: dict[int, TrialResult] = {}
    redo = overwrite
    if unfinished is not None:
        rows = unfinished.get("finished")
        seconds = {
            str(row.get("trial")): float(row.get("seconds", "nan"))
            for row in (rows if isinstance(rows, list) else [])
            if isinstance(row, dict)
        }
        for spec in specs:
            found = _finished_trial(spec, root, params, seconds.get(spec.name, math.nan))
            if found is not None:
                done[spec.index] = found
                continue
            for camera in params.cameras:  # what an earlier run left of this trial
                for left in (root / camera).glob(f"{spec.name}.partial-*"):
                    _remove_folder(left)
        # A trial with some cameras' sequences written is written again, whole.
        redo = True
    _write_unfinished(root, settings, names, done, None)
    _write_gripper_toml(root, params)
    if on_trial is not None:
        for index in sorted(done):
            on_trial(done[index])
    jobs = [(seed, i, kind, str(root), params, redo) for i in range(trials) if i not in done]

    def finished(result: TrialResult) -> None:
        done[result.spec.index] = result
        _write_unfinished(root, settings, names, done, None)
        if on_trial is not None:
            on_trial(result)

    try:
        if workers == 1 or len(jobs) <= 1:
            for job in jobs:
                finished(_simulate_one(job, on_frame))
        else:
            # Fork where there is one: the workers need nothing from this process but
            # the arguments, and a spawned worker cannot start from an interactive session.
            methods = multiprocessing.get_all_start_methods()
            context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
            with context.Pool(min(workers, len(jobs)), initializer=_start_worker) as pool:
                # Leaving the block (an error, Ctrl-C) ends the workers: terminate().
                for result in pool.imap_unordered(_simulate_one, jobs):
                    finished(result)
                # A normal end lets the workers take their stop sentinel and exit:
                # terminate() can leave a worker blocked for ever on the task queue's
                # lock, which a worker ending at the same moment held.
                pool.close()
                pool.join()
    except BaseException as err:
        stopped = "interrupted" if isinstance(err, KeyboardInterrupt) else str(err)
        try:
            _write_unfinished(root, settings, names, done, stopped)
        except SourceError as also:
            err.add_note(str(also))
        else:
            err.add_note(
                f"{root}: unfinished, {len(done)} of {trials} trials written; "
                f"{root / INCOMPLETE_FILE} lists the missing ones"
            )
        raise
    results = [done[i] for i in range(trials)]
    write_dataset_files(root, results, params)
    marker = root / INCOMPLETE_FILE
    try:
        marker.unlink()
    except OSError as err:
        raise SourceError(f"{marker}: cannot remove: {err.strerror or err}") from err
    return results
