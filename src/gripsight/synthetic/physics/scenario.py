"""What one simulated grasp trial is: the object, the squeeze, the lift and what goes on
around it, drawn from a seed.

A trial is drawn from ``numpy.random.default_rng([seed, index])``, so trial ``index`` of a
dataset is the same whichever process makes it and in whatever order. The *kind* of a
trial only sets up the physics (a grip force against the load, a shake, a loosened
squeeze); whether the object then slips is decided by the simulation, and the labels are
read from it (:mod:`gripsight.synthetic.physics.labels`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from gripsight.errors import InputError
from gripsight.synthetic.physics.textures import TEXTURE_KINDS, plain_colour

__all__ = [
    "TrialKind",
    "TRIAL_KINDS",
    "ObjectSpec",
    "DistractorSpec",
    "TrialSpec",
    "draw_trial",
    "draw_distractors",
    "WORLD_NAMES",
    "GRAVITY_MPS2",
    "FINGER_FRICTION",
]

TrialKind = Literal["stable", "slow-slip", "drop", "rotate", "shake", "regrasp"]
#: Every kind, and how often :func:`draw_trial` picks each (held trials are about half).
TRIAL_KINDS: dict[str, float] = {
    "stable": 0.45,
    "slow-slip": 0.11,
    "drop": 0.11,
    "rotate": 0.11,
    "shake": 0.11,
    "regrasp": 0.11,
}
#: The looks a dataset can be drawn in: ``preset`` (one fixed camera, gripper look and
#: depth model) and the two randomised worlds of
#: :mod:`~gripsight.synthetic.physics.worlds`.
WORLD_NAMES: tuple[str, ...] = ("preset", "A", "B")
GRAVITY_MPS2 = 9.81
#: Friction coefficient of the finger pads; PyBullet multiplies it with the object's.
FINGER_FRICTION = 1.0

ObjectShape = Literal["box", "cylinder"]


@dataclass(frozen=True)
class ObjectSpec:
    """The grasped object.

    Parameters
    ----------
    shape : {"box", "cylinder"}
        A box, or a cylinder standing on its end (lying along x for ``lying``).
    half_extents_m : (float, float, float)
        Half sizes along x (away from the gripper), y (between the fingers) and z (up);
        for a cylinder, x = y = radius and z = half its height.
    mass_kg : float
    friction : float
        Coulomb friction coefficient of its surface (against the pads: times
        :data:`FINGER_FRICTION`).
    lying : bool
        Lying on the table, long side along x (the rotation trials grasp it off centre).
    texture : str or None
        One of :data:`~gripsight.synthetic.physics.textures.TEXTURE_KINDS`, or None for a plain
        colour.
    rgba : (float, float, float, float)
        Its colour (plain objects), or the tint of its texture.
    """

    shape: ObjectShape
    half_extents_m: tuple[float, float, float]
    mass_kg: float
    friction: float
    lying: bool = False
    texture: str | None = None
    rgba: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)

    @property
    def name(self) -> str:
        """A short description, such as ``textured box 0.21 kg``."""
        look = f"{self.texture}-textured" if self.texture else "plain"
        return f"{look} {'lying ' if self.lying else ''}{self.shape} {self.mass_kg:.2f} kg"


@dataclass(frozen=True)
class DistractorSpec:
    """A visual-only object that moves through the scene on a straight line.

    Parameters
    ----------
    kind : {"background", "occluder"}
        A box moving behind the grasp, or a bar passing between the camera and the object.
    start_m, end_m : (float, float, float)
        Where it is at ``start_s`` and at ``end_s`` (it rests at either end outside).
    start_s, end_s : float
    half_extents_m : (float, float, float)
    rgba : (float, float, float, float)
    """

    kind: Literal["background", "occluder"]
    start_m: tuple[float, float, float]
    end_m: tuple[float, float, float]
    start_s: float
    end_s: float
    half_extents_m: tuple[float, float, float]
    rgba: tuple[float, float, float, float]

    def position_m(self, time_s: float) -> tuple[float, float, float]:
        """Where it is at ``time_s``."""
        span = max(self.end_s - self.start_s, 1e-9)
        u = min(max((time_s - self.start_s) / span, 0.0), 1.0)
        start, end = np.asarray(self.start_m), np.asarray(self.end_m)
        x, y, z = (start + u * (end - start)).tolist()
        return (x, y, z)


@dataclass(frozen=True)
class TrialSpec:
    """Everything that defines one simulated trial.

    Times are from the start of the trial. The fingers close from ``0`` to
    ``close_s``; the palm is lifted from ``lift_start_s`` with ``lift_acceleration_mps2``
    up to ``lift_speed_mps``, braked at the same rate, to ``lift_height_m``.

    Parameters
    ----------
    seed, index : int
        The dataset seed and the trial number it was drawn with.
    kind : str
        One of :data:`TRIAL_KINDS`: what the physics was set up for.
    object : ObjectSpec
    grip_force_n : float
        The force limit of each finger's squeeze.
    grasp_offset_m : float
        Where the pads grip along the object's x (lying) or z (standing) from its centre.
    duration_s, fps : float
    close_s, lift_start_s : float
    lift_acceleration_mps2, lift_speed_mps, lift_height_m : float
    shake_amplitude_m, shake_hz, shake_start_s : float
        A side-to-side shake of the palm along x after the lift (0 amplitude: none).
    loosen_start_s, loosen_s, loosen_force_n : float
        Regrasp: the squeeze drops to ``loosen_force_n`` for ``loosen_s`` (0: never).
    distractors : tuple of DistractorSpec
    light_change : float
        Fraction by which the light dims (and turns) between ``light_change_s`` and
        ``light_change_s + 0.3``; 0: constant lighting.
    light_change_s : float
    """

    seed: int
    index: int
    kind: str
    object: ObjectSpec
    grip_force_n: float
    grasp_offset_m: float = 0.0
    duration_s: float = 3.0
    fps: float = 30.0
    close_s: float = 0.5
    lift_start_s: float = 0.8
    lift_acceleration_mps2: float = 2.0
    lift_speed_mps: float = 0.15
    lift_height_m: float = 0.12
    shake_amplitude_m: float = 0.0
    shake_hz: float = 3.0
    shake_start_s: float = 1.9
    loosen_start_s: float = 0.0
    loosen_s: float = 0.0
    loosen_force_n: float = 0.0
    distractors: tuple[DistractorSpec, ...] = field(default_factory=tuple)
    light_change: float = 0.0
    light_change_s: float = 1.5

    @property
    def frames(self) -> int:
        """Number of camera frames."""
        return int(round(self.duration_s * self.fps))

    @property
    def name(self) -> str:
        """The trial's folder name, ``trial-0007``."""
        return f"trial-{self.index:04d}"

    def lift_height_at(self, time_s: float) -> float:
        """Commanded palm height above its start at ``time_s`` (trapezoidal speed)."""
        t = time_s - self.lift_start_s
        if t <= 0:
            return 0.0
        a, v, h = self.lift_acceleration_mps2, self.lift_speed_mps, self.lift_height_m
        # Accelerate to v (or less if the height is short), cruise, brake at a.
        t_acc = v / a
        d_acc = 0.5 * a * t_acc**2
        if 2 * d_acc > h:
            t_acc = math.sqrt(h / a)
            v = a * t_acc
            d_acc = h / 2
        t_cruise = (h - 2 * d_acc) / v
        if t < t_acc:
            return 0.5 * a * t**2
        if t < t_acc + t_cruise:
            return d_acc + v * (t - t_acc)
        t_brake = t - t_acc - t_cruise
        if t_brake < t_acc:
            return h - 0.5 * a * (t_acc - t_brake) ** 2
        return h

    def shake_at(self, time_s: float) -> float:
        """Commanded palm offset along x at ``time_s`` (a sine, faded in and out)."""
        if self.shake_amplitude_m <= 0 or time_s < self.shake_start_s:
            return 0.0
        t = time_s - self.shake_start_s
        cycles = 3.0
        end = cycles / self.shake_hz
        if t > end:
            return 0.0
        return self.shake_amplitude_m * math.sin(2 * math.pi * self.shake_hz * t)

    def grip_force_at(self, time_s: float) -> float:
        """The squeeze's force limit at ``time_s``."""
        if (
            self.loosen_s > 0
            and self.loosen_start_s <= time_s < self.loosen_start_s + self.loosen_s
        ):
            return self.loosen_force_n
        return self.grip_force_n

    def light_at(self, time_s: float) -> float:
        """Light level at ``time_s``: 1, dimming to ``1 - light_change``."""
        if self.light_change <= 0:
            return 1.0
        u = min(max((time_s - self.light_change_s) / 0.3, 0.0), 1.0)
        return 1.0 - self.light_change * u


def _between(rng: np.random.Generator, low: float, high: float) -> float:
    """Uniform in [low, high]; ``low`` when the range is empty (a short trial)."""
    return float(rng.uniform(low, high)) if high > low else float(low)


def _pick(rng: np.random.Generator, weights: dict[str, float]) -> str:
    names = list(weights)
    p = np.asarray([weights[n] for n in names], dtype=float)
    return str(names[int(rng.choice(len(names), p=p / p.sum()))])


def _draw_object(rng: np.random.Generator, kind: str) -> ObjectSpec:
    textured = bool(rng.random() < 0.5)
    texture = str(rng.choice(TEXTURE_KINDS)) if textured else None
    rgba = plain_colour(rng)
    friction = float(rng.uniform(0.4, 0.9))
    if kind == "rotate":
        # A bar lying along x, gripped off its centre so that gravity turns it.
        half = (
            float(rng.uniform(0.07, 0.10)),
            float(rng.uniform(0.018, 0.025)),
            float(rng.uniform(0.018, 0.025)),
        )
        shape: ObjectShape = "box"
        density = float(rng.uniform(500, 900))
        mass = density * 8 * half[0] * half[1] * half[2]
        return ObjectSpec(shape, half, mass, friction, lying=True, texture=texture, rgba=rgba)
    shape = "box" if rng.random() < 0.5 else "cylinder"
    if shape == "box":
        half = (
            float(rng.uniform(0.02, 0.04)),
            float(rng.uniform(0.02, 0.035)),
            float(rng.uniform(0.035, 0.07)),
        )
    else:
        radius = float(rng.uniform(0.02, 0.035))
        half = (radius, radius, float(rng.uniform(0.035, 0.07)))
    mass = float(rng.uniform(0.05, 0.5))
    return ObjectSpec(shape, half, mass, friction, texture=texture, rgba=rgba)


def draw_distractors(rng: np.random.Generator, duration_s: float) -> tuple[DistractorSpec, ...]:
    """Up to two boxes moving behind the grasp, and in a quarter of trials a bar passing
    in front of the cameras, drawn from ``rng``."""
    out: list[DistractorSpec] = []
    for _ in range(int(rng.integers(0, 3))):
        # A box sliding across the far table, behind the grasp.
        x = float(rng.uniform(0.5, 0.9))
        y0 = float(rng.uniform(-0.5, -0.2)) * (1 if rng.random() < 0.5 else -1)
        z = float(rng.uniform(0.03, 0.15))
        start = float(rng.uniform(0.0, duration_s * 0.5))
        out.append(
            DistractorSpec(
                "background",
                (x, y0, z),
                (x + float(rng.uniform(-0.1, 0.1)), -y0, z),
                start,
                start + float(rng.uniform(1.0, 2.5)),
                (
                    float(rng.uniform(0.03, 0.08)),
                    float(rng.uniform(0.03, 0.08)),
                    float(rng.uniform(0.03, 0.08)),
                ),
                plain_colour(rng),
            )
        )
    if rng.random() < 0.25:
        # A bar passing between the cameras and the object (a hand, a tool).
        start = _between(rng, 0.9, duration_s - 0.8)
        side = 1.0 if rng.random() < 0.5 else -1.0
        out.append(
            DistractorSpec(
                "occluder",
                (-0.02, 0.35 * side, 0.12),
                (-0.02, -0.35 * side, 0.12),
                start,
                start + float(rng.uniform(0.4, 0.8)),
                (0.015, 0.015, 0.25),
                plain_colour(rng),
            )
        )
    return tuple(out)


def draw_trial(
    seed: int,
    index: int,
    *,
    kind: str | None = None,
    duration_s: float = 3.0,
    fps: float = 30.0,
) -> TrialSpec:
    """Draw trial ``index`` of the dataset with ``seed``.

    Parameters
    ----------
    seed, index : int
        Non-negative; the trial is drawn from ``default_rng([seed, index])``.
    kind : str, optional
        Force one of :data:`TRIAL_KINDS` (default: drawn with its weight).
    duration_s, fps : float
        Length of the trial and the cameras' frame rate.

    Returns
    -------
    TrialSpec
    """
    if seed < 0 or index < 0:
        raise InputError(f"seed, index: expected >= 0, got {seed}, {index}")
    if kind is not None and kind not in TRIAL_KINDS:
        raise InputError(f"kind: expected one of {list(TRIAL_KINDS)}, got {kind!r}")
    if duration_s < 2.0:
        raise InputError(f"duration_s: expected >= 2.0 (close, lift and hold), got {duration_s}")
    if fps <= 0:
        raise InputError(f"fps: expected > 0, got {fps}")
    rng = np.random.default_rng([seed, index])
    kind = kind if kind is not None else _pick(rng, TRIAL_KINDS)
    obj = _draw_object(rng, kind)
    mu = obj.friction * FINGER_FRICTION
    lift_acc = float(rng.uniform(1.0, 6.0))
    weight = obj.mass_kg * GRAVITY_MPS2

    def force_for(load_n: float, ratio: float) -> float:
        # Two pads, each with friction mu: they hold up to 2 mu F.
        return ratio * load_n / (2 * mu)

    spec: dict[str, object] = {}
    grasp_offset = 0.0
    if kind == "stable":
        # Grip well above the heaviest load: the lift, and a gentle shake in some.
        shake = float(rng.uniform(0.005, 0.015)) if rng.random() < 0.4 else 0.0
        shake_hz = float(rng.uniform(1.5, 3.0))
        side_acc = shake * (2 * math.pi * shake_hz) ** 2
        load = obj.mass_kg * math.hypot(GRAVITY_MPS2 + lift_acc, side_acc)
        force = force_for(load, float(rng.uniform(2.0, 3.5)))
        spec.update(shake_amplitude_m=shake, shake_hz=shake_hz)
        grasp_offset = float(rng.uniform(-0.3, 0.3)) * obj.half_extents_m[2]
    elif kind == "slow-slip":
        # Holds the weight but not the weight and the lift's acceleration: it slides
        # while the palm speeds up, and stops (or creeps) once it cruises.
        lift_acc = float(rng.uniform(3.0, 6.0))
        force = force_for(weight, float(rng.uniform(1.08, 1.3)))
    elif kind == "drop":
        force = force_for(weight, float(rng.uniform(0.2, 0.7)))
    elif kind == "rotate":
        # Enough squeeze for the weight, gripped off centre: the torque turns it.
        grasp_offset = float(rng.uniform(0.45, 0.7)) * obj.half_extents_m[0]
        force = force_for(weight, float(rng.uniform(1.5, 2.5)))
    elif kind == "shake":
        # Holds while still, not when shaken hard: it slips at the peaks (stick-slip).
        shake = float(rng.uniform(0.015, 0.03))
        shake_hz = float(rng.uniform(2.5, 4.0))
        force = force_for(weight, float(rng.uniform(1.2, 1.6)))
        spec.update(shake_amplitude_m=shake, shake_hz=shake_hz)
    else:  # regrasp
        force = force_for(weight * (1 + lift_acc / GRAVITY_MPS2), float(rng.uniform(2.0, 3.0)))
        loosen_start = _between(rng, 1.3, duration_s - 0.6)
        spec.update(
            loosen_start_s=loosen_start,
            loosen_s=float(rng.uniform(0.08, 0.2)),
            loosen_force_n=force_for(weight, float(rng.uniform(0.6, 0.95))),
        )
    distractors = draw_distractors(rng, duration_s)
    light = float(rng.uniform(0.2, 0.5)) if rng.random() < 0.25 else 0.0
    return TrialSpec(
        seed=seed,
        index=index,
        kind=kind,
        object=obj,
        grip_force_n=float(force),
        grasp_offset_m=float(grasp_offset),
        duration_s=duration_s,
        fps=fps,
        close_s=float(rng.uniform(0.35, 0.55)),
        lift_start_s=float(rng.uniform(0.7, 0.9)),
        lift_acceleration_mps2=lift_acc,
        lift_speed_mps=float(rng.uniform(0.1, 0.25)),
        lift_height_m=float(rng.uniform(0.08, 0.15)),
        shake_start_s=_between(rng, 1.3, min(1.9, duration_s - 0.7)),
        distractors=distractors,
        light_change=light,
        light_change_s=_between(rng, 1.0, duration_s - 0.5),
        **spec,  # type: ignore[arg-type]
    )
