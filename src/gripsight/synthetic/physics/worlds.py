"""Domain randomisation: the looks of a trial in the named worlds ``A`` and ``B``.

A trial's physics (object size and mass, squeeze, lift, shake) comes from
:func:`~gripsight.synthetic.physics.scenario.draw_trial` and is the same in every world.
What a world changes is how the trial looks and how it is sensed: the wrist camera's
mount and field of view, the fingers' colour and visible size, the table (its texture,
colour and how far below the object's support it lies), the walls, the object's texture
and colour or its transparency, the light, the moving distractors and the depth sensor.

The two worlds share the physics and the trial kinds and draw their looks from disjoint
families: thresholds chosen on one can be reported on the other. The ``preset`` world is
the fixed look of earlier releases and draws nothing here (:func:`draw_look` returns
None), so its datasets stay byte for byte what they were.

A trial's look is drawn from ``numpy.random.default_rng([seed, index, WORLD_TAG, code])``
(``code`` 1 for A, 2 for B): the same whichever process makes it, and independent of the
physics' own draws.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from gripsight.errors import InputError
from gripsight.synthetic.physics.depth import DepthSensorParams
from gripsight.synthetic.physics.scenario import (
    WORLD_NAMES,
    DistractorSpec,
    TrialSpec,
    draw_distractors,
)

__all__ = [
    "WORLD_TAG",
    "WORLD_CODES",
    "WORLDS",
    "WorldRanges",
    "WristMount",
    "HeadMount",
    "FingerLook",
    "RoomLook",
    "TransparentLook",
    "TrialLook",
    "draw_look",
    "pad_edge_in_palm_m",
]

#: The third entry of a trial's look seed (the physics' own draws use 1 and 2).
WORLD_TAG = 7
WORLD_CODES = {"A": 1, "B": 2}

#: Where a finger's pad (its top inner edge, in its middle) sits along the palm's x.
_PAD_CENTRE_X_M = 0.012 + 0.09 - 0.03 / 2
#: Half the gap between the open fingers (``world.OPEN_HALF_GAP_M``).
_OPEN_HALF_GAP_M = 0.054

#: The wrist camera's tilt is kept in this range (degrees down from the fingers).
_TILT_DEG = (5.0, 40.0)

Range = tuple[float, float]
HueRanges = tuple[Range, ...]


@dataclass(frozen=True)
class WorldRanges:
    """What one world draws from. Ranges are ``(low, high)``, uniform; hues in [0, 1)."""

    #: Wrist camera: behind the palm (-x), above it (+z), to the side (y), metres.
    behind_m: Range
    above_m: Range
    side_m: Range
    vertical_fov_deg: Range
    #: Where the pads' top edges sit in the image, as a fraction of its height from the
    #: top; the camera's tilt is what puts them there (so the fingers are always in view),
    #: kept within 5-40 degrees (then the pads sit higher).
    pad_row: Range
    #: Fingers: hue bands, saturation, value; visible thickness and half height (m).
    finger_hues: HueRanges
    finger_saturation: Range
    finger_value: Range
    finger_thickness_m: Range
    finger_half_height_m: Range
    #: Table and walls: texture families, hue bands, saturation, value.
    table_families: tuple[str, ...]
    table_hues: HueRanges
    table_saturation: Range
    table_value: Range
    wall_families: tuple[str, ...]
    wall_hues: HueRanges
    wall_saturation: Range
    wall_value: Range
    #: Chance that the object stands on a plinth, and how far the table is below it (m).
    plinth_chance: float
    table_drop_m: Range
    #: Objects: texture families (None: plain), hue bands, chance of a transparent one.
    object_textures: tuple[str, ...]
    object_hues: HueRanges
    transparent_chance: float
    #: Light: base level, chance of a change, dimming and brightening fractions.
    base_light: Range
    light_change_chance: float
    dim: Range
    brighten: Range
    #: Chance of a bar passing in front of the camera (besides the preset's distractors).
    occluder_chance: float
    #: Depth sensor: its name and ranges of :class:`DepthSensorParams`' fields.
    depth_model: str
    min_range_m: Range
    max_range_m: Range
    noise_at_1m_m: Range
    edge_hole_px: tuple[int, int]
    edge_hole_fraction: Range
    speckle_fraction: Range
    colour_noise_std: Range
    #: Head camera: behind the palm's start (-x), beside it (y), its height above the
    #: table, metres; its field of view; how far its aim moves from the grasp (m).
    head_behind_m: Range
    head_side_m: Range
    head_height_m: Range
    head_fov_deg: Range
    head_aim_m: Range


#: Disjoint looks: warm saturated fingers and objects, wood or tiles, paint or brick, a
#: D435-like depth camera (A); grey, black or white fingers, green and purple objects,
#: fabric or concrete, panels or wallpaper, a D405-like short-range one (B).
WORLDS: dict[str, WorldRanges] = {
    "A": WorldRanges(
        behind_m=(0.06, 0.13),
        above_m=(0.07, 0.12),
        side_m=(-0.01, 0.01),
        vertical_fov_deg=(40.0, 58.0),
        pad_row=(0.62, 0.85),
        finger_hues=((0.0, 0.17), (0.5, 0.67)),
        finger_saturation=(0.55, 1.0),
        finger_value=(0.5, 1.0),
        finger_thickness_m=(0.009, 0.016),
        finger_half_height_m=(0.014, 0.020),
        table_families=("wood", "tiles"),
        table_hues=((0.02, 0.13),),
        table_saturation=(0.3, 0.7),
        table_value=(0.4, 0.85),
        wall_families=("paint", "brick"),
        wall_hues=((0.03, 0.2),),
        wall_saturation=(0.05, 0.35),
        wall_value=(0.6, 0.95),
        plinth_chance=0.4,
        table_drop_m=(0.02, 0.10),
        object_textures=("noise", "stripes", "checker"),
        object_hues=((0.0, 0.17), (0.5, 0.67)),
        transparent_chance=0.2,
        base_light=(0.8, 1.1),
        light_change_chance=0.5,
        dim=(0.2, 0.5),
        brighten=(0.2, 0.5),
        occluder_chance=0.3,
        depth_model="D435-like",
        min_range_m=(0.105, 0.28),
        max_range_m=(3.0, 3.0),
        noise_at_1m_m=(0.0015, 0.0036),
        edge_hole_px=(1, 4),
        edge_hole_fraction=(0.3, 0.8),
        speckle_fraction=(0.001, 0.01),
        colour_noise_std=(1.5, 3.0),
        head_behind_m=(0.35, 0.6),
        head_side_m=(-0.3, -0.12),
        head_height_m=(0.4, 0.65),
        head_fov_deg=(40.0, 58.0),
        head_aim_m=(-0.04, 0.04),
    ),
    "B": WorldRanges(
        behind_m=(0.09, 0.17),
        above_m=(0.085, 0.14),
        side_m=(-0.015, 0.015),
        vertical_fov_deg=(52.0, 70.0),
        pad_row=(0.65, 0.88),
        finger_hues=((0.0, 1.0),),
        finger_saturation=(0.0, 0.12),
        finger_value=(0.1, 0.95),
        finger_thickness_m=(0.012, 0.020),
        finger_half_height_m=(0.016, 0.024),
        table_families=("fabric", "concrete"),
        table_hues=((0.45, 0.75),),
        table_saturation=(0.05, 0.4),
        table_value=(0.3, 0.9),
        wall_families=("panels", "wallpaper"),
        wall_hues=((0.3, 0.9),),
        wall_saturation=(0.1, 0.4),
        wall_value=(0.4, 0.85),
        plinth_chance=0.5,
        table_drop_m=(0.04, 0.15),
        object_textures=("label", "speckle"),
        object_hues=((0.17, 0.5), (0.67, 1.0)),
        transparent_chance=0.25,
        base_light=(0.7, 1.2),
        light_change_chance=0.55,
        dim=(0.3, 0.6),
        brighten=(0.3, 0.7),
        occluder_chance=0.4,
        depth_model="D405-like",
        min_range_m=(0.07, 0.07),
        max_range_m=(1.5, 2.5),
        noise_at_1m_m=(0.004, 0.010),
        edge_hole_px=(1, 2),
        edge_hole_fraction=(0.2, 0.5),
        speckle_fraction=(0.003, 0.02),
        colour_noise_std=(1.0, 4.0),
        head_behind_m=(0.45, 0.75),
        head_side_m=(0.12, 0.3),
        head_height_m=(0.45, 0.8),
        head_fov_deg=(50.0, 70.0),
        head_aim_m=(-0.05, 0.05),
    ),
}


@dataclass(frozen=True)
class WristMount:
    """Where the wrist camera sits on the palm, and its field of view.

    Parameters
    ----------
    behind_m, above_m, side_m : float
        The camera's position in the palm's frame: ``(-behind_m, side_m, above_m)``.
    tilt_deg : float
        How far it looks down from the palm's x axis (the fingers' direction).
    vertical_fov_deg : float
    """

    behind_m: float
    above_m: float
    side_m: float
    tilt_deg: float
    vertical_fov_deg: float


@dataclass(frozen=True)
class HeadMount:
    """Where the head camera is, relative to the palm's start, and its field of view.

    Parameters
    ----------
    eye_m : (float, float, float)
        Its position: x and y from the palm's start, z above the table.
    target_m : (float, float, float)
        The point it looks at, likewise.
    vertical_fov_deg : float
    """

    eye_m: tuple[float, float, float]
    target_m: tuple[float, float, float]
    vertical_fov_deg: float


@dataclass(frozen=True)
class FingerLook:
    """The fingers' (and palm's) colour and the fingers' visible size.

    Only the look changes: the colliding pads are the same in every world.
    """

    rgba: tuple[float, float, float, float]
    thickness_m: float
    half_height_m: float


@dataclass(frozen=True)
class RoomLook:
    """The table and the walls.

    ``table_drop_m`` > 0: the object stands on a plinth of that height (its top where the
    table is in the preset world), with the table that far below.
    """

    table_family: str
    table_rgb: tuple[float, float, float]
    wall_family: str
    wall_rgb: tuple[float, float, float]
    table_drop_m: float
    plinth_rgb: tuple[float, float, float]


@dataclass(frozen=True)
class TransparentLook:
    """How a transparent object is seen by a colour and a stereo depth camera.

    Colour: what is behind it, shifted by ``refraction_px`` (at 640 px wide), mixed
    with the object's own render by ``tint_alpha`` inside and ``edge_alpha`` on its rim.
    Depth: inside the object, ``missing_fraction`` of the pixels read nothing (in blobs),
    ``surface_fraction`` read its surface, the rest read what is behind it.
    """

    tint_alpha: float
    edge_alpha: float
    refraction_px: float
    missing_fraction: float
    surface_fraction: float


@dataclass(frozen=True)
class TrialLook:
    """Everything a world drew for one trial (recorded in ``simulation.json``)."""

    world: str
    mount: WristMount
    fingers: FingerLook
    room: RoomLook
    object_texture: str | None
    object_rgba: tuple[float, float, float, float]
    transparent: TransparentLook | None
    base_light: float
    light_change: float
    light_change_s: float
    distractors: tuple[DistractorSpec, ...]
    depth_model: str
    depth: DepthSensorParams
    colour_noise_std: float
    head: HeadMount

    def light_at(self, time_s: float) -> float:
        """Light level at ``time_s``: ``base_light``, changing over 0.3 s by
        ``-light_change`` of it (positive: dimming, negative: brightening)."""
        u = min(max((time_s - self.light_change_s) / 0.3, 0.0), 1.0)
        return self.base_light * (1.0 - self.light_change * u)

    def object_name(self, spec: TrialSpec) -> str:
        """The object's description in this look, such as ``transparent box 0.21 kg``."""
        obj = spec.object
        if self.transparent is not None:
            look = "transparent"
        elif self.object_texture:
            look = f"{self.object_texture}-textured"
        else:
            look = "plain"
        return f"{look} {'lying ' if obj.lying else ''}{obj.shape} {obj.mass_kg:.2f} kg"

    def document(self) -> dict[str, object]:
        """As JSON-ready values (tuples as lists)."""
        out = asdict(self)
        out["transparent_object"] = self.transparent is not None
        return out


def pad_edge_in_palm_m(closure: float, side: int, half_height_m: float) -> tuple[float, ...]:
    """The top inner edge of a finger's pad in the palm's frame (see
    :func:`~gripsight.synthetic.physics.world.finger_edge_in_palm_m`)."""
    return (_PAD_CENTRE_X_M, side * _OPEN_HALF_GAP_M * (1.0 - closure), half_height_m)


def _uniform(rng: np.random.Generator, span: Range) -> float:
    low, high = span
    return float(rng.uniform(low, high)) if high > low else float(low)


def _colour(
    rng: np.random.Generator, hues: HueRanges, saturation: Range, value: Range
) -> tuple[float, float, float]:
    widths = np.array([high - low for low, high in hues])
    band = hues[int(rng.choice(len(hues), p=widths / widths.sum()))]
    h = _uniform(rng, band)
    r, g, b = colorsys.hsv_to_rgb(h, _uniform(rng, saturation), _uniform(rng, value))
    return (float(r), float(g), float(b))


def _tilt_deg(ranges: WorldRanges, rng: np.random.Generator, mount: dict[str, float]) -> float:
    """A tilt, uniform over those that put the pads' top edges (open, their middle)
    within the world's image rows, and within 5-40 degrees."""
    half_height = mount["half_height_m"]
    below = math.degrees(
        math.atan2(mount["above_m"] - half_height, mount["behind_m"] + _PAD_CENTRE_X_M)
    )
    half_fov = math.radians(mount["vertical_fov_deg"]) / 2

    def tilt_for(row: float) -> float:
        return below - math.degrees(math.atan((2 * row - 1) * math.tan(half_fov)))

    # Further down the image is less tilt; tilting further down moves the pads up it.
    low = max(tilt_for(ranges.pad_row[1]), _TILT_DEG[0])
    high = min(max(tilt_for(ranges.pad_row[0]), _TILT_DEG[0]), _TILT_DEG[1])
    u = float(rng.random())
    return low + u * (high - low) if high > low else low


def draw_look(spec: TrialSpec, world: str) -> TrialLook | None:
    """Draw trial ``spec``'s look in ``world``; None for ``preset`` (the fixed look).

    Parameters
    ----------
    spec : TrialSpec
        The trial (its seed, index, duration and object).
    world : {"preset", "A", "B"}

    Returns
    -------
    TrialLook or None

    Raises
    ------
    InputError
        For an unknown world.
    """
    if world not in WORLD_NAMES:
        raise InputError(f"world: expected one of {list(WORLD_NAMES)}, got {world!r}")
    if world == "preset":
        return None
    ranges = WORLDS[world]
    rng = np.random.default_rng([spec.seed, spec.index, WORLD_TAG, WORLD_CODES[world]])
    fingers = FingerLook(
        rgba=(
            *_colour(rng, ranges.finger_hues, ranges.finger_saturation, ranges.finger_value),
            1.0,
        ),
        thickness_m=_uniform(rng, ranges.finger_thickness_m),
        half_height_m=_uniform(rng, ranges.finger_half_height_m),
    )
    mount_values = {
        "behind_m": _uniform(rng, ranges.behind_m),
        "above_m": _uniform(rng, ranges.above_m),
        "side_m": _uniform(rng, ranges.side_m),
        "vertical_fov_deg": _uniform(rng, ranges.vertical_fov_deg),
        "half_height_m": fingers.half_height_m,
    }
    tilt = _tilt_deg(ranges, rng, mount_values)
    mount = WristMount(
        behind_m=mount_values["behind_m"],
        above_m=mount_values["above_m"],
        side_m=mount_values["side_m"],
        tilt_deg=tilt,
        vertical_fov_deg=mount_values["vertical_fov_deg"],
    )
    plinth = bool(rng.random() < ranges.plinth_chance)
    room = RoomLook(
        table_family=str(rng.choice(ranges.table_families)),
        table_rgb=_colour(rng, ranges.table_hues, ranges.table_saturation, ranges.table_value),
        wall_family=str(rng.choice(ranges.wall_families)),
        wall_rgb=_colour(rng, ranges.wall_hues, ranges.wall_saturation, ranges.wall_value),
        table_drop_m=_uniform(rng, ranges.table_drop_m) if plinth else 0.0,
        plinth_rgb=_colour(rng, ranges.table_hues, ranges.table_saturation, ranges.table_value),
    )
    transparent = None
    texture: str | None = None
    if rng.random() < ranges.transparent_chance:
        transparent = TransparentLook(
            tint_alpha=_uniform(rng, (0.08, 0.25)),
            edge_alpha=_uniform(rng, (0.3, 0.6)),
            refraction_px=_uniform(rng, (2.0, 8.0)),
            missing_fraction=_uniform(rng, (0.55, 0.9)),
            surface_fraction=_uniform(rng, (0.0, 0.1)),
        )
        object_rgb = _colour(rng, ((0.0, 1.0),), (0.0, 0.3), (0.8, 1.0))
    else:
        if rng.random() < 0.5:
            texture = str(rng.choice(ranges.object_textures))
        object_rgb = _colour(rng, ranges.object_hues, (0.55, 1.0), (0.45, 1.0))
    base_light = _uniform(rng, ranges.base_light)
    change = 0.0
    if rng.random() < ranges.light_change_chance:
        change = (
            _uniform(rng, ranges.dim) if rng.random() < 0.5 else -_uniform(rng, ranges.brighten)
        )
    change_s = _uniform(rng, (1.0, spec.duration_s - 0.5))
    moving = list(draw_distractors(rng, spec.duration_s))
    if not any(d.kind == "occluder" for d in moving) and rng.random() < ranges.occluder_chance:
        start = _uniform(rng, (0.9, spec.duration_s - 0.8))
        side = 1.0 if rng.random() < 0.5 else -1.0
        moving.append(
            DistractorSpec(
                "occluder",
                (-0.02, 0.35 * side, 0.12),
                (-0.02, -0.35 * side, 0.12),
                start,
                start + _uniform(rng, (0.4, 0.8)),
                (0.015, 0.015, 0.25),
                (1.0, 1.0, 1.0, 1.0),
            )
        )
    distractors = tuple(
        replace(d, rgba=(*_colour(rng, ranges.object_hues, (0.3, 1.0), (0.3, 1.0)), 1.0))
        for d in moving
    )
    low, high = ranges.edge_hole_px
    depth = DepthSensorParams(
        min_range_m=_uniform(rng, ranges.min_range_m),
        max_range_m=_uniform(rng, ranges.max_range_m),
        noise_at_1m_m=_uniform(rng, ranges.noise_at_1m_m),
        edge_hole_px=int(rng.integers(low, high + 1)),
        edge_hole_fraction=_uniform(rng, ranges.edge_hole_fraction),
        speckle_fraction=_uniform(rng, ranges.speckle_fraction),
    )
    colour_noise_std = _uniform(rng, ranges.colour_noise_std)
    aim = [_uniform(rng, ranges.head_aim_m) for _ in range(3)]
    head = HeadMount(
        eye_m=(
            -_uniform(rng, ranges.head_behind_m),
            _uniform(rng, ranges.head_side_m),
            _uniform(rng, ranges.head_height_m),
        ),
        target_m=(0.12 + aim[0], aim[1], 0.08 + aim[2]),
        vertical_fov_deg=_uniform(rng, ranges.head_fov_deg),
    )
    return TrialLook(
        world=world,
        mount=mount,
        fingers=fingers,
        room=room,
        object_texture=texture,
        object_rgba=(*object_rgb, 1.0),
        transparent=transparent,
        base_light=base_light,
        light_change=change,
        light_change_s=change_s,
        distractors=distractors,
        depth_model=ranges.depth_model,
        depth=depth,
        colour_noise_std=colour_noise_std,
        head=head,
    )
