"""Configuration: one TOML file maps onto a tree of frozen Params dataclasses.

The defaults live only here, in the dataclass fields below. A TOML file names the fields
it changes, section by section (``[slip]``, ``[slip.flow]``, ...); ``--set key=value``
overrides one field by its dotted path (``slip.threshold_px=1.5``). Unknown keys, values
of the wrong type, numbers that are not finite and numbers outside the :class:`Range`
declared beside their field are refused with a :class:`~gripsight.errors.ConfigError`
that names the file, the key and what it allows.

Where a default comes from a paper, the comment names the section (S0 = the slip detection
paper, see ``docs/slip.md``). Values marked *gripsight* are ours, where the paper is silent.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import tomli_w

from gripsight.csvtable import check_regular_file
from gripsight.errors import ConfigError

__all__ = [
    "Range",
    "BackgroundParams",
    "FingerParams",
    "MorphologyParams",
    "EllipseParams",
    "FlowParams",
    "FilterParams",
    "StabiliseParams",
    "ReferenceParams",
    "SlipParams",
    "LabRange",
    "LabCalibrationParams",
    "ClosureParams",
    "GraspParams",
    "RegionParams",
    "TactilePreprocessParams",
    "LKParams",
    "BlobParams",
    "TactileSlipParams",
    "TactileEvaluationParams",
    "TactileParams",
    "VisionMotionParams",
    "MotionParams",
    "Config",
    "Preset",
    "preset_config",
    "load_config",
    "read_toml",
    "apply_overrides",
    "config_to_dict",
    "config_to_toml",
]

CalibrationPairs = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Range:
    """The values a numeric key may take, declared beside its field.

    ``threshold_px: Annotated[float, Range(ge=0)] = 2.25``: the configuration loader
    refuses a value outside the range with a :class:`~gripsight.errors.ConfigError`
    naming the key and the range. Every float key must also be finite (TOML's ``inf``
    and ``nan`` are refused), ranged or not.

    Examples
    --------
    >>> Range(gt=0, le=1).describe()
    'in (0, 1]'
    >>> Range(ge=3).allows(2)
    False
    """

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None

    def allows(self, value: float) -> bool:
        """Whether ``value`` lies in the range."""
        return not (
            (self.ge is not None and not value >= self.ge)
            or (self.gt is not None and not value > self.gt)
            or (self.le is not None and not value <= self.le)
            or (self.lt is not None and not value < self.lt)
        )

    def describe(self) -> str:
        """The range as text: ``>= 0``, ``in (0, 1]``, ``in [0, 255]``."""
        low = self.ge if self.ge is not None else self.gt
        high = self.le if self.le is not None else self.lt
        if low is not None and high is not None:
            left = "[" if self.ge is not None else "("
            right = "]" if self.le is not None else ")"
            return f"in {left}{_number(low)}, {_number(high)}{right}"
        if low is not None:
            return f"{'>=' if self.ge is not None else '>'} {_number(low)}"
        if high is not None:
            return f"{'<=' if self.le is not None else '<'} {_number(high)}"
        return "any value"


def _number(value: float) -> str:
    return f"{value:g}"


@dataclass(frozen=True)
class BackgroundParams:
    """Depth background removal (S0 §2.2)."""

    #: Keep pixels nearer than this. S0 §2.2: 0.30 m (the RealSense D435 minimum range).
    max_depth_m: Annotated[float, Range(gt=0)] = 0.30
    #: Count pixels with no depth reading as near. S0 §2.2 relies on the D435 reporting 0
    #: for everything nearer than its minimum range, so "no reading" means "near".
    no_reading_as_near: bool = True
    #: A frame without any depth image (an RGB-only camera or video): ``whole-frame``
    #: judges it without the depth mask (the finger mask, morphology and ellipse still
    #: apply); ``invalid`` reports it as not valid with reason "no depth" (*gripsight*).
    missing_depth: Literal["whole-frame", "invalid"] = "whole-frame"

    def __post_init__(self) -> None:
        _check(self.max_depth_m > 0, "slip.background.max_depth_m", "> 0", self.max_depth_m)


@dataclass(frozen=True)
class FingerParams:
    """Finger-closure mask (S0 §2.2): a cubic spline from closure to the finger's contact x.

    Each calibration is a list of ``[closure, x_px]`` pairs measured on the camera image
    (at least two, closures strictly increasing). With no calibration, or no gripper
    readings on a frame, the finger mask is skipped.
    """

    left_closure_to_x_px: CalibrationPairs = ()
    right_closure_to_x_px: CalibrationPairs = ()
    #: S0 §2.2 weight correction: closure read is reduced by this much per kg of object
    #: mass before the spline is evaluated (a larger grasp force on a heavier object
    #: closes the fingers further). 0 = off. *gripsight* form of the correction; S0
    #: gives no formula.
    closure_per_kg: Annotated[float, Range(ge=0)] = 0.0


@dataclass(frozen=True)
class MorphologyParams:
    """Dilate -> erode -> dilate clean-up of the object mask (S0 §2.2). Sizes: *gripsight*."""

    kernel_px: Annotated[int, Range(ge=1)] = 5
    dilate_iterations: Annotated[int, Range(ge=0)] = 2
    erode_iterations: Annotated[int, Range(ge=0)] = 4
    restore_iterations: Annotated[int, Range(ge=0)] = 2

    def __post_init__(self) -> None:
        _check(self.kernel_px >= 1, "slip.morphology.kernel_px", ">= 1", self.kernel_px)


@dataclass(frozen=True)
class EllipseParams:
    """Ellipse fitted to the largest contour of the mask (S0 §2.2, Fig. 4)."""

    #: Mirror a contour touching the image bottom by a 180° point rotation about its
    #: bottom centre before fitting, so the ellipse is a half-dome (S0 Fig. 4).
    half_dome: bool = True
    #: A contour counts as touching the bottom when it reaches this many rows from it.
    bottom_margin_px: Annotated[int, Range(ge=0)] = 2
    #: Smallest contour area that counts as an object (*gripsight*).
    min_area_px: Annotated[float, Range(ge=0)] = 200.0


@dataclass(frozen=True)
class FlowParams:
    """Dense optical flow (S0 §2.3.1: Farneback with the values below)."""

    #: ``farneback`` (S0) or ``dis``: OpenCV's Dense Inverse Search with ``dis_preset``
    #: (*gripsight*'s default: at 640x480 it runs the four layers at camera rate on one
    #: core, and scored higher than Farneback on the synthetic evaluation sets; see
    #: docs/slip.md, Speed). The Farneback values below apply to Farneback only.
    method: Literal["farneback", "dis"] = "dis"
    dis_preset: Literal["ultrafast", "fast", "medium"] = "ultrafast"
    pyr_scale: Annotated[float, Range(gt=0, lt=1)] = 0.5
    levels: Annotated[int, Range(ge=1)] = 3
    winsize_px: Annotated[int, Range(ge=3)] = 15
    iterations: Annotated[int, Range(ge=1)] = 3
    poly_n: Annotated[int, Range(ge=5, le=7)] = 5
    poly_sigma: Annotated[float, Range(gt=0)] = 1.2
    #: Compute flow only inside the bounding box of the object mask, grown by
    #: ``crop_margin_px`` (*gripsight*). Outside the mask both frames are black, so the
    #: flow inside changes little; ``false`` runs Farneback on the full frame as in S0.
    crop_to_mask: bool = True
    crop_margin_px: Annotated[int, Range(ge=0)] = 24
    #: Compute flow on frames resized by this factor (*gripsight*; 1.0 = full size as in
    #: S0). Magnitudes are reported in full-size pixels whatever the factor.
    scale: Annotated[float, Range(gt=0, le=1)] = 1.0

    def __post_init__(self) -> None:
        _check(0 < self.scale <= 1, "slip.flow.scale", "in (0, 1]", self.scale)
        _check(0 < self.pyr_scale < 1, "slip.flow.pyr_scale", "in (0, 1)", self.pyr_scale)
        _check(self.levels >= 1, "slip.flow.levels", ">= 1", self.levels)
        _check(self.winsize_px >= 3, "slip.flow.winsize_px", ">= 3", self.winsize_px)
        _check(self.poly_n in (5, 7), "slip.flow.poly_n", "5 or 7", self.poly_n)


@dataclass(frozen=True)
class FilterParams:
    """Butterworth low-pass on the per-frame magnitude of the extra temporal layers.

    S0 §2.3.5: first order, 1000 Hz sampling, 20 Hz cutoff. The filter runs once per
    camera frame, so only ``cutoff_hz / sample_rate_hz`` matters (see ``docs/slip.md``).
    """

    order: Annotated[int, Range(ge=1)] = 1
    cutoff_hz: Annotated[float, Range(gt=0)] = 20.0
    sample_rate_hz: Annotated[float, Range(gt=0)] = 1000.0
    enabled: bool = True

    def __post_init__(self) -> None:
        _check(self.order >= 1, "filter order", ">= 1", self.order)
        _check(
            0 < self.cutoff_hz < self.sample_rate_hz / 2,
            "filter cutoff_hz",
            f"in (0, sample_rate_hz / 2 = {self.sample_rate_hz / 2})",
            self.cutoff_hz,
        )


@dataclass(frozen=True)
class StabiliseParams:
    """Template-matching stabilisation for an external camera (S0 §2.4, Fig. 10)."""

    #: ``auto``: stabilise when the source says the camera is ``external``.
    mode: Literal["auto", "on", "off"] = "auto"
    #: Template ``[x, y, width, height]`` in pixels on the first frame (a patch of the
    #: gripper). Empty: a centred patch of ``template_size_px`` at the image bottom.
    template_box_px: tuple[Annotated[int, Range(ge=0)], ...] = ()
    template_size_px: Annotated[int, Range(ge=1)] = 64
    #: How far the template may move between frames (*gripsight*).
    search_margin_px: Annotated[int, Range(ge=0)] = 48
    #: S0 §2.4: second order, 1000 Hz sampling, 10 Hz cutoff on the track.
    filter: FilterParams = field(
        default_factory=lambda: FilterParams(order=2, cutoff_hz=10.0, sample_rate_hz=1000.0)
    )

    def __post_init__(self) -> None:
        _check(
            len(self.template_box_px) in (0, 4),
            "slip.stabilise.template_box_px",
            "[] or [x, y, width, height]",
            list(self.template_box_px),
        )


@dataclass(frozen=True)
class ReferenceParams:
    """The wrist-camera slip detector: the object from geometry, measured against the
    frame at which the grasp settled (*gripsight*; ``slip.method = "reference"``).

    Distances are in metres and millimetres so that one setting holds across cameras,
    resolutions and object distances. See docs/slip.md, *The default detector*.
    """

    #: The object is found on every n-th pixel of the depth image (2: a quarter of the
    #: pixels), its mask brought back to full size.
    mask_step_px: Annotated[int, Range(ge=1)] = 2
    #: A large hole in the depth that reaches the image bottom is a surface too near to
    #: measure (a D435 reads nothing nearer than 0.1 to 0.28 m; S0 §2.2), taken to lie
    #: at ``hole_depth_m`` (which scales its motion to millimetres).
    holes_as_near: bool = True
    hole_depth_m: Annotated[float, Range(gt=0)] = 0.15
    #: The holes are closed by a disc this wide (pixels at 640 wide, scaled to the
    #: frame) before they are judged: a transparent object leaves blobs of missing depth
    #: with readings of what lies behind it between them, which then count as one hole
    #: (only the missing pixels are filled). 0: not closed (the earlier behaviour).
    hole_close_px: Annotated[int, Range(ge=0)] = 10
    #: A large hole that does not reach the image bottom is near too when it touches a
    #: surface nearer than ``hole_palm_depth_m`` that does (the palm or the fingers, a
    #: transparent object above them) and at least ``hole_in_gap_fraction`` of it lies
    #: in the gap band (not the line of missing readings along a far edge).
    hole_beside_gripper: bool = True
    hole_palm_depth_m: Annotated[float, Range(gt=0)] = 0.25
    hole_in_gap_fraction: Annotated[float, Range(gt=0, le=1)] = 0.5
    #: Once the reference is a hole, a large hole in the gap band that holds at least
    #: ``lost_fraction`` of the reference's hole, and is at most 1 / ``lost_fraction``
    #: times its size, is the object too, whatever it touches: the table that the
    #: object stood on, or a palm out of view, is no longer beside it after the lift.
    #: False: the hole must touch the gripper on every frame.
    hole_follow: bool = True
    #: When at least this fraction of the object's hole on the reference frame reads a
    #: depth beyond the hole (``hole_depth_m`` + 5 cm: what lies behind a transparent
    #: object), its texture and depth are the background's: the hole's pixels do not
    #: vote on the flow, nor, with 2 px around them, on the depth cue (the outline still
    #: counts; less than ``min_textured_fraction`` of the gap left: no depth cue).
    #: 1: they always vote. These five
    #: were built on world B seed 13 and checked on world A (docs/slip.md,
    #: *Transparent objects*).
    see_through_fraction: Annotated[float, Range(gt=0, le=1)] = 0.05
    #: An object whose reference mask is at least ``hole_object_fraction`` filled-in
    #: hole (no depth on it: too near to measure, or transparent) may show, as texture,
    #: what lies behind it, which moves with the arm. With ``flow_within_outline``, its
    #: flow counts only up to ``hole_flow_outline_ratio`` times as far as its outline
    #: moved (the outline's shift, or its run, in millimetres): a held object moves
    #: across the image only as its outline does (the fingers block it sideways); the
    #: ratio leaves room for motion along the view, which moves the outline less.
    #: Chosen on world A (docs/slip.md).
    flow_within_outline: bool = True
    hole_object_fraction: Annotated[float, Range(gt=0, le=1)] = 0.5
    hole_flow_outline_ratio: Annotated[float, Range(ge=1)] = 1.0
    #: Nothing farther from the camera than this can be between the fingers.
    max_range_m: Annotated[float, Range(gt=0)] = 0.6
    #: The object is sought in a band of this fraction of the image width centred on
    #: the principal point (the gap between the fingers of a centred wrist camera).
    gap_width_fraction: Annotated[float, Range(gt=0, le=1)] = 0.3
    #: A depth step larger than this between neighbouring pixels separates surfaces.
    depth_step_m: Annotated[float, Range(gt=0)] = 0.015
    #: Points within this distance of the support plane (the table) are not the object.
    plane_tolerance_m: Annotated[float, Range(gt=0)] = 0.012
    #: The plane must hold this fraction of the sampled points outside the gap.
    plane_min_inliers: Annotated[float, Range(gt=0, le=1)] = 0.3
    #: After the reference: a plane that holds more than this fraction of the
    #: reference object's pixels (where they have depth now) cuts through the object
    #: and is not its support (an arm or a bar beside it). 1: no such test.
    support_max_cut: Annotated[float, Range(gt=0, le=1)] = 0.05
    #: Fewer object pixels than this fraction of the image is no object.
    min_object_fraction: Annotated[float, Range(ge=0, lt=1)] = 0.002
    #: Slip when the object's displacement since the reference exceeds this on
    #: ``persist_frames`` frames in a row. Both chosen on simulated world A (docs/slip.md).
    threshold_mm: Annotated[float, Range(ge=0)] = 2.0
    persist_frames: Annotated[int, Range(ge=1)] = 2
    #: The outline cue counts at this fraction of its displacement: an edge also moves
    #: when what lies behind it changes (chosen on world A).
    outline_gain: Annotated[float, Range(ge=0)] = 0.5
    #: The closure has settled when it changed by at most ``settle_tolerance`` (closure
    #: units per frame) over this many frames; decisions start then.
    settle_frames: Annotated[int, Range(ge=1)] = 3
    settle_tolerance: Annotated[float, Range(ge=0)] = 0.002
    #: Without gripper readings: settled when the object mask overlaps the previous
    #: frame's by at least this intersection over union for ``settle_frames`` frames.
    settle_iou: Annotated[float, Range(gt=0, le=1)] = 0.9
    #: The object is lost (dropped, or out of the gap) when its mask keeps less than
    #: this fraction of the reference's area; a lost object counts as ``lost_mm`` moved.
    lost_fraction: Annotated[float, Range(gt=0, le=1)] = 0.35
    lost_mm: Annotated[float, Range(gt=0)] = 100.0
    #: With gripper readings: the object is lost too when, after the grasp settled, the
    #: fingers have closed past the settled closure by more than this (closure units, 0
    #: open and 1 closed; 0 turns it off). A force-limited grasp stops where the object
    #: blocks the fingers and runs on when it leaves them. On world A (seed 1), after the
    #: settle, stable grasps closed by at most 0.0001, shakes and regrasps by up to
    #: 0.013, drops by 0.42 to 0.45 (docs/slip.md).
    closure_lost_change: Annotated[float, Range(ge=0, le=1)] = 0.1
    #: After a slip, the reference is taken again once the object has moved less than
    #: ``rest_mm`` from one frame to the next on ``rest_frames`` frames in a row (it came
    #: to rest).
    rest_mm: Annotated[float, Range(ge=0)] = 0.5
    rest_frames: Annotated[int, Range(ge=1)] = 5
    #: Votes are taken on at most this many object pixels, on a regular stride.
    sample_pixels: Annotated[int, Range(ge=16)] = 3000
    #: Pixels farther inside the mask than this vote (edges carry mixed flow).
    erode_px: Annotated[int, Range(ge=0)] = 3
    #: A pixel now nearer than its reference depth by more than this is occluded.
    occlusion_m: Annotated[float, Range(gt=0)] = 0.03
    #: The depth cue's majority counts only the pixels that still look as on the
    #: reference frame (brightness normalised, chromaticity), as the depth patch cue
    #: does: something passing just in front of the object is no change of its depth.
    depth_look: bool = True
    #: A pixel whose brightness (normalised: the object's spread is 40 levels) differs
    #: by more than this where the flow takes it is not tracked and does not vote.
    match_max_grey: Annotated[float, Range(gt=0)] = 30.0
    #: Add the median depth change at the pixels the flow matched to the flow's score
    #: (``hypot(lateral, depth)``). Off: a flow a pixel off on a sloped surface (a
    #: cylinder's flank, a box's edge) reads there as millimetres of depth, and the
    #: object's motion along the optical axis is measured without the flow by the depth
    #: cues (``depth_shift_mm``, ``depth_patch_shift_mm``). Chosen on world A and world B
    #: seeds 2, 4, 5 and 7 (docs/slip.md); ``true`` is the previous behaviour.
    flow_depth_change: bool = False
    #: Fewer voters than this fraction of the samples: the frame is not judged.
    min_voters_fraction: Annotated[float, Range(gt=0, le=1)] = 0.25
    #: Only pixels whose brightness gradient reaches this (grey levels per pixel) vote
    #: on the flow: a plain surface's flow is only propagated from its edges.
    texture_min_grey_per_px: Annotated[float, Range(ge=0)] = 6.0
    #: With fewer textured pixels than this fraction of the object, flow is not used
    #: (outline and depth only).
    min_textured_fraction: Annotated[float, Range(ge=0, le=1)] = 0.1
    #: The texture-free outline cue: how far the object's top edge has moved.
    silhouette: bool = True
    #: The top edge is sought again at full resolution, within ``mask_step_px`` rows of
    #: the mask's edge (found on every ``mask_step_px``-th pixel, so on that grid), where
    #: the depth joins the object's. False: on the mask's grid (the earlier behaviour).
    outline_refine: bool = True
    #: The outline cue's pixels are millimetres at the depth just inside the top edge.
    #: False: at the mask's median depth, which the palm and fingers may hold when they
    #: are one surface with the object (the earlier behaviour).
    outline_edge_depth: bool = True
    #: Besides the shift that the majority of the gap's columns exceed, the outline
    #: counts the one that a run of neighbouring columns this wide (at the depth the
    #: outline is measured at: ``outline_edge_depth``) all exceed in one direction on
    #: ``persist_frames`` frames: an object
    #: narrower than half the gap, beside the fingers' static outline, is seen too.
    #: 0: the majority only (chosen on world A with world B seeds 2 and 5).
    outline_min_width_mm: Annotated[float, Range(ge=0)] = 20.0
    #: The run counts at this fraction of its displacement (``outline_gain`` is the
    #: majority's): it has held the same columns on ``persist_frames`` frames, with
    #: what passes in front left out, so it is not discounted (chosen on world A with
    #: world B seeds 2 and 5).
    outline_run_gain: Annotated[float, Range(ge=0)] = 1.0
    #: The depth cue also counts a patch of the object holding a square this wide
    #: (millimetres at the object's depth) whose depth changed the same way by more than
    #: half ``threshold_mm`` at every pixel, its look unchanged: a part of the object
    #: that moved, where the fingers and palm joined in one surface with it outvote it
    #: (0 = majority only; chosen on world A with world B seeds 2, 4, 5 and 7).
    depth_patch_min_mm: Annotated[float, Range(ge=0)] = 10.0
    #: For the lost test, the object's mask counts within this distance of the
    #: reference mask: what joins the object farther away (an arm passing behind it)
    #: does not keep a dropped object present.
    silhouette_reach_mm: Annotated[float, Range(gt=0)] = 10.0
    #: DIS preset of the flow from the reference to the current frame.
    dis_preset: Literal["ultrafast", "fast", "medium"] = "fast"
    #: Without intrinsics, this horizontal field of view is assumed (a D435 colour camera).
    assumed_hfov_deg: Annotated[float, Range(gt=0, lt=180)] = 69.0


@dataclass(frozen=True)
class SlipParams:
    """The S0 slip detector."""

    #: A layer fires when the majority of its voting pixels move more than this.
    #: S0 optimises it on its dataset and does not publish the value. 2.25 px is
    #: *gripsight*'s default for DIS, fitted for accuracy on a synthetic 640x480
    #: evaluation set; the ``paper`` preset (Farneback) uses 1.0 px. See docs/slip.md.
    threshold_px: Annotated[float, Range(ge=0)] = 2.25
    #: S0 Algorithm 1: MAJORITY = 0.5.
    majority: Annotated[float, Range(gt=0, le=1)] = 0.5
    #: Pixels at or below this magnitude do not vote. S0 Algorithm 1 drops exactly zero
    #: (0.0); S0 §4.2 proposes a higher floor.
    min_magnitude_px: Annotated[float, Range(ge=0)] = 0.0
    #: S0 §2.3.4: flow within ±25° of horizontal is the gripper's squeeze, not slip.
    horizontal_band_deg: Annotated[float, Range(ge=0, lt=90)] = 25.0
    #: What the band is tested on. ``mean``: the mean direction of S0 Algorithm 2.
    #: ``axis``: the mean axis of motion, sign ignored (*gripsight*): also rejects a
    #: symmetric squeeze whose left and right halves move apart, where the mean
    #: direction of S0 is undefined.
    horizontal_test: Literal["mean", "axis"] = "mean"
    #: S0 Algorithm 2: MAX_CALCULATIONS = 10,000 largest magnitudes give the direction.
    direction_pixels: Annotated[int, Range(ge=1)] = 10_000
    #: The vote and direction run on at most this many of the mask's pixels, taken on a
    #: regular stride (*gripsight*: a full 640x480 mask costs ~16 ms a layer every
    #: pixel). 0: every pixel, as S0 (the ``paper`` preset).
    vote_pixels: Annotated[int, Range(ge=0)] = 4096
    #: S0 §2.3.5: the current frame against 1, 2, 4 and 8 frames back.
    layers: tuple[Annotated[int, Range(ge=1)], ...] = (1, 2, 4, 8)
    #: Stop at the first layer (in ``layers`` order) that fires, skipping the rest of
    #: that frame's flows (*gripsight*). The frame's verdict is the same; its magnitude
    #: and direction come from the first firing layer instead of the strongest, and a
    #: skipped layer's filter holds its last input. ``false`` runs every layer as S0.
    early_stop: bool = False
    #: ``reference`` (*gripsight*'s default for a wrist camera): the object from
    #: geometry, its displacement in millimetres since the grasp settled
    #: (:mod:`gripsight.slip.reference`). ``layers``: S0's temporal layers (``--paper``;
    #: always used for an external camera).
    method: Literal["reference", "layers"] = "reference"
    #: Whether ``gripsight watch`` (:class:`gripsight.fusion.Watcher`) calls a held frame
    #: slipping on this detector's verdict when the camera is external (S0's layers,
    #: stabilised on the gripper, S0 §2.4). *gripsight*: false. On head-camera views the
    #: detector's largest magnitude while held was higher on stable lifts than on slips
    #: (``gripsight simulate --camera head --world A``, seeds 21 and 33, 48 trials:
    #: AUC 0.36; it fired on 5 of the 24 stable lifts and 4 of the 24 slips), so it is
    #: run and its magnitude reported, but not counted. True under ``--paper``. A wrist
    #: camera's detector always counts.
    watch_external: bool = False
    reference: ReferenceParams = field(default_factory=ReferenceParams)
    background: BackgroundParams = field(default_factory=BackgroundParams)
    fingers: FingerParams = field(default_factory=FingerParams)
    morphology: MorphologyParams = field(default_factory=MorphologyParams)
    ellipse: EllipseParams = field(default_factory=EllipseParams)
    flow: FlowParams = field(default_factory=FlowParams)
    filter: FilterParams = field(default_factory=FilterParams)
    stabilise: StabiliseParams = field(default_factory=StabiliseParams)

    def __post_init__(self) -> None:
        _check(self.threshold_px >= 0, "slip.threshold_px", ">= 0", self.threshold_px)
        _check(0 < self.majority <= 1, "slip.majority", "in (0, 1]", self.majority)
        _check(
            0 <= self.horizontal_band_deg < 90,
            "slip.horizontal_band_deg",
            "in [0, 90)",
            self.horizontal_band_deg,
        )
        _check(self.direction_pixels >= 1, "slip.direction_pixels", ">= 1", self.direction_pixels)
        _check(self.vote_pixels >= 0, "slip.vote_pixels", ">= 0", self.vote_pixels)
        _check(
            len(self.layers) >= 1 and all(d >= 1 for d in self.layers),
            "slip.layers",
            "a non-empty list of frame distances >= 1",
            list(self.layers),
        )


@dataclass(frozen=True)
class LabRange:
    """The gripper's colour: an inclusive interval per Lab channel (S2 §3, Algorithm 1).

    Values are OpenCV 8-bit Lab units, each in ``[0, 255]``: ``L = L* * 255 / 100``,
    ``a = a* + 128``, ``b = b* + 128`` (what :func:`cv2.cvtColor` gives for ``uint8``
    RGB). A pixel is gripper-coloured when ``l_min <= L <= l_max`` and the same for a
    and b. S2 §2 sets the range for each gripper from about five images under different
    lighting (``gripsight grasp calibrate``); S2 publishes no values. The defaults fit
    the orange gripper of the synthetic head-camera scene (*gripsight*); calibrate for a
    real gripper. With ``calibration.chroma_normalised`` (the default) a and b are those
    of :func:`gripsight.grasp.segment.normalise_chroma` (chroma scaled to L = 100);
    :data:`PLAIN_LAB_RANGE` is the synthetic gripper's range in plain Lab (the
    ``paper`` preset).
    """

    l_min: Annotated[int, Range(ge=0, le=255)] = 70
    l_max: Annotated[int, Range(ge=0, le=255)] = 200
    a_min: Annotated[int, Range(ge=0, le=255)] = 150
    a_max: Annotated[int, Range(ge=0, le=255)] = 176
    b_min: Annotated[int, Range(ge=0, le=255)] = 158
    b_max: Annotated[int, Range(ge=0, le=255)] = 182

    def __post_init__(self) -> None:
        for channel in ("l", "a", "b"):
            low = getattr(self, f"{channel}_min")
            high = getattr(self, f"{channel}_max")
            for name, value in ((f"{channel}_min", low), (f"{channel}_max", high)):
                _check(
                    not isinstance(value, bool) and isinstance(value, int) and 0 <= value <= 255,
                    f"grasp.gripper_lab.{name}",
                    "an integer in [0, 255]",
                    value,
                )
            _check(
                low <= high,
                f"grasp.gripper_lab.{channel}_min",
                f"<= {channel}_max = {high}",
                low,
            )


@dataclass(frozen=True)
class LabCalibrationParams:
    """How the Lab range is derived from calibration images and masks (S2 §2).

    S2 §2 adjusts the range from about five images; how is not given. Here each
    channel's range runs from the ``low_percentile`` to the ``high_percentile`` of the
    gripper pixels of all images together, widened by ``margin`` on each side, so that a
    few mislabelled mask pixels cannot stretch it (*gripsight*).
    """

    low_percentile: Annotated[float, Range(ge=0, le=100)] = 1.0
    high_percentile: Annotated[float, Range(ge=0, le=100)] = 99.0
    #: Added below the low and above the high percentile, 8-bit Lab units (*gripsight*).
    margin: Annotated[int, Range(ge=0)] = 2
    #: Also added on each side: this many times the channel's median absolute deviation
    #: (MAD) of the gripper pixels, so the margin follows the spread of the calibration
    #: (lighting, noise) rather than a fixed number (*gripsight*; 0 = the fixed margin
    #: alone). Chosen on simulate head views, seed 11.
    mad_k: Annotated[float, Range(ge=0)] = 0.5
    #: Calibrate and segment a and b divided by lightness (``normalise_chroma`` in
    #: ``gripsight.grasp.segment``), so one range holds the gripper under dim and bright
    #: light without holding duller surfaces (*gripsight*; false = S2's plain Lab). The
    #: ``[grasp.gripper_lab]`` a and b bounds are then in those units.
    chroma_normalised: bool = True

    def __post_init__(self) -> None:
        _check(
            0 <= self.low_percentile < self.high_percentile <= 100,
            "grasp.calibration.low_percentile, high_percentile",
            "0 <= low_percentile < high_percentile <= 100",
            (self.low_percentile, self.high_percentile),
        )
        _check(self.margin >= 0, "grasp.calibration.margin", ">= 0", self.margin)
        _check(self.mad_k >= 0, "grasp.calibration.mad_k", ">= 0", self.mad_k)


@dataclass(frozen=True)
class ClosureParams:
    """Held from the gripper's finger readings (``gripper.csv``): the fingers stopped
    between open and closed (:mod:`gripsight.grasp.closure`; *gripsight*, not S2).

    Closures are ``gripper.csv``'s, 0 open and 1 closed; rates are closure units per
    second, from the frames' ``stamp_s``.
    """

    #: How the readings join the camera's verdict. ``"decide"``: on a frame with gripper
    #: readings, they decide and the camera's verdict is reported beside them; without
    #: readings, the camera decides. ``"confirm"``: held needs both. ``"ignore"``: the
    #: camera alone, as S2 (the ``paper`` preset). Chosen on ``gripsight simulate
    #: --world A --camera head``, seed 21; docs/grasp.md has the numbers.
    mode: Literal["decide", "confirm", "ignore"] = "decide"
    #: A closure at or below this is an open gripper.
    open_below: Annotated[float, Range(ge=0, lt=1)] = 0.05
    #: A closure at or above this is a gripper closed on nothing (a thin object held
    #: closer than this reads not held).
    closed_above: Annotated[float, Range(gt=0, le=1)] = 0.95
    #: Closing faster than this is still closing (not yet on the object, or running on
    #: after it left). A full close takes about a second on the simulated gripper
    #: (1.2 per second); 0.05 to 0.4 score alike on world A.
    max_closing_per_s: Annotated[float, Range(ge=0)] = 0.1
    #: Opening faster than this is a release (a grip loosened more slowly, as for a
    #: regrasp, still holds).
    max_opening_per_s: Annotated[float, Range(ge=0)] = 0.5
    #: A change of the closure of at most this between two readings is read as still,
    #: whatever the time between them: one count of an 8-bit position reading is 0.004,
    #: and at 30 frames a second a one-count jitter would read 0.12 per second.
    still_change: Annotated[float, Range(ge=0, lt=1)] = 0.005
    #: Hysteresis on the frames the readings decide (``grasp.enter_frames`` and
    #: ``leave_frames`` stay for the camera's): the readings do not flicker as the
    #: camera's verdict does, so 1 (per frame; on world A 98.3 % against 97.6 % with the
    #: camera's 2 and 3, before ``still_change``).
    enter_frames: Annotated[int, Range(ge=1)] = 1
    leave_frames: Annotated[int, Range(ge=1)] = 1
    #: While held, a closure that moves more than this from where the fingers settled is
    #: a grip that gave way (loosened, or closed further on an object sliding between the
    #: pads): ``gripsight watch`` reports ``slipping`` until the closure is still again.
    #: Set above one count of an 8-bit position reading (0.004), as ``still_change``, not
    #: fitted to any draw; 0 turns it off. docs/grasp.md has what it finds.
    give_way_change: Annotated[float, Range(ge=0, lt=1)] = 0.005
    #: The closure has settled once it has stayed within ``still_change`` of the reading
    #: before for this many readings in a row: the fingers seat on the object for a few
    #: frames after they stop (on world A up to 0.026 some 5 frames on). Chosen on world
    #: A (seeds 21 and 33): 5 fired on 2 of 24 stable trials, 8 to 15 on none.
    settle_readings: Annotated[int, Range(ge=1)] = 10

    def __post_init__(self) -> None:
        _check(self.enter_frames >= 1, "grasp.closure.enter_frames", ">= 1", self.enter_frames)
        _check(self.leave_frames >= 1, "grasp.closure.leave_frames", ">= 1", self.leave_frames)
        _check(
            self.mode in ("decide", "confirm", "ignore"),
            "grasp.closure.mode",
            "one of decide, confirm, ignore",
            self.mode,
        )
        _check(
            0 <= self.open_below < self.closed_above <= 1,
            "grasp.closure.open_below, closed_above",
            "0 <= open_below < closed_above <= 1",
            (self.open_below, self.closed_above),
        )


@dataclass(frozen=True)
class GraspParams:
    """The S2 grasp-status monitor: held or not, from an RGB-D head camera."""

    #: S2 §3 / Algorithm 1: the Lab components of the gripper.
    gripper_lab: LabRange = field(default_factory=LabRange)
    calibration: LabCalibrationParams = field(default_factory=LabCalibrationParams)
    #: The gripper's finger readings, where the frames have them (*gripsight*).
    closure: ClosureParams = field(default_factory=ClosureParams)
    #: S2 §3: a pixel is a depth edge when its depth jumps by more than this to one of
    #: its 8 neighbours: "0.01 depth units (approximately 1 cm)". Pixels bordering
    #: missing depth are edges too (S2 §3, Fig. 7).
    depth_threshold_m: Annotated[float, Range(gt=0)] = 0.01
    #: S2 §3: contact points are between two objects "separated by less than 5 cm".
    contact_threshold_m: Annotated[float, Range(gt=0)] = 0.05
    #: Two surfaces within this many pixels of each other may touch: bridges the
    #: one-pixel gaps in the depth at object borders (*gripsight*; 1 = the 8 immediate
    #: neighbours, as S2 Algorithm 1).
    contact_radius_px: Annotated[int, Range(ge=1)] = 2
    #: A contour starts at the image bottom (S2 §3, Fig. 7) when it reaches this many
    #: rows from it (*gripsight*).
    bottom_margin_px: Annotated[int, Range(ge=0)] = 2
    #: An object is contained between the fingers (S2 §3) when at least this fraction
    #: of its pixels lies inside the convex hull of the gripper (*gripsight*; chosen on
    #: simulate head views, seed 11: a box taller than the fingers shows most of itself
    #: above their hull from a head camera, 0.5 missed those).
    min_inside_fraction: Annotated[float, Range(gt=0, le=1)] = 0.25
    #: Objects smaller than this (depth specks) are ignored (*gripsight*).
    min_object_pixels: Annotated[int, Range(ge=1)] = 30
    #: Fewer gripper pixels than this: the frame is not valid, "no gripper pixels"
    #: (*gripsight*).
    min_gripper_pixels: Annotated[int, Range(ge=1)] = 50
    #: ``held`` when at least this many contact points lie between the fingers. S2
    #: Algorithm 1 reports their presence (1); 20 is *gripsight*'s default, calibrated
    #: on the synthetic head-camera scenes at 640 x 480 on every pixel (see the grasp
    #: tests). Counted on the pixels judged and not scaled by ``pixel_step``: with the
    #: ``"points"`` rule, set ``pixel_step = 1`` (as the ``paper`` preset does).
    min_contact_points: Annotated[int, Range(ge=1)] = 20
    #: How ``held`` is decided: ``"length"`` = contact length in metres along the
    #: gripper-object boundary (each boundary pixel counts depth / fx), at least
    #: ``min_contact_length_m``, and the object at the gripper's depth there;
    #: ``"points"`` = S2 Algorithm 1's pixel count, at least ``min_contact_points``
    #: (the ``paper`` preset).
    contact_rule: Literal["length", "points"] = "length"
    #: ``held`` when the contact boundary is at least this long, metres (*gripsight*;
    #: chosen on ``gripsight simulate --world A --camera head``, seed 21, where 0.01 to
    #: 0.02 score within 0.25 points of each other and 0.03 3.5 points less: the
    #: largest of that plateau, to keep the frames before the pads touch). In metres,
    #: it holds across distances and resolutions, where a pixel count does not.
    min_contact_length_m: Annotated[float, Range(gt=0)] = 0.02
    #: Rule ``"length"``: where no object with depth touches the gripper, a region
    #: without depth readings between the fingers at least this wide (metres at the
    #: gripper's depth) counts as an object at the gripper's depth, so its contact is
    #: measured as any object's: a transparent object, which the depth camera sees
    #: through or reads nothing on (*gripsight*; 0 turns it off, as the ``paper``
    #: preset). Chosen on ``gripsight simulate --world A --camera head``, seed 21,
    #: camera alone: off 79.7 %, 0.01 m 89.1 %, 0.015 m 91.5 %, 0.02 m 90.3 %,
    #: 0.025 m 87.0 %, 0.03 m 85.6 % (see docs/grasp.md).
    hole_min_width_m: Annotated[float, Range(ge=0)] = 0.015
    #: Rule ``"length"``: a gripper boundary pixel touches the object when an object
    #: pixel next to it is no more than this many metres nearer or farther (object and
    #: gripper at one depth; *gripsight*, chosen on simulate head views, seed 11, where
    #: 0.01 to 0.03 differ by 3 of 360 frames; 0.03 also keeps the 1 to 3 cm steps of
    #: the procedural scenes, where a finger face stands in front of the box).
    max_contact_gap_m: Annotated[float, Range(gt=0)] = 0.03
    #: ... and when the boundary pixel is within this many metres behind the nearest
    #: part of the gripper (its 5th depth percentile): contacts far behind the gripper
    #: (a wall or floor of its colour) do not count. About an arm's reach, not a
    #: gripper's size: a gripper of the arm's colour is isolated with the arm, whose
    #: near end is then its nearest part (*gripsight*; chosen on ``gripsight simulate
    #: --world A --camera head``, seed 21, camera alone: 0.15 m 70.9 %, 0.3 and 0.5 m
    #: 73.8 %, 1 m and 10 m 74.6 %; see docs/grasp.md).
    gripper_depth_band_m: Annotated[float, Range(gt=0)] = 1.0
    #: Focal length used when the camera intrinsics are unknown: from this horizontal
    #: field of view, degrees (S2 §4 used a Kinect, whose depth camera sees 57 deg).
    assumed_hfov_deg: Annotated[float, Range(gt=0, lt=180)] = 57.0
    #: The per-frame colour check: a frame whose gripper pixels have their median L
    #: this far from the middle of the calibrated L range, as a fraction of its half
    #: width, gets the reason "gripper colour off calibration" (*gripsight*).
    max_l_shift_fraction: Annotated[float, Range(gt=0)] = 0.8
    #: Hysteresis: the held state is entered after this many consecutive held frames
    #: (*gripsight*; 1 = per frame). Latency ``enter_frames - 1`` frames.
    enter_frames: Annotated[int, Range(ge=1)] = 2
    #: ... and left after this many consecutive not-held frames (*gripsight*).
    leave_frames: Annotated[int, Range(ge=1)] = 3
    #: How the gripper is told from other gripper-coloured pixels. ``"arm"``: S2 §3, the
    #: gripper-coloured regions on the depth contours that start at the image bottom
    #: (the ``paper`` preset). ``"colour"``: the largest gripper-coloured region of the
    #: frame, with the regions of at least ``join_fraction`` of its size beside it
    #: (*gripsight*; needs no depth contour, so an arm passing in front of the gripper,
    #: or a gripper not joined to the arm in the image, does not lose it; and the depth
    #: is read only around the gripper: the fastest). ``"both"``: S2's rule, and the
    #: colour's where S2's finds no gripper (*gripsight*; chosen on simulate head views
    #: of worlds A and B, where colour alone beat S2's rule on A and lost to it on B,
    #: whose backgrounds share the gripper's colours, and ``"both"`` beat S2's rule on
    #: both; docs/grasp.md has the numbers).
    gripper_isolation: Literal["both", "colour", "arm"] = "both"
    #: Isolation ``"colour"`` (and ``"both"``'s fallback): the regions are first found
    #: on every this-many-th pixel of every this-many-th row, then followed at full
    #: resolution (*gripsight*).
    search_step_px: Annotated[int, Range(ge=1, le=16)] = 2
    #: Isolation ``"colour"``: a gripper-coloured region at least this fraction of the
    #: largest one's size, whose box meets the largest's box grown by half its larger
    #: side, is gripper too (a finger cut off from the palm by an occluder; *gripsight*).
    join_fraction: Annotated[float, Range(gt=0, le=1)] = 0.2
    #: Also compute the Lab mask and the raw contact points outside the arm contour's
    #: bounding box, for pictures like S2 Fig. 10 (*gripsight*). The verdict is the same
    #: either way; ``false`` computes them only where they can change it.
    full_frame_masks: bool = False
    #: The monitor works on every this-many-th pixel of every this-many-th row. The
    #: pixel parameters above (``contact_radius_px``, ``bottom_margin_px``,
    #: ``min_object_pixels``, ``min_gripper_pixels``, ``search_step_px``) are for the
    #: whole frame and are scaled to it; the held rule is in metres (the ``"points"``
    #: rule's ``min_contact_points`` is not scaled). The masks, pixel
    #: counts and contact points of a ``GraspStatus`` are at that resolution
    #: (``GraspStatus.pixel_step``; ``grasp.monitor.at_frame_size`` scales a mask back).
    #: *gripsight*, chosen on ``gripsight simulate --world A --camera head``, seed 21,
    #: camera alone: 1 (every pixel, S2 and the ``paper`` preset) 74.6 %, 2 79.7 %, 3
    #: 78.9 %; see docs/grasp.md.
    pixel_step: Annotated[int, Range(ge=1, le=8)] = 2

    def __post_init__(self) -> None:
        _check(self.depth_threshold_m > 0, "grasp.depth_threshold_m", "> 0", self.depth_threshold_m)
        _check(1 <= self.pixel_step <= 8, "grasp.pixel_step", "in 1..8", self.pixel_step)
        _check(
            self.contact_threshold_m > self.depth_threshold_m,
            "grasp.contact_threshold_m",
            f"> depth_threshold_m = {self.depth_threshold_m}",
            self.contact_threshold_m,
        )
        _check(
            self.contact_radius_px >= 1, "grasp.contact_radius_px", ">= 1", self.contact_radius_px
        )
        _check(self.bottom_margin_px >= 0, "grasp.bottom_margin_px", ">= 0", self.bottom_margin_px)
        _check(
            0 < self.min_inside_fraction <= 1,
            "grasp.min_inside_fraction",
            "in (0, 1]",
            self.min_inside_fraction,
        )
        _check(
            self.min_object_pixels >= 1, "grasp.min_object_pixels", ">= 1", self.min_object_pixels
        )
        _check(
            self.min_gripper_pixels >= 1,
            "grasp.min_gripper_pixels",
            ">= 1",
            self.min_gripper_pixels,
        )
        _check(
            self.min_contact_points >= 1,
            "grasp.min_contact_points",
            ">= 1",
            self.min_contact_points,
        )
        _check(
            self.contact_rule in ("length", "points"),
            "grasp.contact_rule",
            "one of length, points",
            self.contact_rule,
        )
        _check(
            self.hole_min_width_m >= 0, "grasp.hole_min_width_m", ">= 0", self.hole_min_width_m
        )
        _check(self.enter_frames >= 1, "grasp.enter_frames", ">= 1", self.enter_frames)
        _check(self.leave_frames >= 1, "grasp.leave_frames", ">= 1", self.leave_frames)
        _check(
            self.gripper_isolation in ("both", "colour", "arm"),
            "grasp.gripper_isolation",
            "one of both, colour, arm",
            self.gripper_isolation,
        )
        _check(
            1 <= self.search_step_px <= 16,
            "grasp.search_step_px",
            "in [1, 16]",
            self.search_step_px,
        )
        _check(0 < self.join_fraction <= 1, "grasp.join_fraction", "in (0, 1]", self.join_fraction)


@dataclass(frozen=True)
class RegionParams:
    """The part of a tactile image that shows the marker array (S1 §2.3: "each frame was
    cropped to focus the FOV on the pin array using a mask": a rectangle for the webcam,
    a circle for the fibrescope)."""

    #: ``"none"`` uses the whole image.
    shape: Literal["none", "rectangle", "circle"] = "none"
    #: Rectangle: ``[x0, y0, x1, y1]`` in pixels, x1 and y1 exclusive.
    box_px: tuple[Annotated[int, Range(ge=0)], ...] = ()
    #: Circle: ``[cx, cy]`` in pixels; empty for the image centre.
    centre_px: tuple[Annotated[float, Range(ge=0)], ...] = ()
    #: Circle radius in pixels; 0 for the largest circle inside the image.
    radius_px: Annotated[float, Range(ge=0)] = 0.0

    def __post_init__(self) -> None:
        if self.shape == "rectangle":
            box = self.box_px
            _check(
                len(box) == 4 and box[2] > box[0] and box[3] > box[1] and min(box) >= 0,
                "tactile.preprocess.region.box_px",
                "[x0, y0, x1, y1] with x1 > x0 >= 0 and y1 > y0 >= 0",
                list(box),
            )
        _check(
            len(self.centre_px) in (0, 2),
            "tactile.preprocess.region.centre_px",
            "[] or [cx, cy]",
            list(self.centre_px),
        )
        _check(self.radius_px >= 0, "tactile.preprocess.region.radius_px", ">= 0", self.radius_px)


@dataclass(frozen=True)
class TactilePreprocessParams:
    """S1 §2.3: grey levels, optional brightening, a region mask, optional binarising."""

    #: Brightening, ``grey * gain + offset`` clipped to 0..255. S1 §2.3 brightened the
    #: fibrescope's frames without giving the amount; 1 and 0 leave them unchanged.
    brighten_gain: Annotated[float, Range(gt=0)] = 1.0
    brighten_offset: Annotated[float, Range(ge=-255, le=255)] = 0.0
    #: S1 §2.3 compares grey-level and binary images; grey levels tracked better (§3).
    binary: bool = False
    #: S1 §2.3: 100 for the webcam, 50 for the fibrescope. A pixel above it is white.
    threshold: Annotated[int, Range(ge=0, le=255)] = 100
    #: S1 §2.3: opening then closing with a k x k kernel of ones, 4 for the webcam and
    #: 2 for the fibrescope.
    kernel_px: Annotated[int, Range(ge=1)] = 4
    region: RegionParams = field(default_factory=RegionParams)
    #: The trackers see each grey frame with its region standardised to mean 128 and
    #: standard deviation 40, so a camera's exposure changes do not read as motion
    #: (*gripsight*; S1 §2.4.1 assumes constant illumination). Brightness is measured
    #: before this. Binary frames are never standardised.
    normalise: bool = True

    def __post_init__(self) -> None:
        _check(
            self.brighten_gain > 0, "tactile.preprocess.brighten_gain", "> 0", self.brighten_gain
        )
        _check(
            0 <= self.threshold <= 255, "tactile.preprocess.threshold", "in 0..255", self.threshold
        )
        _check(self.kernel_px >= 1, "tactile.preprocess.kernel_px", ">= 1", self.kernel_px)


@dataclass(frozen=True)
class LKParams:
    """Lucas-Kanade tracking of Shi-Tomasi corners against a reference frame (S1 §2.4.1).

    S1 names the method (OpenCV's ``goodFeaturesToTrack`` and ``calcOpticalFlowPyrLK``)
    but not its settings; the values here are OpenCV's sample values unless marked.
    """

    #: Shi-Tomasi corners detected on the reference frame.
    max_corners: Annotated[int, Range(ge=1)] = 300
    quality_level: Annotated[float, Range(gt=0, lt=1)] = 0.01
    min_distance_px: Annotated[float, Range(ge=0)] = 7.0
    block_size_px: Annotated[int, Range(ge=3)] = 7
    #: Lucas-Kanade window, pixels.
    win_size_px: Annotated[int, Range(ge=3)] = 21
    #: Pyramid levels above the full image. A marker array is periodic: on a level
    #: coarser than its pitch, neighbouring markers alias and points lock onto the wrong
    #: one (3, OpenCV's sample value, did so on 20 px arrays); 2 did not (*gripsight*).
    max_level: Annotated[int, Range(ge=0)] = 2
    #: Fewer levels where the pitch is small: the coarsest level used keeps the pitch at
    #: least this many pixels (a 6 px array is tracked on the full image only, a 12 px
    #: one with one level, 24 px with two); *gripsight*, 0 always uses ``max_level``.
    min_level_pitch_px: Annotated[float, Range(ge=0)] = 4.0
    max_iterations: Annotated[int, Range(ge=1)] = 30
    epsilon: Annotated[float, Range(gt=0)] = 0.01
    #: Search each point a second time from where the previous frame found it, and
    #: keep that result only where it is the better: the same answer as the search from
    #: the reference with a lower forward-backward error, or a different pin in a stream
    #: that has shown itself continuous (see ``continuity_fraction``). Every frame is
    #: also searched from the reference positions, so independent presses and skipped
    #: frames are measured on their own merits (*gripsight*; S1 searches from the
    #: reference only).
    from_previous: bool = True
    #: Forward-backward check: a point tracked to the frame and back (the backward
    #: search starting as far from its answer as the forward one did) must land within
    #: this many pixels of where it started, or it is not counted on that frame
    #: (*gripsight*; 0 turns the check off and keeps what LK's status keeps, as S1).
    fb_max_error_px: Annotated[float, Range(ge=0)] = 0.5
    #: Drop a point whose displacement differs from the median of its ``neighbours``
    #: nearest points' by more than this fraction of the marker pitch, after searching
    #: it again from their displacement: a point one pin off differs by a whole pitch
    #: (*gripsight*; 0 turns the check off). 1/3 leaves a third of a pitch for real
    #: differences between neighbours (rotation, dilation, the contact's edge).
    max_neighbour_fraction: Annotated[float, Range(ge=0)] = 1.0 / 3.0
    neighbours: Annotated[int, Range(ge=2)] = 6
    #: The marker pitch in pixels; 0 measures it on the reference frame (the first ring
    #: of its autocorrelation).
    pitch_px: Annotated[float, Range(ge=0)] = 0.0
    #: When the searches from the reference and from the previous frame land a pin
    #: apart, the images cannot tell which is right; the previous frame's is taken when
    #: the field's median moved less than this fraction of the pitch on each of the last
    #: ``continuity_frames`` frames (a video), else the reference's (independent
    #: presses: their shear moves more between frames). *gripsight*, chosen on the
    #: synthetic TacTip-like sets of ``benchmarks/tactile_accuracy.py``, seed 1
    #: (video steps up to about 0.15 pitch, presses a median of about 0.4); reported on
    #: seeds 3-4 in ``docs/tactile.md``.
    continuity_fraction: Annotated[float, Range(ge=0)] = 0.25
    continuity_frames: Annotated[int, Range(ge=1)] = 3
    #: When fewer than this fraction of the reference's points are found on a frame, new
    #: corners are found in it and tracked back to the reference (*gripsight*; 0 never
    #: re-detects, the default: every reference point is looked for on every frame, so
    #: lost points come back by themselves).
    redetect_fraction: Annotated[float, Range(ge=0, lt=1)] = 0.0

    def __post_init__(self) -> None:
        _check(self.max_corners >= 1, "tactile.lk.max_corners", ">= 1", self.max_corners)
        _check(
            0 < self.quality_level < 1, "tactile.lk.quality_level", "in (0, 1)", self.quality_level
        )
        _check(
            self.min_distance_px >= 0, "tactile.lk.min_distance_px", ">= 0", self.min_distance_px
        )
        _check(self.block_size_px >= 3, "tactile.lk.block_size_px", ">= 3", self.block_size_px)
        _check(self.win_size_px >= 3, "tactile.lk.win_size_px", ">= 3", self.win_size_px)
        _check(self.max_level >= 0, "tactile.lk.max_level", ">= 0", self.max_level)
        _check(
            self.min_level_pitch_px >= 0,
            "tactile.lk.min_level_pitch_px",
            ">= 0",
            self.min_level_pitch_px,
        )
        _check(self.max_iterations >= 1, "tactile.lk.max_iterations", ">= 1", self.max_iterations)
        _check(self.epsilon > 0, "tactile.lk.epsilon", "> 0", self.epsilon)
        _check(
            self.fb_max_error_px >= 0, "tactile.lk.fb_max_error_px", ">= 0", self.fb_max_error_px
        )
        _check(
            self.max_neighbour_fraction >= 0,
            "tactile.lk.max_neighbour_fraction",
            ">= 0",
            self.max_neighbour_fraction,
        )
        _check(self.neighbours >= 2, "tactile.lk.neighbours", ">= 2", self.neighbours)
        _check(self.pitch_px >= 0, "tactile.lk.pitch_px", ">= 0", self.pitch_px)
        _check(
            self.continuity_fraction >= 0,
            "tactile.lk.continuity_fraction",
            ">= 0",
            self.continuity_fraction,
        )
        _check(
            self.continuity_frames >= 1,
            "tactile.lk.continuity_frames",
            ">= 1",
            self.continuity_frames,
        )
        _check(
            0 <= self.redetect_fraction < 1,
            "tactile.lk.redetect_fraction",
            "in [0, 1)",
            self.redetect_fraction,
        )


@dataclass(frozen=True)
class BlobParams:
    """OpenCV's SimpleBlobDetector on the markers, matched to the reference (S1 §2.4.2).

    S1 gives no detector settings; these are OpenCV's defaults except where marked.
    """

    #: Marker polarity: ``"dark"`` markers on a bright skin (GelSight), ``"bright"`` pins
    #: on a dark skin (TacTip, S1's pillow), ``"auto"`` decided from the reference frame.
    marker: Literal["auto", "dark", "bright"] = "auto"
    min_threshold: Annotated[float, Range(ge=0, le=255)] = 10.0
    max_threshold: Annotated[float, Range(ge=0, le=255)] = 220.0
    threshold_step: Annotated[float, Range(gt=0)] = 10.0
    #: Marker area in pixels (*gripsight*: OpenCV's minimum of 25 misses small markers).
    min_area_px: Annotated[float, Range(gt=0)] = 8.0
    max_area_px: Annotated[float, Range(gt=0)] = 5000.0
    min_circularity: Annotated[float, Range(ge=0, le=1)] = 0.6
    #: Markers are paired with blobs (a global assignment after the common shift) no
    #: farther than this from where they are expected (*gripsight*); 0 for half the
    #: markers' pitch on the reference frame (the median distance to the nearest
    #: neighbour), so that a marker is never paired with its neighbour's blob.
    max_match_px: Annotated[float, Range(ge=0)] = 0.0

    def __post_init__(self) -> None:
        _check(
            0 <= self.min_threshold < self.max_threshold <= 255,
            "tactile.blob.min_threshold, max_threshold",
            "0 <= min_threshold < max_threshold <= 255",
            (self.min_threshold, self.max_threshold),
        )
        _check(self.threshold_step > 0, "tactile.blob.threshold_step", "> 0", self.threshold_step)
        _check(
            0 < self.min_area_px < self.max_area_px,
            "tactile.blob.min_area_px, max_area_px",
            "0 < min_area_px < max_area_px",
            (self.min_area_px, self.max_area_px),
        )
        _check(
            0 <= self.min_circularity <= 1,
            "tactile.blob.min_circularity",
            "in [0, 1]",
            self.min_circularity,
        )
        _check(self.max_match_px >= 0, "tactile.blob.max_match_px", ">= 0", self.max_match_px)


@dataclass(frozen=True)
class TactileSlipParams:
    """A slip decision from the tracked markers (*gripsight*; not in S1).

    See ``docs/tactile.md`` for how each value was chosen.
    """

    #: Frames at the start of a stream that are not measured; the tracker's reference is
    #: the first frame after them. The GelSight Mini clips' frames 0-5 are often stale or
    #: garbled (shared/data/tactile/gelsight README): 6.
    warmup_frames: Annotated[int, Range(ge=0)] = 6
    #: The features compare each frame with the one this many frames before.
    window_frames: Annotated[int, Range(ge=1)] = 5
    #: The features are averaged over this many judged frames before the model sees them:
    #: 15 among 1, 5, 10, 15, 20, 30 tried on the shared GelSight Mini clips (docs/tactile.md).
    smooth_frames: Annotated[int, Range(ge=1)] = 15
    #: A marker displaced from the reference by more than this, pixels, is in the contact.
    contact_px: Annotated[float, Range(gt=0)] = 1.0
    #: A frame slips when its slip probability exceeds this (a probability in [0, 1];
    #: the name keeps the slip evaluation's ``threshold_px`` key).
    threshold_px: Annotated[float, Range(gt=0, lt=1)] = 0.5

    def __post_init__(self) -> None:
        _check(self.warmup_frames >= 0, "tactile.slip.warmup_frames", ">= 0", self.warmup_frames)
        _check(self.window_frames >= 1, "tactile.slip.window_frames", ">= 1", self.window_frames)
        _check(self.smooth_frames >= 1, "tactile.slip.smooth_frames", ">= 1", self.smooth_frames)
        _check(self.contact_px > 0, "tactile.slip.contact_px", "> 0", self.contact_px)
        _check(
            0 < self.threshold_px < 1, "tactile.slip.threshold_px", "in (0, 1)", self.threshold_px
        )


@dataclass(frozen=True)
class TactileEvaluationParams:
    """Tracked signals against robot ground truth (S1 §2.2.2 and §3)."""

    #: S1 §2.2.2: "the zxy sequence was assumed for the robot arm" (scipy's convention:
    #: lower case extrinsic).
    euler_sequence: str = "zxy"
    #: S1 Eq. 4: the robot frame to the pillow frame, Rot(x, 180 deg) x Rot(z, -90 deg),
    #: row by row.
    frame_rotation: tuple[Annotated[float, Range(ge=-1, le=1)], ...] = (
        0.0,
        1.0,
        0.0,
        1.0,
        0.0,
        0.0,
        0.0,
        0.0,
        -1.0,
    )
    #: ``estimate:truth`` pairs to correlate; S1 §3: LK's and the blobs' x displacement
    #: against the rotation about the pillow's y axis, brightness against z. Prefix an
    #: estimate with ``-`` when it should fall as the truth rises.
    pairs: tuple[str, ...] = ("lk_dx_px:ry_deg", "blob_dx_px:ry_deg", "brightness:tz_m")
    #: Lags searched each way, seconds (S1 §3 saw about 2 s of hysteresis).
    max_lag_s: Annotated[float, Range(ge=0)] = 3.0

    def __post_init__(self) -> None:
        _check(
            len(self.frame_rotation) == 9,
            "tactile.evaluation.frame_rotation",
            "9 numbers, a 3 x 3 matrix row by row",
            list(self.frame_rotation),
        )
        for pair in self.pairs:
            _check(
                pair.count(":") == 1,
                "tactile.evaluation.pairs",
                "items like 'lk_dx_px:ry_deg'",
                pair,
            )
        _check(self.max_lag_s >= 0, "tactile.evaluation.max_lag_s", ">= 0", self.max_lag_s)


@dataclass(frozen=True)
class TactileParams:
    """S1: motion of what presses on an optical tactile skin, from its marker array."""

    #: The frame every displacement is measured from (S1 §2.4.1: "the reference frame
    #: was the first frame of the video").
    reference_frame: Annotated[int, Range(ge=0)] = 0
    preprocess: TactilePreprocessParams = field(default_factory=TactilePreprocessParams)
    lk: LKParams = field(default_factory=LKParams)
    blob: BlobParams = field(default_factory=BlobParams)
    slip: TactileSlipParams = field(default_factory=TactileSlipParams)
    evaluation: TactileEvaluationParams = field(default_factory=TactileEvaluationParams)

    def __post_init__(self) -> None:
        _check(self.reference_frame >= 0, "tactile.reference_frame", ">= 0", self.reference_frame)


@dataclass(frozen=True)
class VisionMotionParams:
    """Corners, tracking, depth checks and RANSAC of the camera's object-motion estimate.

    The corner settings are OpenCV's sample values (as :class:`~gripsight.config.LKParams`)
    with more corners; the depth-noise model is from the literature (below); the rest are
    *gripsight*'s.

    The depth thresholds follow the depth: a stereo or structured-light camera's depth
    noise grows with the square of the distance, ``sigma_z(z) = depth_noise_floor_m +
    depth_noise_per_m * z**2`` (z in metres), so one setting serves a camera at 0.2 m and
    at 3 m.
    """

    #: Shi-Tomasi corners detected on the object in the reference frame.
    max_corners: int = 400
    quality_level: float = 0.01
    min_distance_px: float = 7.0
    #: Depth noise (standard deviation) at zero distance, metres: the 1.2 mm floor of
    #: Nguyen, Izadi and Lovell 2012 ("Modeling Kinect sensor noise for improved 3D
    #: reconstruction and tracking", 3DIMPVT, axial noise ``0.0012 + 0.0019 (z - 0.4)^2``
    #: m); also above the 0.29 mm of 1 mm depth units.
    depth_noise_floor_m: float = 0.0012
    #: Growth of the depth noise with the square of the distance, 1/m (``sigma_z``
    #: gains this times ``z^2``): 0.0019 from the same paper, 0.19 % of the distance at
    #: 1 m, within the 0.1-0.2 % at 1 m of Intel RealSense D4xx stereo cameras (Intel,
    #: "Tuning depth cameras for best performance": RMS error = z^2 x subpixel /
    #: (focal length x baseline)).
    depth_noise_per_m: float = 0.0019
    #: RANSAC inlier distance between a point's predicted and measured 3-D position, in
    #: standard deviations of their difference, ``sqrt(sigma_z(z_from)^2 +
    #: sigma_z(z_to)^2)`` (5.8 mm at 0.3 m, 13 mm at 1 m, 55 mm at 2.5 m).
    ransac_threshold_sigmas: float = 3.0
    #: RANSAC samples per estimate.
    ransac_iterations: int = 300
    #: Fewest inliers a motion needs; fewer tracked points give ``valid=False``.
    min_inliers: int = 8
    #: Least-squares solver of :func:`~gripsight.motion.registration.estimate_rigid_motion`.
    method: Literal["svd", "horn"] = "svd"
    #: Seed of RANSAC's samples.
    seed: int = 0
    #: A depth edge (an object border or a hole, whose depth mixes two surfaces): the
    #: window-mean depth around a point varies by more than this many ``sigma_z`` of its
    #: nearest value, or a pixel there has no reading (11 mm at 0.3 m, 25 mm at 1 m,
    #: 105 mm at 2.5 m; :func:`~gripsight.motion.vision.depth_edges`). Points on edges in
    #: either frame are dropped.
    depth_jump_sigmas: float = 8.0
    #: Side of the square window whose mean depth a point is back-projected with,
    #: pixels (odd; 1: the depth at the point alone). The mean of a plane is the plane's
    #: depth at the centre, and independent noise shrinks by the side.
    depth_window_px: int = 5
    #: Corners are looked for only this far inside the mask and from depth edges and
    #: missing depth in the reference frame, pixels, so that LK's window
    #: (``lk.win_size_px``, 21 px) sees one surface moving one way (half the window,
    #: *gripsight*: nearer ones follow the background partly and were off by pixels on
    #: the synthetic plate).
    edge_margin_px: int = 10
    #: Where to look for corners: ``"nearest"``, the nearest surface (the depth image cut
    #: at its depth edges into connected pieces; the nearest by median depth of those
    #: that give at least ``min_inliers`` corners: the held object in front of the table,
    #: background and clutter; untextured fingers give none); ``"depth"``: pixels with
    #: depth below ``max_depth_m`` (S0 §2.2's depth background removal; corners must stay
    #: near in the current frame too); ``"none"``: every pixel with a depth reading
    #: (RANSAC follows whichever surface has the most corners).
    mask: Literal["nearest", "depth", "none"] = "nearest"
    #: Nearest-object depth limit of ``mask="depth"``, metres.
    max_depth_m: float = 0.5
    #: What each frame is measured against: ``"keyframe"``, a reference frame kept while
    #: it still tracks (so a held object's pose does not drift with the depth noise of
    #: every frame pair), replaced by the previous frame when fewer than
    #: ``keyframe_min_inlier_fraction`` of its corners remain inliers; ``"previous"``: the
    #: previous frame (S3's adjacent states).
    reference: Literal["keyframe", "previous"] = "keyframe"
    keyframe_min_inlier_fraction: float = 0.5
    #: Window, pyramid, stopping criteria and forward-backward check of the tracking; its
    #: corner settings are replaced by the ones above.
    lk: LKParams = field(default_factory=LKParams)

    def __post_init__(self) -> None:
        _check(self.max_corners >= 1, "motion.vision.max_corners", ">= 1", self.max_corners)
        _check(
            0 < self.quality_level < 1,
            "motion.vision.quality_level",
            "in (0, 1)",
            self.quality_level,
        )
        _check(
            self.min_distance_px >= 0, "motion.vision.min_distance_px", ">= 0", self.min_distance_px
        )
        for name in ("depth_noise_floor_m", "depth_noise_per_m"):
            _check(getattr(self, name) >= 0, f"motion.vision.{name}", ">= 0", getattr(self, name))
        _check(
            self.depth_noise_floor_m + self.depth_noise_per_m > 0,
            "motion.vision.depth_noise_floor_m",
            "> 0 where depth_noise_per_m is 0",
            self.depth_noise_floor_m,
        )
        for name in ("ransac_threshold_sigmas", "depth_jump_sigmas"):
            _check(getattr(self, name) > 0, f"motion.vision.{name}", "> 0", getattr(self, name))
        _check(
            self.ransac_iterations >= 1,
            "motion.vision.ransac_iterations",
            ">= 1",
            self.ransac_iterations,
        )
        _check(self.min_inliers >= 3, "motion.vision.min_inliers", ">= 3", self.min_inliers)
        _check(
            self.method in ("svd", "horn"), "motion.vision.method", "'svd' or 'horn'", self.method
        )
        _check(
            self.depth_window_px >= 1 and self.depth_window_px % 2 == 1,
            "motion.vision.depth_window_px",
            "an odd number >= 1",
            self.depth_window_px,
        )
        _check(
            self.edge_margin_px >= 0, "motion.vision.edge_margin_px", ">= 0", self.edge_margin_px
        )
        _check(
            self.mask in ("nearest", "depth", "none"),
            "motion.vision.mask",
            "'nearest', 'depth' or 'none'",
            self.mask,
        )
        _check(self.max_depth_m > 0, "motion.vision.max_depth_m", "> 0", self.max_depth_m)
        _check(
            self.reference in ("keyframe", "previous"),
            "motion.vision.reference",
            "'keyframe' or 'previous'",
            self.reference,
        )
        _check(
            0 <= self.keyframe_min_inlier_fraction <= 1,
            "motion.vision.keyframe_min_inlier_fraction",
            "in [0, 1]",
            self.keyframe_min_inlier_fraction,
        )

    @property
    def corner_params(self) -> LKParams:
        """:attr:`lk` with this object's corner settings."""
        return dataclasses.replace(
            self.lk,
            max_corners=self.max_corners,
            quality_level=self.quality_level,
            min_distance_px=self.min_distance_px,
        )


@dataclass(frozen=True)
class MotionParams:
    """S3: the object's rigid motion between states from slip sensors at the contacts."""

    #: S3 "Calculating of R and T": SVD (Kabsch) or Horn's unit quaternion; both give the
    #: same least-squares answer.
    method: Literal["svd", "horn"] = "svd"
    #: Solve the sensors' in-plane model exactly after the registration (*gripsight*):
    #: S3 registers the contacts as if they did not move along the fingers' normals.
    refine: bool = True
    #: Euler angles of the track, scipy's convention (lower case extrinsic).
    euler_sequence: str = "xyz"
    vision: VisionMotionParams = field(default_factory=VisionMotionParams)

    def __post_init__(self) -> None:
        letters = self.euler_sequence.lower()
        _check(
            len(letters) == 3 and set(letters) == {"x", "y", "z"},
            "motion.euler_sequence",
            "three different axes such as xyz or ZXY",
            self.euler_sequence,
        )


@dataclass(frozen=True)
class Config:
    """The whole configuration tree."""

    slip: SlipParams = field(default_factory=SlipParams)
    grasp: GraspParams = field(default_factory=GraspParams)
    tactile: TactileParams = field(default_factory=TactileParams)
    motion: MotionParams = field(default_factory=MotionParams)


Preset = Literal["gripsight", "paper"]


def preset_config(preset: Preset = "gripsight") -> Config:
    """The configuration a preset starts from.

    ``gripsight`` is :class:`Config`'s defaults. ``paper`` is the published pipelines as
    written, with every *gripsight* addition off: for S0, Farneback on the full frame at
    full size, every layer run, the mean-direction horizontal test, and a frame without
    depth reported invalid; for S2, the gripper found on the depth contours from the
    image bottom, contacts between immediate neighbours only and held on any contact
    point (a pixel count), each frame on its own; for S1, Lucas-Kanade
    from the reference position on every frame without the forward-backward check,
    re-detection or contrast normalising; for S3, the registration without the in-plane
    refinement.

    Examples
    --------
    >>> preset_config("paper").slip.flow.crop_to_mask
    False
    """
    if preset == "gripsight":
        return Config()
    if preset == "paper":
        slip = SlipParams()
        return Config(
            slip=replace(
                slip,
                method="layers",
                threshold_px=1.0,
                horizontal_test="mean",
                early_stop=False,
                watch_external=True,  # S0 judges slip from an external camera
                min_magnitude_px=0.0,
                vote_pixels=0,  # every mask pixel votes, as S0
                background=replace(slip.background, missing_depth="invalid"),
                flow=FlowParams(method="farneback", crop_to_mask=False, scale=1.0),
            ),
            # S2 Algorithm 1: immediate neighbours, any contact point means held.
            grasp=replace(
                GraspParams(),
                contact_radius_px=1,
                pixel_step=1,
                min_contact_points=1,
                gripper_lab=PLAIN_LAB_RANGE,
                calibration=LabCalibrationParams(mad_k=0.0, chroma_normalised=False),
                contact_rule="points",
                hole_min_width_m=0.0,
                gripper_isolation="arm",
                enter_frames=1,
                leave_frames=1,
                # S2 judges from the frame alone: no finger readings, so no grip giving way.
                closure=ClosureParams(mode="ignore", give_way_change=0.0),
            ),
            # S1 §2.4.1: every frame searched from the reference, no consistency check,
            # corners found once.
            tactile=replace(
                TactileParams(),
                preprocess=TactilePreprocessParams(normalise=False),
                lk=replace(
                    LKParams(),
                    from_previous=False,
                    fb_max_error_px=0.0,
                    max_neighbour_fraction=0.0,
                    min_level_pitch_px=0.0,
                    redetect_fraction=0.0,
                ),
            ),
            # S3: the registration alone.
            motion=replace(MotionParams(), refine=False),
        )
    raise ConfigError(f"preset: expected one of gripsight, paper, got {preset!r}")


def _check(ok: bool, name: str, expected: str, got: object) -> None:
    if not ok:
        raise ConfigError(f"{name}: expected {expected}, got {got!r}")


#: The synthetic gripper's colour in plain OpenCV 8-bit Lab (S2's segmentation).
PLAIN_LAB_RANGE = LabRange(l_min=70, l_max=200, a_min=162, a_max=190, b_min=166, b_max=202)


# --------------------------------------------------------------------------- loading

T = TypeVar("T")


def load_config(
    path: str | Path | None = None,
    overrides: Iterable[str] = (),
    *,
    preset: Preset = "gripsight",
) -> Config:
    """Read a TOML configuration file and ``key=value`` overrides onto a preset.

    Parameters
    ----------
    path : path or None
        TOML file; None for the preset alone. Keys it leaves out keep the preset's value.
    overrides : iterable of str
        ``dotted.key=value`` strings; the value is read as TOML (``1.5``, ``true``,
        ``[1, 2]``, ``"dis"``) and, failing that, as a bare string.
    preset : {"gripsight", "paper"}
        What the file and overrides apply to (see :func:`preset_config`).

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        The file cannot be read or parsed, a key is unknown, or a value has the wrong type.
    """
    config = preset_config(preset)
    if path is not None:
        data = read_toml(path)
        try:
            config = _build(Config, _deep_merge(config_to_dict(config), data), "")
        except ConfigError as err:
            raise ConfigError(f"{path}: {err}") from None
    return apply_overrides(config, overrides)


def read_toml(path: str | Path, what: str = "configuration file") -> dict[str, Any]:
    """The tables of a TOML file; ``ConfigError`` naming the file and ``what`` it is.

    Only a regular file is opened: a folder, a FIFO or a device is refused first, so
    that a pipe nobody writes to cannot hang the reader.
    """
    check_regular_file(path, what, error=ConfigError)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: no such {what}") from err
    except OSError as err:
        raise ConfigError(f"{path}: cannot read: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{path}: expected UTF-8 TOML text, got undecodable bytes at byte {err.start}"
        ) from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from err
    except RecursionError as err:
        raise ConfigError(f"{path}: not valid TOML: arrays or tables nested too deeply") from err


def apply_overrides(config: Config, overrides: Iterable[str]) -> Config:
    """Return ``config`` with ``dotted.key=value`` overrides applied."""
    overrides = list(overrides)
    if not overrides:
        return config
    data = config_to_dict(config)
    for item in overrides:
        _merge_override(data, item)
    try:
        return _build(Config, data, "")
    except ConfigError as err:
        raise ConfigError(f"--set: {err}") from None


def _deep_merge(base: dict[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``top``'s values on it, tables merged key by key."""
    out = dict(base)
    for key, value in top.items():
        below = out.get(key)
        if isinstance(value, Mapping) and isinstance(below, dict):
            out[key] = _deep_merge(below, value)
        else:
            out[key] = value
    return out


def _merge_override(data: dict[str, Any], item: str) -> None:
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set {item!r}: expected key=value, e.g. slip.threshold_px=1.5")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        value = raw.strip()
    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"--set {key}: {part} is a value, not a section")
        node = child
    node[parts[-1]] = value


def _build(cls: type[T], data: Mapping[str, Any], prefix: str) -> T:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{prefix.rstrip('.') or 'config'}: expected a table, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        known = ", ".join(sorted(fields))
        raise ConfigError(f"unknown key {prefix}{unknown[0]} (known here: {known})")
    hints = typing.get_type_hints(cls, include_extras=True)
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        kwargs[name] = _coerce(hints[name], value, f"{prefix}{name}")
    return cls(**kwargs)


def _coerce(hint: Any, value: Any, key: str, within: Range | None = None) -> Any:
    origin = typing.get_origin(hint)
    if origin is Annotated:
        base, *extras = typing.get_args(hint)
        ranges = [extra for extra in extras if isinstance(extra, Range)]
        bounds = ranges[0] if ranges else None
        coerced = _coerce(base, value, key, bounds)
        if bounds is not None and not bounds.allows(coerced):
            kind = "an integer " if base is int else ""
            raise ConfigError(f"{key}: expected {kind}{bounds.describe()}, got {coerced!r}")
        return coerced
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return _build(hint, value, f"{key}.")
    if origin is Literal:
        allowed = typing.get_args(hint)
        if value not in allowed:
            raise ConfigError(f"{key}: expected one of {list(allowed)}, got {value!r}")
        return value
    if origin in (types.UnionType, typing.Union):
        members = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _coerce(members[0], value, key)
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        item_hint: Any = args[0]
        return tuple(_coerce(item_hint, v, f"{key}[{i}]") for i, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        if not math.isfinite(value):
            limits = f" {within.describe()}" if within is not None else ""
            raise ConfigError(f"{key}: expected a finite number{limits}, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    raise ConfigError(f"{key}: unsupported type {hint!r}")  # pragma: no cover


# --------------------------------------------------------------------------- output


def config_to_dict(config: object) -> dict[str, Any]:
    """The configuration as plain nested dicts and lists (TOML- and JSON-ready)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):  # type: ignore[arg-type]
        value = getattr(config, f.name)
        out[f.name] = _plain(value)
    return out


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return config_to_dict(value)
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def config_to_toml(config: Config) -> str:
    """The configuration as TOML text that :func:`load_config` reads back unchanged."""
    return tomli_w.dumps(config_to_dict(config))
