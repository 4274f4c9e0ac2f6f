"""Run simulated trials and write them as a labelled dataset in the sequence format.

Each trial is simulated twice from the same start: once for the physics alone (about a
twentieth of a second), which gives the labels, and once more to render the cameras
frame by frame and write them. PyBullet is deterministic, so the second run repeats the
first exactly; :func:`simulate_trial` checks that it does.

Layout written (``CAMERA`` is ``wrist`` or ``head``)::

    OUT/
      gripper.toml            the wrist camera's finger calibration (S0 §2.2), for --config
      trials.csv              one row per trial: kind, labels, how far the object moved
      CAMERA/trial-0000/      a sequence (docs/sequence-format.md) with, besides,
        object_pose.csv       the object's pose in the palm at every frame
        simulation.json       everything the trial was drawn with, and its labels
        calibration/          head camera: gripper images and masks (S2's calibration)
"""

from __future__ import annotations

import csv
import io
import json
import math
import multiprocessing
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gripsight.errors import InputError, SourceError
from gripsight.frames import Frame, GripperState, Intrinsics
from gripsight.sinks.sequence import SequenceWriter, write_calibration_images
from gripsight.sources.base import ObjectInfo, SequenceLabel
from gripsight.synthetic.physics.depth import DepthSensorParams, apply_depth_model
from gripsight.synthetic.physics.labels import LabelParams, TrialLabels, label_trial
from gripsight.synthetic.physics.scenario import TRIAL_KINDS, TrialSpec, draw_trial
from gripsight.synthetic.physics.world import (
    GraspWorld,
    WorldState,
    finger_calibration,
    import_pybullet,
    intrinsics_for,
)

__all__ = [
    "CameraName",
    "CAMERA_NAMES",
    "SimulationParams",
    "TrialResult",
    "simulate_trial",
    "simulate_dataset",
    "write_dataset_files",
    "TRIALS_CSV_COLUMNS",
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

    def __post_init__(self) -> None:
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
    """

    slip: bool
    onset_frame: int | None
    held_at_end: bool
    max_displacement_m: float
    max_rotation_deg: float
    seconds: float
    sequences: tuple[Path, ...]
    spec: TrialSpec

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
        return {
            "trial": self.name,
            "kind": self.kind,
            "slip": str(int(self.slip)),
            "onset_frame": "" if self.onset_frame is None else str(self.onset_frame),
            "held_at_end": str(int(self.held_at_end)),
            "max_displacement_mm": f"{self.max_displacement_m * 1000:.2f}",
            "max_rotation_deg": f"{self.max_rotation_deg:.2f}",
            "object": obj.name,
            "textured": str(int(obj.texture is not None)),
            "mass_kg": f"{obj.mass_kg:.3f}",
            "grip_force_n": f"{self.spec.grip_force_n:.3f}",
            "seconds": f"{self.seconds:.2f}",
        }


def _frame_times(spec: TrialSpec) -> NDArray[np.float64]:
    return np.arange(spec.frames, dtype=np.float64) / spec.fps


def _run_physics(spec: TrialSpec) -> list[WorldState]:
    with GraspWorld(spec) as world:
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
        out.write(f"{i},{t!r},{','.join(cells)}\n")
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
    states = _run_physics(spec)
    labels = _labels(spec, states, params.labels)
    times = _frame_times(spec)
    intrinsics = params.intrinsics
    label = SequenceLabel(
        slip=labels.slip, onset_frame=labels.onset_frame, held_at_end=labels.held_at_end
    )
    info = ObjectInfo(
        name=spec.object.name,
        textured=spec.object.texture is not None,
        transparent=False,
        compliant=False,
    )
    root = Path(out)
    folders = {camera: root / camera / spec.name for camera in params.cameras}
    writers = {
        camera: SequenceWriter(
            folder,
            fps=spec.fps,
            depth_scale=params.depth_scale,
            intrinsics=intrinsics,
            camera=_PLACEMENT[camera],  # type: ignore[arg-type]
            label=label,
            object=info,
            overwrite=overwrite,
        )
        for camera, folder in folders.items()
    }
    rngs = {
        camera: np.random.default_rng([spec.seed, spec.index, 2, i])
        for i, camera in enumerate(CAMERA_NAMES)
    }
    shape = (intrinsics.height, intrinsics.width, 3)
    noises = {
        camera: _ColourNoise(rngs[camera], shape, params.colour_noise_std)
        for camera in params.cameras
    }
    count = params.calibration_images
    calibration_frames = {int(round(v)) for v in np.linspace(0, spec.frames - 1, count)}
    calibration: list[tuple[NDArray[np.uint8], NDArray[np.uint8]]] = []
    try:
        with GraspWorld(spec) as world:
            head_view = world.head_view(intrinsics)
            for i, t in enumerate(times):
                world.step_to(float(t))
                state = world.state()
                if not np.allclose(state.object2world, states[i].object2world, atol=1e-9):
                    raise SourceError(
                        f"{spec.name}: the rendering run's physics differs from "
                        f"the labelling run's at frame {i}"
                    )
                left, right = state.closures
                light = spec.light_at(float(t))
                for camera, writer in writers.items():
                    rng = rngs[camera]
                    if camera == "wrist":
                        view = world.wrist_view(intrinsics, state.palm2world)
                        want_masks = False
                    else:
                        view = head_view
                        want_masks = i in calibration_frames
                    rendered = world.render(view, light=light, masks=want_masks)
                    colour = noises[camera](rendered.colour)
                    depth = apply_depth_model(rendered.depth_m, rng, params.depth)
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
    finally:
        for writer in writers.values():
            writer.close()
    seconds = time.perf_counter() - started
    result = TrialResult(
        slip=labels.slip,
        onset_frame=labels.onset_frame,
        held_at_end=labels.held_at_end,
        max_displacement_m=float(labels.displacement_m.max()),
        max_rotation_deg=float(labels.rotation_deg.max()),
        seconds=seconds,
        sequences=tuple(folders.values()),
        spec=spec,
    )
    document = {
        "generator": "gripsight simulate",
        "trial": _spec_document(spec),
        "labels": {
            "slip": labels.slip,
            "onset_frame": labels.onset_frame,
            "held_at_end": labels.held_at_end,
            "lift_frame": labels.lift_frame,
            "max_displacement_m": result.max_displacement_m,
            "max_rotation_deg": result.max_rotation_deg,
        },
        "simulation": asdict(params),
    }
    pose_text = _pose_csv(times, labels.object2palm)
    for camera, folder in folders.items():
        document["camera"] = camera
        _write_text(folder / "simulation.json", json.dumps(document, indent=2) + "\n")
        _write_text(folder / "object_pose.csv", pose_text)
        if camera == "head" and calibration:
            write_calibration_images(folder, calibration)
    return result


def write_dataset_files(
    out: str | os.PathLike[str], results: Sequence[TrialResult], params: SimulationParams
) -> None:
    """Write ``gripper.toml`` (the wrist camera's finger calibration) and ``trials.csv``."""
    root = Path(out)
    left, right = finger_calibration(params.intrinsics)

    def pairs(values: tuple[tuple[float, float], ...]) -> str:
        return "[" + ", ".join(f"[{c:g}, {x:.2f}]" for c, x in values) + "]"

    _write_text(
        root / "gripper.toml",
        (
            "# The simulated gripper's finger calibration for the wrist camera (S0 §2.2),\n"
            "# closure -> x of each finger's contact in pixels. Use it with --config:\n"
            "#   gripsight evaluate DATASET/wrist --config DATASET/gripper.toml\n"
            "[slip.fingers]\n"
            f"left_closure_to_x_px = {pairs(left)}\n"
            f"right_closure_to_x_px = {pairs(right)}\n"
        ),
    )
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(TRIALS_CSV_COLUMNS), lineterminator="\n")
    writer.writeheader()
    for result in sorted(results, key=lambda r: r.spec.index):
        writer.writerow(result.row())
    _write_text(root / "trials.csv", text.getvalue())


def _simulate_one(
    args: tuple[int, int, str | None, str, SimulationParams, bool],
    on_frame: Callable[[int], None] | None = None,
) -> TrialResult:
    seed, index, kind, out, params, overwrite = args
    spec = draw_trial(seed, index, kind=kind, duration_s=params.duration_s, fps=params.fps)
    return simulate_trial(spec, out, params, overwrite=overwrite, on_frame=on_frame)


def simulate_dataset(
    out: str | os.PathLike[str],
    trials: int,
    *,
    seed: int = 0,
    params: SimulationParams | None = None,
    kind: str | None = None,
    workers: int = 1,
    overwrite: bool = False,
    on_trial: Callable[[TrialResult], None] | None = None,
    on_frame: Callable[[int], None] | None = None,
) -> list[TrialResult]:
    """Simulate trials ``0 .. trials - 1`` of ``seed`` into the dataset folder ``out``.

    Parameters
    ----------
    out : path
        The dataset folder: empty or missing, unless ``overwrite``.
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
    on_trial : callable, optional
        Called with each :class:`TrialResult` as it finishes (for progress).
    on_frame : callable, optional
        With ``workers == 1`` only: called with the frame number after each frame of
        the trial being made is written.

    Returns
    -------
    list of TrialResult
        In trial order.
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
    if root.exists() and not root.is_dir():
        raise InputError(f"{root}: expected a folder for the dataset, got a file")
    if root.is_dir() and any(root.iterdir()) and not overwrite:
        raise InputError(
            f"{root}: expected an empty or missing folder, got one with files "
            "(pass --overwrite to write into it)"
        )
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SourceError(f"{root}: cannot create: {err.strerror or err}") from err
    jobs = [(seed, i, kind, str(root), params, overwrite) for i in range(trials)]
    results: list[TrialResult] = []
    if workers == 1:
        for job in jobs:
            result = _simulate_one(job, on_frame)
            results.append(result)
            if on_trial is not None:
                on_trial(result)
    else:
        # Fork where there is one: the workers need nothing from this process but the
        # arguments, and a spawned worker cannot start from an interactive session.
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = [pool.submit(_simulate_one, job) for job in jobs]
            for future in as_completed(futures):
                result = future.result()
                results.append(result)
                if on_trial is not None:
                    on_trial(result)
    results.sort(key=lambda r: r.spec.index)
    write_dataset_files(root, results, params)
    return results
