"""One place per default: the algorithms' keyword defaults are the configuration's."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
from collections.abc import Iterator
from typing import Any

import pytest

from gripsight.config import Config

#: Algorithm packages whose functions take tunables.
PACKAGES = ("slip", "grasp", "tactile", "motion")

#: Keyword defaults named otherwise than their configuration key: ``module.function.param``
#: to the dotted configuration key.
ALIASES = {
    "gripsight.slip.voting.flow_direction.max_pixels": "slip.direction_pixels",
    "gripsight.slip.voting.vote_and_direction.max_pixels": "slip.direction_pixels",
    "gripsight.slip.voting.is_horizontal.band_deg": "slip.horizontal_band_deg",
    "gripsight.motion.registration.ransac_rigid_motion.iterations":
        "motion.vision.ransac_iterations",
    "gripsight.slip.reference.fit_support_plane.tolerance_m": "slip.reference.plane_tolerance_m",
    "gripsight.slip.reference.fit_support_plane.min_inliers": "slip.reference.plane_min_inliers",
    "gripsight.grasp.contacts.find_gripper_by_colour.step_px": "grasp.search_step_px",
}

#: Numeric defaults that are not tunables: counts, identity values, structure.
NOT_TUNABLES = {
    "gripsight.slip.detector.SlipAnalysis.__init__.flow_scale",  # 1 = full-size flow
    "gripsight.slip.temporal.StreamingLowpass.__init__.channels",
    "gripsight.slip.voting.Direction.__init__.axis_deg",
    "gripsight.grasp.contacts._bounding_box.origin",
    "gripsight.grasp.monitor.GraspStatus.__init__.contact_length_m",  # results, not tunables
    "gripsight.grasp.monitor.GraspStatus.__init__.l_shift",
    # The step the status was made at (1: assess_grasp's own every-pixel status).
    "gripsight.grasp.monitor.GraspStatus.__init__.pixel_step",
    "gripsight.tactile.blob.global_shift.iterations",  # median re-pairing, converged
    "gripsight.tactile.draw.draw_tactile.gain",  # drawing only
    "gripsight.tactile.lk.PointTracks.__init__.lost",
    "gripsight.tactile.lk.PointTracks.__init__.added",
    "gripsight.tactile.lk.LKTracker.tracks.lost",
    "gripsight.tactile.lk.LKTracker.tracks.added",
    "gripsight.tactile.tracker.TactileTracker.__init__.methods",
    "gripsight.motion.plot.plot_track.poses",
    "gripsight.motion.registration.RigidMotion.__init__.residual_rms_m",
    "gripsight.motion.registration.RigidMotion.__init__.points",
    "gripsight.motion.registration.ransac_rigid_motion.min_inliers",  # 3 points fix a motion
    "gripsight.motion.sensors._vector.length",
    "gripsight.motion.vision._step.corners",
    "gripsight.slip.reference.fit_support_plane.seed",  # RANSAC's generator, not a tunable
    "gripsight.slip.reference.find_object_geometry.fingers_x_px",  # (None, None): no fingers
    "gripsight.slip.reference.palm_rows.min_width",  # structure: the palm spans the view
    "gripsight.slip.reference.smooth_depth.size_px",  # structure: a 5x5 neighbourhood
    # 0: the mask's own edge; the detector passes mask_step_px when outline_refine is on.
    "gripsight.slip.reference.top_edge_rows.refine_px",
    "gripsight.slip.reference.top_edge_shift_px.refine_px",
    "gripsight.slip.reference.top_edge_column_shifts.refine_px",
}


def _configured(config: Any, prefix: str = "") -> Iterator[tuple[str, str, Any]]:
    """``(dotted key, field name, default)`` of every leaf of the configuration tree."""
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        key = f"{prefix}{field.name}"
        if dataclasses.is_dataclass(value):
            yield from _configured(value, key + ".")
        else:
            yield key, field.name, value


KEYS = {key: value for key, _, value in _configured(Config())}
BY_NAME: dict[str, list[Any]] = {}
for _key, _name, _value in _configured(Config()):
    BY_NAME.setdefault(_name, []).append(_value)


def _defaults() -> Iterator[tuple[str, Any]]:
    """``(module.function.param, default)`` of every numeric or tuple keyword default."""
    for package in PACKAGES:
        root = importlib.import_module(f"gripsight.{package}")
        for info in pkgutil.iter_modules(root.__path__):
            module = importlib.import_module(f"gripsight.{package}.{info.name}")
            for name, obj in vars(module).items():
                if getattr(obj, "__module__", None) != module.__name__:
                    continue
                functions: list[tuple[str, Any]] = []
                if inspect.isfunction(obj):
                    functions = [(name, obj)]
                elif inspect.isclass(obj):
                    functions = [
                        (f"{name}.{k}", v) for k, v in vars(obj).items() if inspect.isfunction(v)
                    ]
                for qualname, function in functions:
                    for param in inspect.signature(function).parameters.values():
                        default = param.default
                        if isinstance(default, bool) or not isinstance(
                            default, int | float | tuple
                        ):
                            continue
                        yield f"{module.__name__}.{qualname}.{param.name}", default


DEFAULTS = list(_defaults())


def test_the_scan_finds_the_algorithms_defaults() -> None:
    names = {name for name, _ in DEFAULTS}
    assert "gripsight.slip.voting.vote_slip.majority" in names
    assert len(DEFAULTS) > 20


@pytest.mark.parametrize(("where", "default"), DEFAULTS, ids=[n for n, _ in DEFAULTS])
def test_every_keyword_default_is_the_configured_one(where: str, default: Any) -> None:
    if where in NOT_TUNABLES:
        return
    if where in ALIASES:
        assert KEYS[ALIASES[where]] == default, f"{where} = {default!r}, {ALIASES[where]}"
        return
    name = where.rsplit(".", 1)[1]
    assert name in BY_NAME, (
        f"{where} = {default!r} is a literal default no configuration key names: take it "
        "from the Params (or list it in ALIASES / NOT_TUNABLES with a reason)"
    )
    assert default in BY_NAME[name], f"{where} = {default!r}, configured {BY_NAME[name]!r}"


def test_the_lists_name_only_what_exists() -> None:
    names = {name for name, _ in DEFAULTS}
    assert set(ALIASES) <= names and NOT_TUNABLES <= names
    assert set(ALIASES.values()) <= set(KEYS)
