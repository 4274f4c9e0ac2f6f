"""Search the slip detector's parameters with Optuna, the threshold found exactly per trial.

Each trial draws one set of detector parameters from a :class:`SearchSpace`, runs the
detector once over every sequence of the dataset and keeps each sequence's per-frame vote
magnitudes. The threshold is not drawn: :func:`~gripsight.evaluation.slip.optimize_threshold`
scores every threshold that changes a prediction and keeps the best, so a trial's value is
the best the objective can reach with its parameters (S0 §3 optimises the threshold the
same way, for fixed parameters).

A study lives in an Optuna storage: by default the SQLite file ``gripsight-tune.db`` in the
current folder; any SQLAlchemy URL works, e.g. ``postgresql://user:pw@host/db``. Studies
are opened with ``load_if_exists``, so processes on several machines pointing at one
PostgreSQL database and one study name work on the same study, each adding its own trials
(and each trial records the host and process that ran it).

The first trial of a new study is the base configuration itself (those of its values that
lie in the search space), so the best value is never below the base configuration's value
at its best threshold.

Optuna is an optional dependency: ``pip install 'gripsight[tune]'``.

References
----------
S0 §3, Tables 1 and 2: the threshold optimised for accuracy and for recall weighted 2:1.
T. Akiba et al., "Optuna: A Next-generation Hyperparameter Optimization Framework",
KDD 2019.
"""

from __future__ import annotations

import dataclasses
import math
import os
import random
import signal
import socket
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

import tomli_w

from gripsight.config import Config, FlowParams, SlipParams, config_to_dict, load_config
from gripsight.errors import ConfigError, GripsightError, InputError, UsageError
from gripsight.evaluation.execute import find_sequences, run_dataset
from gripsight.evaluation.metrics import OBJECTIVES, Confusion, Objective

if TYPE_CHECKING:
    import optuna

    from gripsight.evaluation.slip import SequenceRun

__all__ = [
    "SearchSpace",
    "TrialOutcome",
    "TuneProgress",
    "TuneResult",
    "DEFAULT_STORAGE_FILE",
    "default_storage",
    "storage_url",
    "default_study_name",
    "config_from_params",
    "base_params",
    "evaluate_config",
    "tune",
    "best_config_toml",
]

#: The SQLite file a study is kept in when no storage URL is given (current folder).
DEFAULT_STORAGE_FILE = "gripsight-tune.db"

_INSTALL_HINT = "pip install 'gripsight[tune]'"
#: Study user attributes: what every process sharing a study must agree on.
_ATTR_OBJECTIVE = "gripsight.objective"
_ATTR_BASE = "gripsight.base_config"
_ATTR_SPACE = "gripsight.search_space"
#: Opening an RDB storage creates its tables; two processes doing that at the same moment
#: can collide, so opening is retried (*gripsight*: 5 tries, 0.5 s apart and growing).
_OPEN_TRIES = 5
_OPEN_BACKOFF_S = 0.5

FloatRange = tuple[float, float]
IntRange = tuple[int, int]


@dataclass(frozen=True)
class SearchSpace:
    """What a tuning run searches and over which ranges.

    Every field names one parameter of ``[slip]`` (or a group of them) and its range;
    ``None`` leaves that parameter at the base configuration's value, unsearched. Ranges
    are inclusive. The defaults bracket S0's values (in brackets below).

    Parameters
    ----------
    majority : (float, float) or None
        ``slip.majority``, uniform [0.3, 0.7] (S0 Alg. 1: 0.5).
    horizontal_band_deg : (float, float) or None
        ``slip.horizontal_band_deg``, uniform [0, 45] degrees (S0 §2.3.4: 25).
    min_magnitude_px : (float, float) or None
        ``slip.min_magnitude_px``, uniform [0, 0.5] px (S0 Alg. 1: 0; §4.2 proposes more).
    horizontal_test : tuple of str or None
        ``slip.horizontal_test``, one of ``"mean"`` (S0 Alg. 2) and ``"axis"``.
    layers : tuple of tuple of int, or None
        ``slip.layers``, one of these sets of frame distances (S0 §2.3.5: 1, 2, 4, 8).
    flow_method : tuple of str or None
        ``slip.flow.method`` with its preset: ``"farneback"`` (S0 §2.3.1) or
        ``"dis:<preset>"``; the Farneback values below are searched only in Farneback
        trials. None (the default) keeps the base configuration's method.
    flow_scale : tuple of float or None
        ``slip.flow.scale``, one of these factors (S0: 1.0). None keeps the base's.
    flow_winsize_px : (int, int) or None
        ``slip.flow.winsize_px``, odd sizes in [9, 31] px (S0 §2.3.1: 15).
    flow_levels : (int, int) or None
        ``slip.flow.levels``, integers in [1, 5] (S0 §2.3.1: 3).
    flow_poly : tuple of (int, float), or None
        ``(slip.flow.poly_n, slip.flow.poly_sigma)``, one of these pairs; 5/1.1 and 7/1.5
        are the pairs OpenCV's documentation recommends (S0 §2.3.1: 5/1.2).
    filter_enabled : tuple of bool or None
        ``slip.filter.enabled``: whether layers beyond the first are low-passed (S0 §2.3.5:
        yes).
    filter_cutoff_ratio : (float, float) or None
        ``slip.filter.cutoff_hz / slip.filter.sample_rate_hz``, log-uniform in
        [0.005, 0.25], searched only when the filter is on; ``cutoff_hz`` is set from it
        and the base ``sample_rate_hz`` (S0 §2.3.5: 20 / 1000 = 0.02).
    morphology_kernel_px : tuple of int or None
        ``slip.morphology.kernel_px``, one of 3, 5, 7, 9 px (*gripsight*: 5).
    morphology_dilate_iterations, morphology_erode_iterations, morphology_restore_iterations
        : (int, int) or None
        ``slip.morphology.{dilate,erode,restore}_iterations``, integers in [1, 3], [1, 6]
        and [1, 3] (*gripsight*: 2, 4, 2).
    """

    majority: FloatRange | None = (0.3, 0.7)
    horizontal_band_deg: FloatRange | None = (0.0, 45.0)
    min_magnitude_px: FloatRange | None = (0.0, 0.5)
    horizontal_test: tuple[str, ...] | None = ("mean", "axis")
    layers: tuple[tuple[int, ...], ...] | None = (
        (1,),
        (1, 2),
        (1, 2, 4),
        (1, 2, 4, 8),
        (1, 4, 8),
    )
    flow_method: tuple[str, ...] | None = None
    flow_scale: tuple[float, ...] | None = None
    flow_winsize_px: IntRange | None = (9, 31)
    flow_levels: IntRange | None = (1, 5)
    flow_poly: tuple[tuple[int, float], ...] | None = ((5, 1.1), (5, 1.2), (7, 1.5))
    filter_enabled: tuple[bool, ...] | None = (True, False)
    filter_cutoff_ratio: FloatRange | None = (0.005, 0.25)
    morphology_kernel_px: tuple[int, ...] | None = (3, 5, 7, 9)
    morphology_dilate_iterations: IntRange | None = (1, 3)
    morphology_erode_iterations: IntRange | None = (1, 6)
    morphology_restore_iterations: IntRange | None = (1, 3)

    def __post_init__(self) -> None:
        for name in ("majority", "horizontal_band_deg", "min_magnitude_px",
                     "filter_cutoff_ratio", "flow_winsize_px", "flow_levels",
                     "morphology_dilate_iterations", "morphology_erode_iterations",
                     "morphology_restore_iterations"):
            value = getattr(self, name)
            if value is not None and (len(value) != 2 or not value[0] <= value[1]):
                raise InputError(f"SearchSpace.{name}: expected (low, high), got {value!r}")
        for name in ("horizontal_test", "layers", "flow_method", "flow_scale", "flow_poly",
                     "filter_enabled", "morphology_kernel_px"):
            value = getattr(self, name)
            if value is not None and len(value) == 0:
                raise InputError(f"SearchSpace.{name}: expected at least one choice, got ()")
        for method in self.flow_method or ():
            if method not in _FLOW_METHODS:
                raise InputError(
                    f"SearchSpace.flow_method: expected some of {list(_FLOW_METHODS)}, "
                    f"got {method!r}"
                )
        for factor in self.flow_scale or ():
            if not 0 < factor <= 1:
                raise InputError(f"SearchSpace.flow_scale: expected factors in (0, 1], "
                                 f"got {factor!r}")
        if self.majority is not None and not 0 < self.majority[0]:
            raise InputError(f"SearchSpace.majority: expected low > 0, got {self.majority!r}")
        if self.filter_cutoff_ratio is not None and not (
            0 < self.filter_cutoff_ratio[0] and self.filter_cutoff_ratio[1] < 0.5
        ):
            raise InputError(
                "SearchSpace.filter_cutoff_ratio: expected a range inside (0, 0.5), "
                f"got {self.filter_cutoff_ratio!r}"
            )
        if self.flow_winsize_px is not None and self.flow_winsize_px[0] % 2 == 0:
            raise InputError(
                "SearchSpace.flow_winsize_px: expected an odd low end, "
                f"got {self.flow_winsize_px!r}"
            )

    def describe(self) -> dict[str, str]:
        """Each searched parameter name with its range in words (for help and reports)."""
        out: dict[str, str] = {}
        for name, value in _space_items(self):
            out[name] = value
        return out


def _space_items(space: SearchSpace) -> Iterator[tuple[str, str]]:
    def span(r: tuple[float, float] | tuple[int, int]) -> str:
        return f"{r[0]:g} to {r[1]:g}"

    if space.majority is not None:
        yield "slip.majority", span(space.majority)
    if space.horizontal_band_deg is not None:
        yield "slip.horizontal_band_deg", span(space.horizontal_band_deg)
    if space.min_magnitude_px is not None:
        yield "slip.min_magnitude_px", span(space.min_magnitude_px)
    if space.horizontal_test is not None:
        yield "slip.horizontal_test", " | ".join(space.horizontal_test)
    if space.layers is not None:
        yield "slip.layers", " | ".join(_layers_key(v) for v in space.layers)
    if space.flow_method is not None:
        yield "slip.flow.method", " | ".join(space.flow_method)
    if space.flow_scale is not None:
        yield "slip.flow.scale", " | ".join(f"{v:g}" for v in space.flow_scale)
    if space.flow_winsize_px is not None:
        yield "slip.flow.winsize_px", span(space.flow_winsize_px) + ", odd"
    if space.flow_levels is not None:
        yield "slip.flow.levels", span(space.flow_levels)
    if space.flow_poly is not None:
        yield "slip.flow.poly_n/poly_sigma", " | ".join(_poly_key(v) for v in space.flow_poly)
    if space.filter_enabled is not None:
        yield "slip.filter.enabled", " | ".join(str(v).lower() for v in space.filter_enabled)
    if space.filter_cutoff_ratio is not None:
        yield "slip.filter.cutoff_hz / sample_rate_hz", span(space.filter_cutoff_ratio) + ", log"
    if space.morphology_kernel_px is not None:
        yield "slip.morphology.kernel_px", " | ".join(str(v) for v in space.morphology_kernel_px)
    for part in ("dilate", "erode", "restore"):
        value = getattr(space, f"morphology_{part}_iterations")
        if value is not None:
            yield f"slip.morphology.{part}_iterations", span(value)


# Names of the Optuna parameters. Where one parameter is one configuration key, the name is
# that key; the others are documented where they are read (config_from_params).
_P_MAJORITY = "slip.majority"
_P_BAND = "slip.horizontal_band_deg"
_P_MIN_MAG = "slip.min_magnitude_px"
_P_TEST = "slip.horizontal_test"
_P_LAYERS = "slip.layers"
_P_METHOD = "slip.flow.method"
_P_SCALE = "slip.flow.scale"
_P_WINSIZE = "slip.flow.winsize_px"
_P_LEVELS = "slip.flow.levels"
_P_POLY = "slip.flow.poly"
_P_FILTER = "slip.filter.enabled"
_P_RATIO = "slip.filter.cutoff_ratio"
_P_KERNEL = "slip.morphology.kernel_px"
_P_DILATE = "slip.morphology.dilate_iterations"
_P_ERODE = "slip.morphology.erode_iterations"
_P_RESTORE = "slip.morphology.restore_iterations"


#: Flow methods a search can choose, as ``method`` or ``method:dis_preset``.
_FLOW_METHODS = ("farneback", "dis:ultrafast", "dis:fast", "dis:medium")


def _method_key(flow: FlowParams) -> str:
    return "farneback" if flow.method == "farneback" else f"dis:{flow.dis_preset}"


def _layers_key(layers: tuple[int, ...]) -> str:
    return ",".join(str(d) for d in layers)


def _poly_key(pair: tuple[int, float]) -> str:
    return f"{pair[0]}/{pair[1]:g}"


def _parse_layers(value: str) -> tuple[int, ...]:
    return tuple(int(v) for v in value.split(","))


def _parse_poly(value: str) -> tuple[int, float]:
    n, sigma = value.split("/")
    return int(n), float(sigma)


def config_from_params(base: Config, params: Mapping[str, Any]) -> Config:
    """The configuration a trial's parameters give, over ``base``.

    Parameters
    ----------
    base : Config
        Values of everything not in ``params``.
    params : mapping
        Optuna parameters by name (``FrozenTrial.params``): configuration keys such as
        ``slip.majority``, plus ``slip.layers`` as ``"1,2,4"``, ``slip.flow.method`` as
        ``"farneback"`` or ``"dis:fast"`` (method and preset), ``slip.flow.poly`` as
        ``"5/1.2"`` (poly_n / poly_sigma) and ``slip.filter.cutoff_ratio`` (cutoff_hz over
        the base sample_rate_hz). ``slip.threshold_px`` may be given too.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        An unknown name, or a value the configuration refuses.
    """
    slip = base.slip
    top: dict[str, Any] = {}
    flow: dict[str, Any] = {}
    filt: dict[str, Any] = {}
    morph: dict[str, Any] = {}
    for name, value in params.items():
        if name in (_P_MAJORITY, _P_BAND, _P_MIN_MAG):
            top[name.split(".")[-1]] = float(value)
        elif name == "slip.threshold_px":
            top["threshold_px"] = float(value)
        elif name == _P_TEST:
            top["horizontal_test"] = str(value)
        elif name == _P_LAYERS:
            top["layers"] = _parse_layers(str(value))
        elif name == _P_METHOD:
            method, _, preset = str(value).partition(":")
            flow["method"] = method
            if preset:
                flow["dis_preset"] = preset
        elif name == _P_SCALE:
            flow["scale"] = float(value)
        elif name in (_P_WINSIZE, _P_LEVELS):
            flow[name.split(".")[-1]] = int(value)
        elif name == _P_POLY:
            flow["poly_n"], flow["poly_sigma"] = _parse_poly(str(value))
        elif name == _P_FILTER:
            filt["enabled"] = bool(value)
        elif name == _P_RATIO:
            filt["cutoff_hz"] = float(value) * slip.filter.sample_rate_hz
        elif name in (_P_KERNEL, _P_DILATE, _P_ERODE, _P_RESTORE):
            morph[name.split(".")[-1]] = int(value)
        else:
            raise ConfigError(f"tuned parameter {name!r}: not a parameter gripsight searches")
    slip = dataclasses.replace(
        slip,
        flow=dataclasses.replace(slip.flow, **flow),
        filter=dataclasses.replace(slip.filter, **filt),
        morphology=dataclasses.replace(slip.morphology, **morph),
        **top,
    )
    return dataclasses.replace(base, slip=slip)


def base_params(base: Config, space: SearchSpace) -> dict[str, Any]:
    """The base configuration's values as trial parameters, where they lie in ``space``.

    Parameters
    ----------
    base : Config
    space : SearchSpace

    Returns
    -------
    dict
        Optuna parameter names to values; a parameter whose base value is outside its
        range (or not among its choices) is left out, to be drawn instead.
    """
    s = base.slip
    out: dict[str, Any] = {}

    def in_range(r: tuple[float, float] | None, v: float) -> bool:
        return r is not None and r[0] <= v <= r[1]

    if in_range(space.majority, s.majority):
        out[_P_MAJORITY] = s.majority
    if in_range(space.horizontal_band_deg, s.horizontal_band_deg):
        out[_P_BAND] = s.horizontal_band_deg
    if in_range(space.min_magnitude_px, s.min_magnitude_px):
        out[_P_MIN_MAG] = s.min_magnitude_px
    if space.horizontal_test is not None and s.horizontal_test in space.horizontal_test:
        out[_P_TEST] = s.horizontal_test
    if space.layers is not None and s.layers in space.layers:
        out[_P_LAYERS] = _layers_key(s.layers)
    if space.flow_method is not None and _method_key(s.flow) in space.flow_method:
        out[_P_METHOD] = _method_key(s.flow)
    if space.flow_scale is not None and s.flow.scale in space.flow_scale:
        out[_P_SCALE] = s.flow.scale
    farneback = s.flow.method == "farneback"  # Farneback values are drawn only then
    if (farneback and in_range(space.flow_winsize_px, s.flow.winsize_px)
            and s.flow.winsize_px % 2 == 1):
        out[_P_WINSIZE] = s.flow.winsize_px
    if farneback and in_range(space.flow_levels, s.flow.levels):
        out[_P_LEVELS] = s.flow.levels
    if farneback and space.flow_poly is not None and (
        (s.flow.poly_n, s.flow.poly_sigma) in space.flow_poly
    ):
        out[_P_POLY] = _poly_key((s.flow.poly_n, s.flow.poly_sigma))
    if space.filter_enabled is not None and s.filter.enabled in space.filter_enabled:
        out[_P_FILTER] = s.filter.enabled
    ratio = s.filter.cutoff_hz / s.filter.sample_rate_hz
    if s.filter.enabled and in_range(space.filter_cutoff_ratio, ratio):
        out[_P_RATIO] = ratio
    if space.morphology_kernel_px is not None and (
        s.morphology.kernel_px in space.morphology_kernel_px
    ):
        out[_P_KERNEL] = s.morphology.kernel_px
    for part, name in (("dilate", _P_DILATE), ("erode", _P_ERODE), ("restore", _P_RESTORE)):
        value = getattr(s.morphology, f"{part}_iterations")
        if in_range(getattr(space, f"morphology_{part}_iterations"), value):
            out[name] = value
    return out


def _suggest(
    trial: optuna.Trial, space: SearchSpace, base_method: str = "farneback"
) -> dict[str, Any]:
    """Draw one parameter set.

    Define-by-run: the cutoff only when the filter is on, the Farneback values only when
    the trial's method (or, unsearched, ``base_method``) is Farneback.
    """
    p: dict[str, Any] = {}
    if space.majority is not None:
        p[_P_MAJORITY] = trial.suggest_float(_P_MAJORITY, *space.majority)
    if space.horizontal_band_deg is not None:
        p[_P_BAND] = trial.suggest_float(_P_BAND, *space.horizontal_band_deg)
    if space.min_magnitude_px is not None:
        p[_P_MIN_MAG] = trial.suggest_float(_P_MIN_MAG, *space.min_magnitude_px)
    if space.horizontal_test is not None:
        p[_P_TEST] = trial.suggest_categorical(_P_TEST, list(space.horizontal_test))
    if space.layers is not None:
        p[_P_LAYERS] = trial.suggest_categorical(
            _P_LAYERS, [_layers_key(v) for v in space.layers]
        )
    method = base_method
    if space.flow_method is not None:
        method = str(trial.suggest_categorical(_P_METHOD, list(space.flow_method)))
        p[_P_METHOD] = method
    if space.flow_scale is not None:
        p[_P_SCALE] = float(trial.suggest_categorical(_P_SCALE, list(space.flow_scale)))
    farneback = method == "farneback"
    if space.flow_winsize_px is not None and farneback:
        low, high = space.flow_winsize_px
        p[_P_WINSIZE] = trial.suggest_int(_P_WINSIZE, low, high - (high - low) % 2, step=2)
    if space.flow_levels is not None and farneback:
        p[_P_LEVELS] = trial.suggest_int(_P_LEVELS, *space.flow_levels)
    if space.flow_poly is not None and farneback:
        p[_P_POLY] = trial.suggest_categorical(_P_POLY, [_poly_key(v) for v in space.flow_poly])
    enabled = True
    if space.filter_enabled is not None:
        enabled = bool(trial.suggest_categorical(_P_FILTER, list(space.filter_enabled)))
        p[_P_FILTER] = enabled
    if space.filter_cutoff_ratio is not None and enabled:
        p[_P_RATIO] = trial.suggest_float(_P_RATIO, *space.filter_cutoff_ratio, log=True)
    if space.morphology_kernel_px is not None:
        p[_P_KERNEL] = trial.suggest_categorical(_P_KERNEL, list(space.morphology_kernel_px))
    for part, name in (("dilate", _P_DILATE), ("erode", _P_ERODE), ("restore", _P_RESTORE)):
        value = getattr(space, f"morphology_{part}_iterations")
        if value is not None:
            p[name] = trial.suggest_int(name, *value)
    return p


# --------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class TrialOutcome:
    """One configuration evaluated over a dataset at its best threshold.

    Attributes
    ----------
    value : float
        The objective at ``threshold_px``.
    threshold_px : float
        The threshold :func:`~gripsight.evaluation.slip.optimize_threshold` found.
    confusion : Confusion
        Sequence-level confusion matrix at that threshold, over all sequences.
    sequences : int
        Sequences evaluated.
    skipped : int
        Sequences that could not be evaluated.
    seconds : float
        Wall time of the run.
    """

    value: float
    threshold_px: float
    confusion: Confusion
    sequences: int
    skipped: int
    seconds: float


class _Interrupted(Exception):
    """The dataset run was stopped by Ctrl-C before every sequence was done."""


def _evaluate_runs(
    sequences: list[tuple[Path, str]],
    params: SlipParams,
    objective: Objective,
    *,
    workers: int | None,
    dask_address: str | None,
    progress: Callable[[int, int], None] | None = None,
) -> TrialOutcome:
    start = time.perf_counter()
    results = run_dataset(
        sequences, params, workers=workers, dask_address=dask_address, progress=progress
    )
    if results.interrupted:
        raise _Interrupted
    runs: list[SequenceRun] = results.runs
    if not runs:
        why = "; ".join(f"{s.sequence}: {s.reason}" for s in results.skipped[:3])
        raise GripsightError(f"no sequence could be evaluated ({why})")
    from gripsight.evaluation.slip import confusions, optimize_threshold

    threshold, value = optimize_threshold(runs, objective)
    return TrialOutcome(
        value=value,
        threshold_px=threshold,
        confusion=confusions(runs, threshold)["overall"],
        sequences=len(runs),
        skipped=len(results.skipped),
        seconds=time.perf_counter() - start,
    )


def evaluate_config(
    dataset: str | Path,
    config: Config,
    objective: Objective,
    *,
    workers: int | None = 1,
    dask_address: str | None = None,
) -> TrialOutcome:
    """Run ``config`` over ``dataset`` once and score it at its best threshold.

    What one tuning trial does, for one configuration; ``config.slip.threshold_px`` is not
    used.

    Raises
    ------
    SourceError
        ``dataset`` holds no sequence.
    GripsightError
        No sequence could be evaluated, or the run was interrupted.
    """
    _check_objective(objective)
    try:
        return _evaluate_runs(
            find_sequences(dataset), config.slip, objective,
            workers=workers, dask_address=dask_address,
        )
    except _Interrupted:
        raise GripsightError("interrupted before every sequence was evaluated") from None


# --------------------------------------------------------------------------- tuning


@dataclass(frozen=True)
class TuneProgress:
    """What :func:`tune` reports after each trial of this process.

    Attributes
    ----------
    done, total : int
        Trials this process has finished, of the number asked for.
    trial_number : int
        The study-wide number of the trial just finished.
    value : float or None
        Its objective value; None when it failed or was interrupted.
    best_value : float or None
        The study's best value so far (all processes).
    best_trial_number : int or None
    """

    done: int
    total: int
    trial_number: int
    value: float | None
    best_value: float | None
    best_trial_number: int | None


@dataclass(frozen=True)
class TuneResult:
    """The outcome of :func:`tune`: the study's best trial and what this process did.

    Attributes
    ----------
    study_name, storage : str
        The study and its storage URL (password hidden).
    objective : {"accuracy", "recall2"}
    best_value : float or None
        The objective of the study's best trial; None when no trial completed.
    best_trial_number : int or None
    best_config : Config or None
        The base configuration with the best trial's parameters and its threshold.
    best_params : dict
        The best trial's parameters by Optuna name (see :func:`config_from_params`).
    best_confusion : Confusion or None
        Its sequence-level confusion matrix at its threshold.
    searched_keys : tuple of str
        The configuration keys the search set (dotted, under ``slip``), threshold included.
    trials_done : int
        Trials this process completed.
    trials_in_study : int
        Completed trials in the study (every process).
    interrupted : bool
        Ctrl-C stopped this process before it ran all its trials.
    """

    study_name: str
    storage: str
    objective: Objective
    best_value: float | None
    best_trial_number: int | None
    best_config: Config | None
    best_params: dict[str, Any] = field(default_factory=dict)
    best_confusion: Confusion | None = None
    searched_keys: tuple[str, ...] = ()
    trials_done: int = 0
    trials_in_study: int = 0
    interrupted: bool = False


def default_storage(folder: str | Path | None = None) -> str:
    """``sqlite:///`` URL of :data:`DEFAULT_STORAGE_FILE` in ``folder`` (current folder)."""
    base = Path.cwd() if folder is None else Path(folder)
    return f"sqlite:///{(base / DEFAULT_STORAGE_FILE).resolve()}"


def storage_url(url: str) -> str:
    """``url`` with the PostgreSQL driver that is installed named in it.

    SQLAlchemy picks a driver for ``postgresql://`` by itself (psycopg 3 in recent
    versions); when that one is missing and psycopg2 (what ``gripsight[tune]`` installs)
    is present, the URL is rewritten to ``postgresql+psycopg2://``. ``postgres://`` is
    read as ``postgresql://``. Other URLs are returned unchanged.

    Examples
    --------
    >>> storage_url("sqlite:///tune.db")
    'sqlite:///tune.db'
    """
    scheme, sep, rest = url.partition("://")
    if not sep or scheme not in ("postgresql", "postgres"):
        return url
    import importlib.util

    if importlib.util.find_spec("psycopg") is None and importlib.util.find_spec("psycopg2"):
        return f"postgresql+psycopg2://{rest}"
    return f"postgresql://{rest}"


def default_study_name(dataset: str | Path, objective: str) -> str:
    """``<dataset folder name>-<objective>``, e.g. ``grasps-accuracy``."""
    name = Path(dataset).resolve().name or "dataset"
    return f"{name}-{objective}"


def _check_objective(objective: str) -> None:
    if objective not in OBJECTIVES:
        raise UsageError(f"--objective: expected one of {list(OBJECTIVES)}, got {objective!r}")


def _import_optuna() -> Any:
    try:
        import optuna
    except ImportError as err:
        raise UsageError(f"tuning needs Optuna: {_INSTALL_HINT}") from err
    return optuna


def _hide_password(url: str) -> str:
    try:
        from sqlalchemy.engine import make_url

        return str(make_url(url).render_as_string(hide_password=True))
    except Exception:  # an unparsable URL is reported as given, less anything after '@'
        return url.split("@")[-1]


def _open_storage(optuna: Any, url: str) -> Any:
    """An RDB storage for ``url``; retried because concurrent table creation can collide."""
    import sqlalchemy.exc

    shown = _hide_password(url)
    if url.startswith("sqlite:///"):
        folder = Path(url[len("sqlite:///"):]).parent
        if not folder.is_dir():
            raise UsageError(f"--storage {shown}: no such folder {folder}")
    last: Exception | None = None
    for attempt in range(_OPEN_TRIES):
        try:
            return optuna.storages.RDBStorage(url)
        except ImportError as err:
            raise UsageError(
                f"--storage {shown}: no database driver for this URL ({err}); "
                f"PostgreSQL needs psycopg2: {_INSTALL_HINT}"
            ) from err
        except sqlalchemy.exc.ArgumentError as err:
            raise UsageError(f"--storage {shown}: not a database URL: {err}") from err
        except (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError) as err:
            last = err
            time.sleep(_OPEN_BACKOFF_S * (attempt + 1) * (1.0 + random.random()))
    raise GripsightError(f"--storage {shown}: cannot open: {_first_line(last)}") from last


def _first_line(err: BaseException | None) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def _study_attrs(base: Config, space: SearchSpace, objective: Objective) -> dict[str, Any]:
    plain = config_to_dict(base)
    plain["slip"].pop("threshold_px", None)  # each trial finds its own
    return {
        _ATTR_OBJECTIVE: objective,
        _ATTR_BASE: plain,
        _ATTR_SPACE: {k: v for k, v in _space_items(space)},
    }


def _open_study(
    optuna: Any, storage: Any, study_name: str, sampler: Any, attrs: Mapping[str, Any]
) -> Any:
    study = optuna.create_study(
        storage=storage,
        study_name=study_name,
        direction="maximize",
        sampler=sampler,
        load_if_exists=True,
    )
    if study.direction != optuna.study.StudyDirection.MAXIMIZE:
        raise UsageError(f"--study {study_name}: an existing study that minimises; pick a new name")
    existing = study.user_attrs
    for key, value in attrs.items():
        if key not in existing:
            study.set_user_attr(key, value)
        elif existing[key] != value:
            what = {
                _ATTR_OBJECTIVE: f"the objective {existing[key]!r}",
                _ATTR_BASE: "another base configuration (--config / --set)",
                _ATTR_SPACE: "another search space",
            }[key]
            raise UsageError(
                f"--study {study_name}: this study was started with {what}; its trials "
                "cannot be compared with these, so pick a new --study name"
            )
    return study


def _best(optuna: Any, study: Any) -> Any | None:
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not complete:
        return None
    return max(complete, key=lambda t: (t.value, -t.number))


_FIELD_KEYS = {
    _P_METHOD: ("slip.flow.method", "slip.flow.dis_preset"),
    _P_POLY: ("slip.flow.poly_n", "slip.flow.poly_sigma"),
    _P_RATIO: ("slip.filter.cutoff_hz", "slip.filter.sample_rate_hz"),
}


def _searched_keys(params: Mapping[str, Any]) -> tuple[str, ...]:
    keys: list[str] = []
    for name in params:
        keys.extend(_FIELD_KEYS.get(name, (name,)))
    keys.append("slip.threshold_px")
    return tuple(keys)


@contextmanager
def _stop_on_interrupt(on_first: Callable[[], None] | None) -> Iterator[list[bool]]:
    """First Ctrl-C: set the flag (finish the running trial); second: KeyboardInterrupt."""
    flag = [False]

    def handler(signum: int, frame: FrameType | None) -> None:
        if flag[0]:
            raise KeyboardInterrupt
        flag[0] = True
        if on_first is not None:
            on_first()

    try:
        previous = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread: Ctrl-C is not ours to handle
        yield flag
        return
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def tune(
    dataset: str | Path,
    *,
    trials: int,
    objective: Objective = "accuracy",
    base: Config | None = None,
    space: SearchSpace | None = None,
    storage: str | None = None,
    study_name: str | None = None,
    seed: int | None = None,
    workers: int | None = 1,
    dask_address: str | None = None,
    progress: Callable[[TuneProgress], None] | None = None,
    sequence_progress: Callable[[int, int], None] | None = None,
    on_interrupt: Callable[[], None] | None = None,
) -> TuneResult:
    """Search the slip detector's parameters on a labelled dataset.

    Parameters
    ----------
    dataset : path
        Folder of sequence folders (see :func:`~gripsight.evaluation.execute.find_sequences`),
        each with ``label.slip`` in its ``sequence.json``.
    trials : int
        Trials for this process to run (others sharing the study add their own).
    objective : {"accuracy", "recall2"}
        What the threshold and the parameters maximise (S0 Tables 1 and 2).
    base : Config, optional
        Values of everything not searched; the defaults when omitted. A new study's first
        trial is this configuration (its values inside ``space``).
    space : SearchSpace, optional
        What is searched; :class:`SearchSpace` defaults when omitted.
    storage : str, optional
        SQLAlchemy URL of the Optuna storage; :func:`default_storage` when omitted.
    study_name : str, optional
        :func:`default_study_name` when omitted. An existing study is continued; it must
        have been started with the same objective, base configuration and search space.
    seed : int, optional
        Seed of the TPE sampler; with one process and a fresh study, the same seed gives
        the same trials. Several processes sharing a study should use different seeds.
    workers : int or None
        Local processes per trial (None: every core; 1: this process).
    dask_address : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler that runs each trial's sequences.
    progress : callable, optional
        Called with a :class:`TuneProgress` after every trial.
    sequence_progress : callable, optional
        ``sequence_progress(done, total)`` after every sequence of a trial.
    on_interrupt : callable, optional
        Called on the first Ctrl-C (which lets the running trial finish; a second Ctrl-C
        abandons it).

    Returns
    -------
    TuneResult
        The study's best trial (over every process) and this process's counts. Ctrl-C
        stops after the running trial; finished trials stay in the study and the best so
        far is returned with ``interrupted`` set.

    Raises
    ------
    UsageError
        Optuna is not installed, a bad argument, or a study started differently.
    SourceError
        ``dataset`` holds no sequence.
    GripsightError
        The storage cannot be opened, or no sequence could be evaluated.

    Notes
    -----
    Ctrl-C from a terminal reaches the worker processes of ``workers > 1`` too; when it
    stops them, the running trial is recorded as failed and the tuning stops.

    Each completed trial carries the user attributes ``threshold_px``, ``tp``, ``fp``,
    ``tn``, ``fn``, ``accuracy``, ``recall``, ``precision``, ``sequences``, ``skipped``,
    ``seconds``, ``host`` and ``pid``.
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise UsageError(f"--trials: expected 1 or more, got {trials!r}")
    _check_objective(objective)
    optuna = _import_optuna()
    base = Config() if base is None else base
    space = SearchSpace() if space is None else space
    sequences = find_sequences(dataset)
    url = default_storage() if storage is None else storage_url(storage)
    name = default_study_name(dataset, objective) if study_name is None else study_name
    if not name:
        raise UsageError("--study: expected a name, got ''")

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed)
    study = _open_study(
        optuna, _open_storage(optuna, url), name, sampler, _study_attrs(base, space, objective)
    )
    if not study.get_trials(deepcopy=False):
        study.enqueue_trial(base_params(base, space), user_attrs={"baseline": True})

    host, pid = socket.gethostname(), os.getpid()
    done = 0
    interrupted = False
    with _stop_on_interrupt(on_interrupt) as stop:
        for _ in range(trials):
            if stop[0]:
                interrupted = True
                break
            trial = study.ask()
            trial.set_user_attr("host", host)
            trial.set_user_attr("pid", pid)
            value: float | None = None
            try:
                drawn = _suggest(trial, space, _method_key(base.slip.flow))
                config = config_from_params(base, drawn)
                outcome = _evaluate_runs(
                    sequences, config.slip, objective, workers=workers,
                    dask_address=dask_address, progress=sequence_progress,
                )
            except (_Interrupted, KeyboardInterrupt):
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
                interrupted = True
                break
            except BaseException:
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
                raise
            for key, attr in (
                ("threshold_px", outcome.threshold_px),
                ("sequences", outcome.sequences),
                ("skipped", outcome.skipped),
                ("seconds", outcome.seconds),
                *((k, v) for k, v in outcome.confusion.to_dict().items() if k != "f1"),
            ):
                trial.set_user_attr(key, attr)
            study.tell(trial, outcome.value)
            value = outcome.value
            done += 1
            if progress is not None:
                best = _best(optuna, study)
                progress(
                    TuneProgress(
                        done=done,
                        total=trials,
                        trial_number=trial.number,
                        value=value,
                        best_value=None if best is None else float(best.value),
                        best_trial_number=None if best is None else best.number,
                    )
                )
        interrupted = interrupted or (stop[0] and done < trials)
    return _result(optuna, study, base, url, name, objective, done, interrupted)


def _result(
    optuna: Any,
    study: Any,
    base: Config,
    url: str,
    name: str,
    objective: Objective,
    done: int,
    interrupted: bool,
) -> TuneResult:
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    best = _best(optuna, study)
    common: dict[str, Any] = {
        "study_name": name,
        "storage": _hide_password(url),
        "objective": objective,
        "trials_done": done,
        "trials_in_study": len(complete),
        "interrupted": interrupted,
    }
    if best is None:
        return TuneResult(best_value=None, best_trial_number=None, best_config=None, **common)
    attrs = best.user_attrs
    params = dict(best.params)
    config = config_from_params(base, {**params, "slip.threshold_px": attrs["threshold_px"]})
    return TuneResult(
        best_value=float(best.value),
        best_trial_number=int(best.number),
        best_config=config,
        best_params=params,
        best_confusion=Confusion(
            tp=int(attrs["tp"]), fp=int(attrs["fp"]), tn=int(attrs["tn"]), fn=int(attrs["fn"])
        ),
        searched_keys=_searched_keys(params),
        **common,
    )


# --------------------------------------------------------------------------- output


def _lookup(tree: Mapping[str, Any], dotted: str) -> Any:
    node: Any = tree
    for part in dotted.split("."):
        node = node[part]
    return node


def best_config_toml(result: TuneResult) -> str:
    """The best trial's parameters as a TOML snippet for ``gripsight --config``.

    Only the keys the search set are written (``result.searched_keys``, threshold
    included), in their ``[slip...]`` tables, after a comment naming the study, the
    objective and the value. Merge them into the configuration file the study was run
    with (its other values were the base of the search).

    Parameters
    ----------
    result : TuneResult

    Returns
    -------
    str

    Raises
    ------
    InputError
        ``result`` holds no completed trial.
    GripsightError
        The snippet does not read back to the same values (checked with
        :func:`~gripsight.config.load_config`).
    """
    if result.best_config is None or result.best_value is None:
        raise InputError("best_config_toml: expected a result with a completed trial, got none")
    full = config_to_dict(result.best_config)
    snippet: dict[str, Any] = {}
    for key in result.searched_keys:
        node = snippet
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = _lookup(full, key)
    header = (
        f"# gripsight tune: study {result.study_name!r}, {result.objective} = "
        f"{result.best_value:.6g} (trial {result.best_trial_number})\n"
    )
    text = header + tomli_w.dumps(snippet)
    _check_snippet(text, result.searched_keys, full)
    return text


def _check_snippet(text: str, keys: tuple[str, ...], full: Mapping[str, Any]) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "tuned.toml"
        path.write_text(text, encoding="utf-8")
        loaded = config_to_dict(load_config(path))
    for key in keys:
        got, want = _lookup(loaded, key), _lookup(full, key)
        same = got == want or (
            isinstance(got, float) and isinstance(want, float) and math.isclose(got, want)
        )
        if not same:
            raise GripsightError(f"tuned TOML: {key} reads back as {got!r}, expected {want!r}")
