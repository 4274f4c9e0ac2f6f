"""The PyBullet scene of one trial: a table, a two-finger parallel gripper and the object.

This is the one module that imports :mod:`pybullet` (the ``simulate`` extra). Each
:class:`GraspWorld` runs its own headless (``DIRECT``) physics server and renders with
PyBullet's CPU renderer, so any number can run side by side in separate processes.

The gripper grasps from the side: the palm is behind the object (``-x``), the fingers
point along ``+x`` and close along ``y``. It is a multibody on a fixed base with
position-controlled joints: lift (``z``) and shake (``x``) for the palm, and one prismatic
joint per finger whose motor force is the squeeze's force limit. The pads are compliant
(a contact stiffness and damping instead of PyBullet's rigid default), and friction against
the object is what holds it: whether it slips is the physics' answer to the load.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.errors import InputError
from gripsight.frames import Intrinsics
from gripsight.synthetic.physics.depth import linearise_depth_buffer
from gripsight.synthetic.physics.scenario import FINGER_FRICTION, GRAVITY_MPS2, TrialSpec
from gripsight.synthetic.physics.textures import (
    background_texture,
    make_texture,
    surface_texture,
    table_texture,
)

if TYPE_CHECKING:
    from gripsight.synthetic.physics.worlds import TrialLook, WristMount

__all__ = [
    "GraspWorld",
    "WorldState",
    "CameraView",
    "Rendered",
    "import_pybullet",
    "intrinsics_for",
    "wrist_camera_view",
    "mounted_wrist_view",
    "finger_edge_in_palm_m",
    "finger_calibration",
    "OPEN_HALF_GAP_M",
    "PHYSICS_HZ",
    "GRIPPER_RGBA",
]

#: Physics steps per second (PyBullet's default step, 1/240 s).
PHYSICS_HZ = 240.0
#: The gripper's colour (the orange that S2-style colour segmentation calibrates on).
GRIPPER_RGBA = (220 / 255, 90 / 255, 30 / 255, 1.0)
_ARM_RGBA = (0.25, 0.26, 0.28, 1.0)
#: Pad contact stiffness (N/m) and damping (N s/m): a soft rubber pad.
_PAD_STIFFNESS_N_PER_M = 3.0e3
_PAD_DAMPING_NS_PER_M = 30.0
# The gripper is the same in every trial, so one finger calibration fits a dataset.
_FINGER_THICKNESS_M = 0.012
_FINGER_HALF_HEIGHT_M = 0.016
_FINGER_LENGTH_M = 0.09
#: The compliant pad: the last ``_PAD_LENGTH_M`` of each finger's inner face.
_PAD_LENGTH_M = 0.03
#: Half the gap between the fingers' inner faces when fully open.
OPEN_HALF_GAP_M = 0.054
_PALM_HALF_M = (0.012, 0.075, 0.025)
_NEAR_M = 0.01
_FAR_M = 6.0
# Link indices of the gripper multibody.
_LIFT, _PALM, _ARM, _LEFT, _RIGHT = 0, 1, 2, 3, 4


def _quiet_import() -> Any:
    # PyBullet's C++ core prints its build time on stderr when it loads; a command's
    # stderr is for its progress and errors, so that line goes to /dev/null.
    import importlib
    import os
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no real stderr (an embedded interpreter): import as it is
        return importlib.import_module("pybullet")
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            return importlib.import_module("pybullet")
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def import_pybullet() -> Any:
    """Import pybullet, or say which extra installs it."""
    try:
        pybullet = _quiet_import()
    except ImportError as err:  # pragma: no cover - the test extra has it
        raise InputError(
            "gripsight simulate needs PyBullet: pip install 'gripsight[simulate]'"
        ) from err
    return pybullet


@dataclass(frozen=True)
class CameraView:
    """A pinhole camera for PyBullet: where it is and what it sees.

    Parameters
    ----------
    eye_m, target_m, up : (float, float, float)
        Camera position, the point it looks at, and its up direction, in the world.
    intrinsics : Intrinsics
    """

    eye_m: tuple[float, float, float]
    target_m: tuple[float, float, float]
    up: tuple[float, float, float]
    intrinsics: Intrinsics

    def project(self, points_m: NDArray[np.float64]) -> NDArray[np.float64]:
        """Pixel coordinates ``(N, 2)`` of world points ``(N, 3)``."""
        eye = np.asarray(self.eye_m)
        forward = np.asarray(self.target_m) - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, np.asarray(self.up))
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        rel = np.atleast_2d(points_m) - eye
        z = rel @ forward
        k = self.intrinsics
        u = k.cx + k.fx * (rel @ right) / z
        v = k.cy + k.fy * (rel @ down) / z
        return np.stack([u, v], axis=1)


def intrinsics_for(width: int, height: int, vertical_fov_deg: float) -> Intrinsics:
    """Pinhole intrinsics of a ``width`` x ``height`` image with the given vertical FOV."""
    f = (height / 2) / math.tan(math.radians(vertical_fov_deg) / 2)
    return Intrinsics(width=width, height=height, fx=f, fy=f, cx=width / 2, cy=height / 2)


@dataclass(frozen=True)
class WorldState:
    """What the simulation says at one instant.

    Attributes
    ----------
    time_s : float
    palm2world, object2world : ndarray, shape (4, 4)
    left_travel_m, right_travel_m : float
        How far each finger has moved in from fully open.
    max_travel_m : float
        Travel at which a finger reaches the middle (closure 1).
    left_contact, right_contact : bool
        Each finger touches the object.
    """

    time_s: float
    palm2world: NDArray[np.float64]
    object2world: NDArray[np.float64]
    left_travel_m: float
    right_travel_m: float
    max_travel_m: float
    left_contact: bool
    right_contact: bool

    @property
    def closures(self) -> tuple[float, float]:
        """Left and right finger closure in [0, 1]."""
        return (
            float(np.clip(self.left_travel_m / self.max_travel_m, 0.0, 1.0)),
            float(np.clip(self.right_travel_m / self.max_travel_m, 0.0, 1.0)),
        )


@dataclass(frozen=True)
class Rendered:
    """One rendered view: colour, ideal depth, and which pixels show the gripper."""

    colour: NDArray[np.uint8]
    depth_m: NDArray[np.float32]
    gripper_mask: NDArray[np.bool_] | None
    object_mask: NDArray[np.bool_] | None


def _pose_matrix(position: Any, orientation: Any) -> NDArray[np.float64]:
    from scipy.spatial.transform import Rotation

    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(np.asarray(orientation, dtype=float)).as_matrix()
    out[:3, 3] = np.asarray(position, dtype=float)
    return out


def wrist_camera_view(intrinsics: Intrinsics, palm2world: NDArray[np.float64]) -> CameraView:
    """The wrist camera: fixed above the palm, looking along the fingers at the object.

    Parameters
    ----------
    intrinsics : Intrinsics
    palm2world : ndarray, shape (4, 4)
        The palm's pose.
    """
    eye = palm2world @ np.array([-0.10, 0.0, 0.095, 1.0])
    target = palm2world @ np.array([0.40, 0.0, 0.01, 1.0])
    up = palm2world[:3, 2]
    return CameraView(
        (float(eye[0]), float(eye[1]), float(eye[2])),
        (float(target[0]), float(target[1]), float(target[2])),
        (float(up[0]), float(up[1]), float(up[2])),
        intrinsics,
    )


def mounted_wrist_view(
    intrinsics: Intrinsics, palm2world: NDArray[np.float64], mount: WristMount
) -> CameraView:
    """The wrist camera of a randomised world: at ``mount``'s place on the palm, tilted
    down by ``mount.tilt_deg`` from the fingers' direction.

    Parameters
    ----------
    intrinsics : Intrinsics
        Of ``mount.vertical_fov_deg``.
    palm2world : ndarray, shape (4, 4)
    mount : WristMount
    """
    tilt = math.radians(mount.tilt_deg)
    eye = palm2world @ np.array([-mount.behind_m, mount.side_m, mount.above_m, 1.0])
    forward = palm2world[:3, :3] @ np.array([math.cos(tilt), 0.0, -math.sin(tilt)])
    up = palm2world[:3, :3] @ np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    target = eye[:3] + 0.5 * forward
    return CameraView(
        (float(eye[0]), float(eye[1]), float(eye[2])),
        (float(target[0]), float(target[1]), float(target[2])),
        (float(up[0]), float(up[1]), float(up[2])),
        intrinsics,
    )


def finger_edge_in_palm_m(
    closure: float, side: int, half_height_m: float = _FINGER_HALF_HEIGHT_M
) -> NDArray[np.float64]:
    """The top inner edge of a finger's pad, in the palm's frame, at a closure.

    Parameters
    ----------
    closure : float
        In [0, 1]: 0 open, 1 the inner faces meet in the middle.
    side : {1, -1}
        1 for the left finger (+y, the image's left in the wrist camera), -1 the right.
    half_height_m : float
        The finger's visible half height (its top edge's height above the palm's centre).
    """
    x = _PALM_HALF_M[0] + _FINGER_LENGTH_M - _PAD_LENGTH_M / 2
    y = side * OPEN_HALF_GAP_M * (1.0 - closure)
    return np.array([x, y, half_height_m])


def finger_calibration(
    intrinsics: Intrinsics,
    closures: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0),
    *,
    look: TrialLook | None = None,
) -> tuple[tuple[tuple[float, float], ...], tuple[tuple[float, float], ...]]:
    """Closure-to-pixel pairs of each finger in the wrist camera (S0 §2.2's calibration).

    The camera is fixed to the palm, so one calibration holds for a trial; in the preset
    world (``look`` None) it is the same for every trial, in worlds A and B each trial's
    camera mount, field of view and finger size give its own.

    Returns
    -------
    left, right : tuple of (closure, x_px)
        For :class:`~gripsight.config.FingerParams`.
    """
    if look is None:
        view = wrist_camera_view(intrinsics, np.eye(4))
        half_height = _FINGER_HALF_HEIGHT_M
    else:
        view = mounted_wrist_view(intrinsics, np.eye(4), look.mount)
        half_height = look.fingers.half_height_m
    out = []
    for side in (1, -1):
        points = np.array([finger_edge_in_palm_m(c, side, half_height) for c in closures])
        xs = view.project(points)[:, 0]
        out.append(tuple((float(c), round(float(x), 2)) for c, x in zip(closures, xs, strict=True)))
    return out[0], out[1]


class GraspWorld:
    """Build the scene of ``spec`` in a new headless PyBullet server; use as a context manager.

    Parameters
    ----------
    spec : TrialSpec
    look : TrialLook, optional
        A randomised world's look of the trial (None: the preset world's). It changes
        what is seen, never what collides.
    """

    def __init__(self, spec: TrialSpec, look: TrialLook | None = None) -> None:
        self.spec = spec
        self.look = look
        self._p = import_pybullet()
        p = self._p
        self._client = p.connect(p.DIRECT)
        self._textures = tempfile.TemporaryDirectory(prefix="gripsight-sim-")
        if look is None:
            self._rng = np.random.default_rng([spec.seed, spec.index, 1])
        else:
            from gripsight.synthetic.physics.worlds import WORLD_CODES, WORLD_TAG

            code = WORLD_CODES[look.world]
            self._rng = np.random.default_rng([spec.seed, spec.index, 1, WORLD_TAG, code])
        self._ghost: int | None = None
        self._time_s = 0.0
        self._steps = 0
        cid = self._client
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -GRAVITY_MPS2, physicsClientId=cid)
        p.setTimeStep(1.0 / PHYSICS_HZ, physicsClientId=cid)
        p.setPhysicsEngineParameter(
            numSolverIterations=50, deterministicOverlappingPairs=1, physicsClientId=cid
        )
        self._build_room()
        self._build_object()
        self._build_gripper()
        self._build_distractors()

    # -- building -------------------------------------------------------------------

    def _call(self, name: str, *args: Any, **kwargs: Any) -> Any:
        return getattr(self._p, name)(*args, physicsClientId=self._client, **kwargs)

    def _texture(self, image: NDArray[np.uint8], name: str) -> int:
        path = Path(self._textures.name) / f"{name}.png"
        cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        return int(self._call("loadTexture", str(path)))

    def _static_box(
        self,
        half: tuple[float, float, float],
        position: tuple[float, float, float],
        rgba: tuple[float, float, float, float],
        *,
        collide: bool,
        texture: int | None = None,
    ) -> int:
        p = self._p
        visual = self._call("createVisualShape", p.GEOM_BOX, halfExtents=half, rgbaColor=rgba)
        collision = (
            self._call("createCollisionShape", p.GEOM_BOX, halfExtents=half) if collide else -1
        )
        body = int(
            self._call(
                "createMultiBody",
                baseMass=0,
                baseCollisionShapeIndex=collision,
                baseVisualShapeIndex=visual,
                basePosition=position,
            )
        )
        if texture is not None:
            self._call("changeVisualShape", body, -1, textureUniqueId=texture)
        return body

    def _grid_panel(
        self,
        half_u_m: float,
        half_v_m: float,
        centre: tuple[float, float, float],
        normal_axis: int,
        texture: int,
        *,
        cells: int = 8,
        collision: int = -1,
    ) -> int:
        """A flat textured panel split into ``cells`` x ``cells`` squares.

        PyBullet's CPU renderer visits every pixel of each triangle's screen box, clipped
        to the image, so a big surface is cheaper drawn as small squares.
        """
        p = self._p
        us = np.linspace(-half_u_m, half_u_m, cells + 1)
        vs = np.linspace(-half_v_m, half_v_m, cells + 1)
        vertices, uvs = [], []
        for j, v in enumerate(vs):
            for i, u in enumerate(us):
                point = [u, v]
                point.insert(normal_axis, 0.0)
                vertices.append(point)
                uvs.append([i / cells, j / cells])
        indices = []
        for j in range(cells):
            for i in range(cells):
                a = j * (cells + 1) + i
                b, c, d = a + 1, a + cells + 1, a + cells + 2
                indices += [a, b, d, a, d, c, a, d, b, a, c, d]  # both faces
        visual = self._call(
            "createVisualShape",
            p.GEOM_MESH,
            vertices=vertices,
            indices=indices,
            uvs=uvs,
            rgbaColor=(1, 1, 1, 1),
        )
        body = int(
            self._call(
                "createMultiBody",
                baseMass=0,
                baseCollisionShapeIndex=collision,
                baseVisualShapeIndex=visual,
                basePosition=centre,
            )
        )
        self._call("changeVisualShape", body, -1, textureUniqueId=texture)
        return body

    def _build_room(self) -> None:
        p = self._p
        rng = self._rng
        look = self.look
        # With a plinth the table is drawn lower; what the object stands on (the
        # collision) stays at z = 0 in every world.
        drop = look.room.table_drop_m if look is not None else 0.0
        # The table top is the floor of the whole room, so nothing is drawn twice under it.
        table_collision = self._call(
            "createCollisionShape",
            p.GEOM_BOX,
            halfExtents=(1.6, 1.6, 0.02),
            collisionFramePosition=(0.0, 0.0, -0.02 + drop),
        )
        if look is None:
            table_image = table_texture(rng)
        else:
            table_image = surface_texture(look.room.table_family, rng, look.room.table_rgb, 512)
        self.table = self._grid_panel(
            1.6,
            1.6,
            (0.0, 0.0, -drop),
            2,
            self._texture(table_image, "table"),
            collision=table_collision,
        )
        self._call("changeDynamics", self.table, -1, lateralFriction=0.6)
        if look is None:
            wall = self._texture(background_texture(rng), "wall")
        else:
            wall = self._texture(
                surface_texture(look.room.wall_family, rng, look.room.wall_rgb, 512), "wall"
            )
            if drop > 0:
                self._static_box(
                    (0.16, 0.16, drop / 2),
                    (0.0, 0.0, -drop / 2),
                    (*look.room.plinth_rgb, 1.0),
                    collide=False,
                    texture=self._texture(
                        surface_texture("concrete", rng, look.room.plinth_rgb, 64), "plinth"
                    ),
                )
        # Walls all round, so that no camera sees past the room (down to the table).
        for half_u, half_v, (x, y, z), axis in (
            (1.6, 0.8, (1.3, 0.0, 0.8), 0),
            (1.6, 0.8, (0.0, 1.6, 0.8), 1),
            (1.6, 0.8, (0.0, -1.6, 0.8), 1),
            (1.6, 0.8, (-1.6, 0.0, 0.8), 0),
        ):
            self._grid_panel(half_u, half_v, (x, y, z - drop), axis, wall)
        # A few still things on the far table.
        for i in range(int(rng.integers(2, 5))):
            hx, hy, hz = (float(v) for v in rng.uniform(0.02, 0.07, size=3))
            pos = (float(rng.uniform(0.55, 1.1)), float(rng.uniform(-0.6, 0.6)), hz - drop)
            r, g, b = (float(v) for v in rng.uniform(0.1, 0.9, size=3))
            self._static_box(
                (hx, hy, hz),
                pos,
                (r, g, b, 1.0),
                collide=False,
                texture=self._texture(make_texture("noise", rng, 64), f"still{i}")
                if rng.random() < 0.5
                else None,
            )

    def _build_object(self) -> None:
        p = self._p
        obj = self.spec.object
        look = self.look
        if look is not None:
            obj = replace(obj, texture=look.object_texture, rgba=look.object_rgba)
        hx, hy, hz = obj.half_extents_m
        if obj.shape == "box":
            collision = self._call("createCollisionShape", p.GEOM_BOX, halfExtents=(hx, hy, hz))
            visual = self._call(
                "createVisualShape",
                p.GEOM_BOX,
                halfExtents=(hx, hy, hz),
                rgbaColor=obj.rgba if obj.texture is None else (1, 1, 1, 1),
            )
        else:
            collision = self._call(
                "createCollisionShape", p.GEOM_CYLINDER, radius=hx, height=2 * hz
            )
            visual = self._call(
                "createVisualShape",
                p.GEOM_CYLINDER,
                radius=hx,
                length=2 * hz,
                rgbaColor=obj.rgba if obj.texture is None else (1, 1, 1, 1),
            )
        transparent = look is not None and look.transparent is not None
        if transparent:
            # A body without a visual shape is drawn as its collision shape: a speck
            # inside it draws nothing seen.
            hidden_visual = self._call("createVisualShape", p.GEOM_SPHERE, radius=1e-5)
        self.object = int(
            self._call(
                "createMultiBody",
                baseMass=obj.mass_kg,
                baseCollisionShapeIndex=collision,
                baseVisualShapeIndex=hidden_visual if transparent else visual,
                basePosition=(0.0, 0.0, hz + 1e-4),
            )
        )
        if transparent:
            # A transparent object is drawn as a visual-only copy that follows it, so that
            # a frame can also be rendered without it (what is seen through it).
            self._ghost = int(
                self._call(
                    "createMultiBody",
                    baseMass=0,
                    baseCollisionShapeIndex=-1,
                    baseVisualShapeIndex=visual,
                    basePosition=(0.0, 0.0, hz + 1e-4),
                )
            )
        self._call(
            "changeDynamics",
            self.object,
            -1,
            lateralFriction=obj.friction,
            spinningFriction=0.001,
            rollingFriction=0.0,
        )
        if obj.texture is not None:
            image = make_texture(obj.texture, self._rng, 256)
            tint = np.asarray(obj.rgba[:3]) * 0.5 + 0.5
            image = np.clip(image * tint, 0, 255).astype(np.uint8)
            self._call(
                "changeVisualShape", self.object, -1, textureUniqueId=self._texture(image, "object")
            )

    @property
    def object_body(self) -> int:
        """The body that draws the object (its visual copy when transparent)."""
        return self._ghost if self._ghost is not None else self.object

    def _build_gripper(self) -> None:
        p = self._p
        spec = self.spec
        hz = spec.object.half_extents_m[2]
        # The object is at the origin. The pads grip at its centre, moved along its long
        # axis by the grasp offset; the palm sits behind it.
        if spec.object.lying:
            grip_x, grip_z = -spec.grasp_offset_m, hz
        else:
            grip_x, grip_z = 0.0, hz + spec.grasp_offset_m
        grip_z = float(
            np.clip(grip_z, _FINGER_HALF_HEIGHT_M + 0.004, 2 * hz - _FINGER_HALF_HEIGHT_M)
        )
        pad_in_palm_x = _PALM_HALF_M[0] + _FINGER_LENGTH_M - _PAD_LENGTH_M / 2
        palm_x = grip_x - pad_in_palm_x
        self.max_travel_m = OPEN_HALF_GAP_M
        self.palm_start_m = np.array([palm_x, 0.0, grip_z])
        look = self.look
        colour = GRIPPER_RGBA if look is None else look.fingers.rgba
        thickness = _FINGER_THICKNESS_M if look is None else look.fingers.thickness_m
        half_height = _FINGER_HALF_HEIGHT_M if look is None else look.fingers.half_height_m
        finger_half = (_FINGER_LENGTH_M / 2, thickness / 2, half_height)
        # A finger drawn thicker or thinner keeps its inner face (the pad) in place.
        outward = (thickness - _FINGER_THICKNESS_M) / 2
        pad_half = (_PAD_LENGTH_M / 2, _FINGER_THICKNESS_M / 2, _FINGER_HALF_HEIGHT_M)
        finger_centre_x = _PALM_HALF_M[0] + _FINGER_LENGTH_M / 2
        finger_y = OPEN_HALF_GAP_M + _FINGER_THICKNESS_M / 2
        palm_half = _PALM_HALF_M
        arm_len = 0.5
        # Only the pad collides: a finger's collision box is its tip, its look the whole.
        pad_shape = self._call(
            "createCollisionShape",
            p.GEOM_BOX,
            halfExtents=pad_half,
            collisionFramePosition=(_FINGER_LENGTH_M / 2 - _PAD_LENGTH_M / 2, 0.0, 0.0),
        )
        shapes = {
            "palm": (
                self._call("createCollisionShape", p.GEOM_BOX, halfExtents=palm_half),
                self._call(
                    "createVisualShape", p.GEOM_BOX, halfExtents=palm_half, rgbaColor=colour
                ),
            ),
            "finger": (
                pad_shape,
                self._call(
                    "createVisualShape", p.GEOM_BOX, halfExtents=finger_half, rgbaColor=colour
                )
                if look is None
                else self._call(
                    "createVisualShape",
                    p.GEOM_BOX,
                    halfExtents=finger_half,
                    rgbaColor=colour,
                    visualFramePosition=(0.0, outward, 0.0),
                ),
            ),
            "right": (
                pad_shape,
                self._call(
                    "createVisualShape",
                    p.GEOM_BOX,
                    halfExtents=finger_half,
                    rgbaColor=colour,
                    visualFramePosition=(0.0, -outward, 0.0),
                )
                if look is not None
                else -1,
            ),
            "arm": (
                -1,
                self._call(
                    "createVisualShape",
                    p.GEOM_BOX,
                    halfExtents=(arm_len / 2, 0.028, 0.028),
                    rgbaColor=_ARM_RGBA,
                ),
            ),
        }
        # The arm leaves the palm backwards and upwards, towards the robot (and its head).
        arm_pitch = math.radians(-30.0)
        arm_centre = (
            -palm_half[0] - arm_len / 2 * math.cos(arm_pitch),
            0.0,
            -arm_len / 2 * math.sin(arm_pitch),
        )
        arm_quat = self._call("getQuaternionFromEuler", (0.0, arm_pitch, 0.0))
        identity = (0.0, 0.0, 0.0, 1.0)
        self.gripper = int(
            self._call(
                "createMultiBody",
                baseMass=0,
                baseCollisionShapeIndex=-1,
                baseVisualShapeIndex=-1,
                basePosition=tuple(self.palm_start_m),
                linkMasses=[0.5, 0.4, 0.01, 0.05, 0.05],
                linkCollisionShapeIndices=[
                    -1,
                    shapes["palm"][0],
                    -1,
                    shapes["finger"][0],
                    shapes["finger"][0],
                ],
                linkVisualShapeIndices=[
                    -1,
                    shapes["palm"][1],
                    shapes["arm"][1],
                    shapes["finger"][1],
                    shapes["right"][1] if look is not None else shapes["finger"][1],
                ],
                linkPositions=[
                    (0, 0, 0),
                    (0, 0, 0),
                    arm_centre,
                    (finger_centre_x, finger_y, 0),
                    (finger_centre_x, -finger_y, 0),
                ],
                linkOrientations=[identity, identity, arm_quat, identity, identity],
                linkInertialFramePositions=[(0, 0, 0)] * 5,
                linkInertialFrameOrientations=[identity] * 5,
                linkParentIndices=[0, 1, 2, 2, 2],
                linkJointTypes=[
                    p.JOINT_PRISMATIC,
                    p.JOINT_PRISMATIC,
                    p.JOINT_FIXED,
                    p.JOINT_PRISMATIC,
                    p.JOINT_PRISMATIC,
                ],
                linkJointAxis=[(0, 0, 1), (1, 0, 0), (0, 0, 0), (0, -1, 0), (0, 1, 0)],
            )
        )
        # linkParentIndices are 1-based (0 = the base): lift <- base, palm <- lift, the arm
        # and fingers <- palm.
        for link in range(5):
            self._call(
                "changeDynamics",
                self.gripper,
                link,
                linearDamping=0.0,
                angularDamping=0.0,
                jointDamping=0.0,
            )
        for link in (_LEFT, _RIGHT):
            self._call(
                "changeDynamics",
                self.gripper,
                link,
                lateralFriction=FINGER_FRICTION,
                spinningFriction=0.002,
                contactStiffness=_PAD_STIFFNESS_N_PER_M,
                contactDamping=_PAD_DAMPING_NS_PER_M,
            )
        for link in range(-1, 5):
            self._call("setCollisionFilterPair", self.gripper, self.table, link, -1, 0)

    def _build_distractors(self) -> None:
        self._distractors: list[tuple[int, Any]] = []
        distractors = self.spec.distractors if self.look is None else self.look.distractors
        drop = self.look.room.table_drop_m if self.look is not None else 0.0
        for i, d in enumerate(distractors):
            if d.kind == "background" and drop > 0:  # on the lowered table
                d = replace(
                    d,
                    start_m=(d.start_m[0], d.start_m[1], d.start_m[2] - drop),
                    end_m=(d.end_m[0], d.end_m[1], d.end_m[2] - drop),
                )
            texture = None
            if d.kind == "background" and self._rng.random() < 0.5:
                texture = self._texture(make_texture("stripes", self._rng, 64), f"moving{i}")
            body = self._static_box(
                d.half_extents_m, d.position_m(0.0), d.rgba, collide=False, texture=texture
            )
            self._distractors.append((body, d))

    # -- stepping -------------------------------------------------------------------

    def _command(self, time_s: float) -> None:
        p = self._p
        spec = self.spec
        dt = 1.0 / PHYSICS_HZ
        lift = spec.lift_height_at(time_s)
        lift_v = (spec.lift_height_at(time_s + dt) - lift) / dt
        shake = spec.shake_at(time_s)
        shake_v = (spec.shake_at(time_s + dt) - shake) / dt
        self._call(
            "setJointMotorControl2",
            self.gripper,
            _LIFT,
            p.POSITION_CONTROL,
            targetPosition=lift,
            targetVelocity=lift_v,
            force=2000.0,
            positionGain=0.8,
            velocityGain=1.0,
        )
        self._call(
            "setJointMotorControl2",
            self.gripper,
            _PALM,
            p.POSITION_CONTROL,
            targetPosition=shake,
            targetVelocity=shake_v,
            force=2000.0,
            positionGain=0.8,
            velocityGain=1.0,
        )
        # The fingers are driven towards the middle and stall on the object: the motor's
        # force limit is the squeeze.
        speed = (OPEN_HALF_GAP_M - self.spec.object.half_extents_m[1] + 0.004) / spec.close_s
        force = spec.grip_force_at(time_s)
        for link in (_LEFT, _RIGHT):
            self._call(
                "setJointMotorControl2",
                self.gripper,
                link,
                p.POSITION_CONTROL,
                targetPosition=self.max_travel_m,
                force=force,
                maxVelocity=speed * 1.2,
                positionGain=0.3,
                velocityGain=1.0,
            )

    def step_to(self, time_s: float) -> None:
        """Run the physics until ``time_s`` (moving the distractors on the way)."""
        while self._steps / PHYSICS_HZ < time_s - 1e-9:
            self._command(self._steps / PHYSICS_HZ)
            self._call("stepSimulation")
            self._steps += 1
        self._time_s = self._steps / PHYSICS_HZ
        for body, d in self._distractors:
            self._call(
                "resetBasePositionAndOrientation", body, d.position_m(self._time_s), (0, 0, 0, 1)
            )
        if self._ghost is not None:
            position, orientation = self._call("getBasePositionAndOrientation", self.object)
            self._call("resetBasePositionAndOrientation", self._ghost, position, orientation)

    def state(self) -> WorldState:
        """The poses, finger travel and finger contacts now."""
        palm = self._call("getLinkState", self.gripper, _PALM, computeForwardKinematics=1)
        obj = self._call("getBasePositionAndOrientation", self.object)
        left = self._call("getJointState", self.gripper, _LEFT)[0]
        right = self._call("getJointState", self.gripper, _RIGHT)[0]

        def touching(link: int) -> bool:
            return len(self._call("getContactPoints", self.gripper, self.object, link, -1)) > 0

        return WorldState(
            time_s=self._time_s,
            palm2world=_pose_matrix(palm[4], palm[5]),
            object2world=_pose_matrix(obj[0], obj[1]),
            left_travel_m=float(left),
            right_travel_m=float(right),
            max_travel_m=float(self.max_travel_m),
            left_contact=touching(_LEFT),
            right_contact=touching(_RIGHT),
        )

    # -- cameras --------------------------------------------------------------------

    def wrist_view(self, intrinsics: Intrinsics, palm2world: NDArray[np.float64]) -> CameraView:
        """The wrist camera at the palm pose ``palm2world`` (see :func:`wrist_camera_view`,
        and :func:`mounted_wrist_view` for a randomised world's)."""
        if self.look is not None:
            return mounted_wrist_view(intrinsics, palm2world, self.look.mount)
        return wrist_camera_view(intrinsics, palm2world)

    def head_view(self, intrinsics: Intrinsics) -> CameraView:
        """The head camera: fixed, behind and above the robot's hand, looking at the grasp
        (in worlds A and B where the trial's look puts it)."""
        start = self.palm_start_m
        if self.look is not None:
            head = self.look.head
            drop = self.look.room.table_drop_m  # heights are above the drawn table
            ex, ey, ez = head.eye_m
            tx, ty, tz = head.target_m
            return CameraView(
                (float(start[0] + ex), float(start[1] + ey), ez - drop),
                (float(start[0] + tx), ty, tz),
                (0.0, 0.0, 1.0),
                intrinsics,
            )
        eye = (start[0] - 0.48, start[1] - 0.18, 0.52)
        target = (start[0] + 0.12, 0.0, 0.08)
        return CameraView(eye, target, (0.0, 0.0, 1.0), intrinsics)

    def render(
        self,
        view: CameraView,
        *,
        light: float = 1.0,
        masks: bool = False,
        without_object: bool = False,
    ) -> Rendered:
        """Render ``view`` with PyBullet's CPU renderer.

        Parameters
        ----------
        view : CameraView
        light : float
            Light level (1 = normal); it also turns the light a little as it dims.
        masks : bool
            Also return which pixels show the gripper and the object.
        without_object : bool
            Leave a transparent object out (what is seen through it).
        """
        p = self._p
        k = view.intrinsics
        vfov = math.degrees(2 * math.atan((k.height / 2) / k.fy))
        view_matrix = self._call("computeViewMatrix", view.eye_m, view.target_m, view.up)
        projection = self._call(
            "computeProjectionMatrixFOV", vfov, k.width / k.height, _NEAR_M, _FAR_M
        )
        turn = (1.0 - light) * 2.0
        direction = (math.cos(turn) * -0.5, 0.6 + math.sin(turn), 1.0)
        flags = p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX if masks else p.ER_NO_SEGMENTATION_MASK
        hidden = without_object and self._ghost is not None
        if hidden:
            position, orientation = self._call("getBasePositionAndOrientation", self.object)
            self._call("resetBasePositionAndOrientation", self._ghost, (0, 0, -50.0), orientation)
        _, _, rgba, depth, seg = self._call(
            "getCameraImage",
            k.width,
            k.height,
            view_matrix,
            projection,
            lightDirection=direction,
            lightColor=(1.0, 1.0, 1.0),
            lightDistance=3.0,
            shadow=0,
            lightAmbientCoeff=0.55 * light,
            lightDiffuseCoeff=0.45 * light,
            lightSpecularCoeff=0.05,
            renderer=p.ER_TINY_RENDERER,
            flags=flags,
        )
        if hidden:
            self._call("resetBasePositionAndOrientation", self._ghost, position, orientation)
        colour = np.reshape(np.asarray(rgba, dtype=np.uint8), (k.height, k.width, 4))[..., :3]
        depth_m = linearise_depth_buffer(
            np.reshape(np.asarray(depth, dtype=np.float32), (k.height, k.width)), _NEAR_M, _FAR_M
        )
        gripper_mask = object_mask = None
        if masks:
            seg_arr = np.reshape(np.asarray(seg, dtype=np.int64), (k.height, k.width))
            body = seg_arr & ((1 << 24) - 1)
            link = (seg_arr >> 24) - 1
            gripper_mask = (
                (body == self.gripper) & np.isin(link, (_PALM, _LEFT, _RIGHT)) & (seg_arr >= 0)
            )
            object_mask = (body == self.object_body) & (seg_arr >= 0)
        return Rendered(np.ascontiguousarray(colour), depth_m, gripper_mask, object_mask)

    def close(self) -> None:
        """Shut the physics server down and remove the texture files."""
        if self._client is not None:
            try:
                self._p.disconnect(physicsClientId=self._client)
            finally:
                self._client = None
                self._textures.cleanup()

    def __enter__(self) -> GraspWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
