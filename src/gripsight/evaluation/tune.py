"""Search the slip detector's parameters with Optuna, the threshold found exactly per trial.

Each trial draws one set of detector parameters from a :class:`SearchSpace`, runs the
detector once over every sequence of the dataset and keeps each sequence's per-frame vote
magnitudes. The threshold is not drawn: :func:`~gripsight.evaluation.slip.optimize_threshold`
scores every threshold that changes a prediction and keeps the best, so a trial's value is
the best the objective can reach with its parameters (S0 §3 optimises the threshold the
same way, for fixed parameters).

Every searched parameter is a configuration key (``slip.flow.winsize_px``), and Optuna
stores a trial's parameters under exactly those keys, each value being what
``--set KEY=VALUE`` takes (:func:`trial_overrides`): a trial's configuration is the base
configuration with its parameters applied by :func:`~gripsight.config.apply_overrides`.
A searched range must lie inside the :class:`~gripsight.config.Range` the configuration
declares for its key.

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
import functools
import hashlib
import json
import math
import os
import random
import signal
import socket
import tempfile
import time
import typing
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Annotated, Any

import tomli_w

from gripsight.config import (
    Config,
    Range,
    SlipParams,
    apply_overrides,
    config_to_dict,
    load_config,
)
from gripsight.errors import ConfigError, GripsightError, InputError, UsageError
from gripsight.evaluation.execute import find_sequences, run_dataset
from gripsight.evaluation.metrics import OBJECTIVES, Confusion, Objective

if TYPE_CHECKING:
    import optuna

    from gripsight.evaluation.slip import SequenceRun

__all__ = [
    "Uniform",
    "Integers",
    "Choice",
    "Dimension",
    "DEFAULT_DIMENSIONS",
    "SearchSpace",
    "TrialOutcome",
    "TuneProgress",
    "TuneResult",
    "DEFAULT_STORAGE_FILE",
    "default_storage",
    "storage_url",
    "default_study_name",
    "trial_overrides",
    "config_from_params",
    "config_digest",
    "base_params",
    "evaluate_config",
    "tune",
    "best_config_toml",
]

#: The SQLite file a study is kept in when no storage URL is given (current folder).
DEFAULT_STORAGE_FILE = "gripsight-tune.db"

_INSTALL_HINT = "pip install 'gripsight[tune]'"
#: Study user attributes: what every process sharing a study must agree on.
_ATTR_FORMAT = "gripsight.param_names"
_ATTR_OBJECTIVE = "gripsight.objective"
_ATTR_BASE = "gripsight.base_config"
_ATTR_SPACE = "gripsight.search_space"
#: The value of :data:`_ATTR_FORMAT`: trial parameters are named by configuration keys.
#: Studies made before carry no such attribute and name some parameters otherwise
#: (``slip.filter.cutoff_ratio``, ``slip.flow.poly``).
_FORMAT = "configuration keys"
#: Opening an RDB storage creates its tables; two processes doing that at the same moment
#: can collide, so opening is retried (*gripsight*: 5 tries, 0.5 s apart and growing).
_OPEN_TRIES = 5
_OPEN_BACKOFF_S = 0.5

# --------------------------------------------------------------------------- keys


@functools.cache
def _leaf_hint(key: str) -> Any | None:
    """The type hint of configuration key ``key`` (a value, not a section), or None."""
    node: Any = Config
    hint: Any = None
    for part in key.split("."):
        if not (isinstance(node, type) and dataclasses.is_dataclass(node)):
            return None
        hints = typing.get_type_hints(node, include_extras=True)
        if part not in hints:
            return None
        hint = node = hints[part]
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return None  # a section such as slip.flow
    return hint


def _is_config_key(key: str) -> bool:
    return _leaf_hint(key) is not None


def _declared_range(key: str) -> Range | None:
    hint = _leaf_hint(key)
    if typing.get_origin(hint) is not Annotated:
        return None
    ranges = [extra for extra in typing.get_args(hint)[1:] if isinstance(extra, Range)]
    return ranges[0] if ranges else None


def _lookup(tree: Mapping[str, Any], dotted: str) -> Any:
    node: Any = tree
    for part in dotted.split("."):
        node = node[part]
    return node


def _scalar_text(value: Any) -> str:
    """``value`` (a bool, number or string) as a TOML value."""
    return tomli_w.dumps({"v": value})[len("v = "):].strip()


def _stored(value: Any) -> Any:
    """A configuration value as Optuna stores it: a list as its TOML text ``[1, 2]``."""
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_scalar_text(v) for v in value) + "]"
    return value


def _set_value(value: Any) -> str:
    """A stored trial value as the VALUE of ``--set KEY=VALUE``."""
    return value if isinstance(value, str) else _scalar_text(value)


def _number(value: float) -> str:
    return f"{value:g}"


# --------------------------------------------------------------------------- search space


@dataclass(frozen=True)
class Uniform:
    """Floats in ``[low, high]``, log-uniform when ``log``.

    With ``per``, a configuration key, the range is in units of that key's value in the
    base configuration: ``Uniform(0.005, 0.25, per="slip.filter.sample_rate_hz")`` over a
    sample rate of 1000 Hz searches ``[5, 250]``.
    """

    low: float
    high: float
    log: bool = False
    per: str | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise InputError(
                f"Uniform: expected finite low <= high, got {self.low!r}, {self.high!r}"
            )
        if self.log and not self.low > 0:
            raise InputError(f"Uniform: a log range needs low > 0, got {self.low!r}")

    def describe(self) -> str:
        """The range in words: ``0.3 to 0.7``, ``0.005 to 0.25 x KEY, log``."""
        text = f"{_number(self.low)} to {_number(self.high)}"
        if self.per is not None:
            text += f" x {self.per}"
        return text + (", log" if self.log else "")


@dataclass(frozen=True)
class Integers:
    """Integers ``low, low + step, ..., high``."""

    low: int
    high: int
    step: int = 1

    def __post_init__(self) -> None:
        if not (self.low <= self.high and self.step >= 1
                and (self.high - self.low) % self.step == 0):
            raise InputError(
                "Integers: expected low <= high with high - low a multiple of step >= 1, "
                f"got {self.low!r}, {self.high!r}, step {self.step!r}"
            )

    def describe(self) -> str:
        """The range in words: ``1 to 5``, ``9 to 31, step 2``."""
        step = f", step {self.step}" if self.step != 1 else ""
        return f"{self.low} to {self.high}{step}"


@dataclass(frozen=True)
class Choice:
    """One of ``values``: configuration values (a list-valued key's choices are tuples)."""

    values: tuple[Any, ...]

    def __post_init__(self) -> None:
        if len(self.values) == 0:
            raise InputError("Choice: expected at least one value, got ()")
        stored = [_stored(v) for v in self.values]
        if len(set(map(repr, stored))) != len(stored):
            raise InputError(f"Choice: expected different values, got {self.values!r}")

    def describe(self) -> str:
        """The choices as ``--set`` takes them: ``mean | axis``, ``[1] | [1, 2]``."""
        return " | ".join(_set_value(_stored(v)) for v in self.values)


Domain = Uniform | Integers | Choice


@dataclass(frozen=True)
class Dimension:
    """One searched configuration key and its domain.

    Parameters
    ----------
    key : str
        A dotted configuration key, e.g. ``slip.flow.winsize_px``; Optuna stores the
        trial's value under this name.
    domain : Uniform, Integers or Choice
        What is drawn. Its ends (or its numeric choices) must lie in the range the
        configuration declares for ``key``.
    when : tuple of (str, value)
        Draw ``key`` only in trials where each of these configuration keys has that value
        (drawn earlier in the trial, or else the base configuration's); e.g.
        ``(("slip.flow.method", "farneback"),)``. Elsewhere ``key`` keeps the base value.

    Raises
    ------
    InputError
        ``key`` is not a configuration key, or the domain leaves its declared range:
        ``search space: slip.majority: 0 to 2 lies outside the configuration's range
        in (0, 1]``.
    """

    key: str
    domain: Domain
    when: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if not _is_config_key(self.key):
            raise InputError(f"search space: {self.key!r}: not a configuration key")
        for cond_key, value in self.when:
            if not _is_config_key(cond_key):
                raise InputError(
                    f"search space: {self.key}: condition on {cond_key!r}, not a configuration key"
                )
            if not isinstance(value, str | bool | int | float):
                raise InputError(
                    f"search space: {self.key}: condition {cond_key} = {value!r}: expected a "
                    "string, number or boolean"
                )
        d = self.domain
        if isinstance(d, Uniform) and d.per is not None:
            if not _is_config_key(d.per):
                raise InputError(
                    f"search space: {self.key}: range per {d.per!r}, not a configuration key"
                )
            return  # its range in the key's units is known only over a base configuration
        _check_declared_range(self.key, d)

    def resolved(self, base: Config) -> Dimension:
        """This dimension over ``base``: a ``per`` range multiplied out in the key's units."""
        d = self.domain
        if not isinstance(d, Uniform) or d.per is None:
            return self
        factor = _lookup(config_to_dict(base), d.per)
        if isinstance(factor, bool) or not isinstance(factor, int | float):
            raise InputError(
                f"search space: {self.key}: range per {d.per}, which is not a number "
                f"({factor!r})"
            )
        return Dimension(self.key, Uniform(d.low * factor, d.high * factor, log=d.log), self.when)

    def describe(self) -> str:
        """The domain in words, with its condition."""
        text = self.domain.describe()
        if self.when:
            text += " (when " + ", ".join(
                f"{k} = {_set_value(v)}" for k, v in self.when
            ) + ")"
        return text


def _check_declared_range(key: str, domain: Domain) -> None:
    declared = _declared_range(key)
    if declared is None:
        return
    if isinstance(domain, Uniform | Integers):
        if not (declared.allows(domain.low) and declared.allows(domain.high)):
            raise InputError(
                f"search space: {key}: {_number(domain.low)} to {_number(domain.high)} lies "
                f"outside the configuration's range {declared.describe()}"
            )
        return
    for value in domain.values:
        numeric = isinstance(value, int | float) and not isinstance(value, bool)
        if numeric and not declared.allows(value):
            raise InputError(
                f"search space: {key}: choice {_number(value)} lies outside the "
                f"configuration's range {declared.describe()}"
            )


def _check_over(dimension: Dimension, base: Config) -> None:
    """Every end and choice of ``dimension`` is a value ``base`` accepts for its key."""
    key, d = dimension.key, dimension.domain
    _check_declared_range(key, d)
    points = [d.low, d.high] if isinstance(d, Uniform | Integers) else list(d.values)
    for point in points:
        stored = _stored(point)
        text = _set_value(stored)
        try:
            got = _lookup(config_to_dict(apply_overrides(base, [f"{key}={text}"])), key)
        except ConfigError as err:
            why = str(err).removeprefix("--set: ")
            raise InputError(f"search space: {key}: {text} is refused over the base "
                             f"configuration ({why})") from None
        want = [*point] if isinstance(point, tuple) else point
        if got != want:
            raise InputError(f"search space: {key}: {text} reads back as {got!r}")


#: Farneback's own values are searched only where the trial's flow method is Farneback.
_FARNEBACK = (("slip.flow.method", "farneback"),)

#: What ``gripsight tune`` searches by default. The ranges bracket S0's values.
DEFAULT_DIMENSIONS: tuple[Dimension, ...] = (
    Dimension("slip.majority", Uniform(0.3, 0.7)),  # S0 Alg. 1: 0.5
    Dimension("slip.horizontal_band_deg", Uniform(0.0, 45.0)),  # S0 §2.3.4: 25
    # S0 Alg. 1: 0; S0 §4.2 proposes a higher floor.
    Dimension("slip.min_magnitude_px", Uniform(0.0, 0.5)),
    Dimension("slip.horizontal_test", Choice(("mean", "axis"))),  # S0 Alg. 2: mean
    # S0 §2.3.5: 1, 2, 4, 8.
    Dimension("slip.layers", Choice(((1,), (1, 2), (1, 2, 4), (1, 2, 4, 8), (1, 4, 8)))),
    # S0 §2.3.1: 15 px, 3 levels, poly_n 5 with poly_sigma 1.2; OpenCV's documentation
    # recommends poly_sigma 1.1 for poly_n 5 and 1.5 for poly_n 7.
    Dimension("slip.flow.winsize_px", Integers(9, 31, step=2), when=_FARNEBACK),
    Dimension("slip.flow.levels", Integers(1, 5), when=_FARNEBACK),
    Dimension("slip.flow.poly_n", Choice((5, 7)), when=_FARNEBACK),
    Dimension("slip.flow.poly_sigma", Uniform(1.1, 1.5), when=_FARNEBACK),
    Dimension("slip.filter.enabled", Choice((True, False))),  # S0 §2.3.5: on
    # Only the ratio to the sample rate matters (one filter step per frame), so the cutoff
    # is searched as a fraction of the configured sample_rate_hz. S0 §2.3.5: 20 / 1000.
    Dimension(
        "slip.filter.cutoff_hz",
        Uniform(0.005, 0.25, log=True, per="slip.filter.sample_rate_hz"),
        when=(("slip.filter.enabled", True),),
    ),
    Dimension("slip.morphology.kernel_px", Choice((3, 5, 7, 9))),  # *gripsight*: 5
    Dimension("slip.morphology.dilate_iterations", Integers(1, 3)),  # *gripsight*: 2
    Dimension("slip.morphology.erode_iterations", Integers(1, 6)),  # *gripsight*: 4
    Dimension("slip.morphology.restore_iterations", Integers(1, 3)),  # *gripsight*: 2
)

#: Flow methods a search can choose, as ``method`` or ``method:dis_preset``.
_FLOW_METHODS = ("farneback", "dis:ultrafast", "dis:fast", "dis:medium")


@dataclass(frozen=True)
class SearchSpace:
    """What a tuning run searches: configuration keys and their domains.

    Parameters
    ----------
    dimensions : tuple of Dimension
        The searched keys (:data:`DEFAULT_DIMENSIONS` by default: majority, band, floor,
        horizontal test, layers, Farneback's values, the filter and the morphology).
        Every other key keeps the base configuration's value.
    flow_method : tuple of str or None
        Also search the flow method among these: ``"farneback"`` (S0 §2.3.1) or
        ``"dis:<preset>"``. Searched as ``slip.flow.method`` (``farneback`` or ``dis``)
        and, in DIS trials, ``slip.flow.dis_preset`` among the presets named. None keeps
        the base configuration's method.
    flow_scale : tuple of float or None
        Also search ``slip.flow.scale`` among these factors (S0: 1.0). None keeps the
        base's.

    Raises
    ------
    InputError
        A key searched twice, a condition on a key searched later, an unknown flow method,
        or a domain outside its key's declared range.
    """

    dimensions: tuple[Dimension, ...] = DEFAULT_DIMENSIONS
    flow_method: tuple[str, ...] | None = None
    flow_scale: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for method in self.flow_method or ():
            if method not in _FLOW_METHODS:
                raise InputError(
                    f"SearchSpace.flow_method: expected some of {list(_FLOW_METHODS)}, "
                    f"got {method!r}"
                )
        if self.flow_method is not None and not self.flow_method:
            raise InputError("SearchSpace.flow_method: expected at least one method, got ()")
        if self.flow_scale is not None and not self.flow_scale:
            raise InputError("SearchSpace.flow_scale: expected at least one factor, got ()")
        seen: set[str] = set()
        later = {d.key for d in self.all_dimensions()}
        for d in self.all_dimensions():
            if d.key in seen:
                raise InputError(f"search space: {d.key}: searched twice")
            for cond_key, _ in d.when:
                if cond_key in later and cond_key not in seen:
                    raise InputError(
                        f"search space: {d.key}: its condition on {cond_key} must come "
                        f"after {cond_key} is searched"
                    )
            seen.add(d.key)

    def all_dimensions(self) -> tuple[Dimension, ...]:
        """The searched dimensions, the flow method and scale (when searched) first."""
        extra: list[Dimension] = []
        if self.flow_method is not None:
            methods = tuple(dict.fromkeys(m.partition(":")[0] for m in self.flow_method))
            extra.append(Dimension("slip.flow.method", Choice(methods)))
            presets = tuple(p for m in self.flow_method if (p := m.partition(":")[2]))
            if presets:
                extra.append(Dimension(
                    "slip.flow.dis_preset", Choice(presets), when=(("slip.flow.method", "dis"),)
                ))
        if self.flow_scale is not None:
            extra.append(Dimension("slip.flow.scale", Choice(tuple(self.flow_scale))))
        return (*extra, *self.dimensions)

    @property
    def keys(self) -> tuple[str, ...]:
        """The searched configuration keys."""
        return tuple(d.key for d in self.all_dimensions())

    def over(self, base: Config) -> tuple[Dimension, ...]:
        """The dimensions over ``base``: ``per`` ranges in their key's units, all checked.

        Raises
        ------
        InputError
            An end or a choice of a dimension is a value ``base`` refuses for its key
            (e.g. a cutoff at or above half the configured sample rate).
        """
        out = tuple(d.resolved(base) for d in self.all_dimensions())
        for d in out:
            _check_over(d, base)
        return out

    def describe(self) -> dict[str, str]:
        """Each searched key with its domain in words (for help and reports)."""
        return {d.key: d.describe() for d in self.all_dimensions()}


def trial_overrides(params: Mapping[str, Any]) -> list[str]:
    """A trial's parameters as ``--set KEY=VALUE`` overrides.

    Parameters
    ----------
    params : mapping
        Configuration keys to stored values (``FrozenTrial.params``): numbers and booleans
        as themselves, strings as the text ``--set`` takes (a list as ``[1, 2, 4]``).

    Returns
    -------
    list of str
        ``KEY=VALUE`` strings for :func:`~gripsight.config.load_config` or
        :func:`~gripsight.config.apply_overrides`.

    Raises
    ------
    ConfigError
        A name that is not a configuration key.

    Examples
    --------
    >>> trial_overrides({"slip.layers": "[1, 2]", "slip.filter.enabled": True})
    ['slip.layers=[1, 2]', 'slip.filter.enabled=true']
    """
    out: list[str] = []
    for name, value in params.items():
        if not _is_config_key(name):
            raise ConfigError(
                f"trial parameter {name!r}: not a configuration key (a study made by an "
                "older search space?)"
            )
        out.append(f"{name}={_set_value(value)}")
    return out


def config_from_params(base: Config, params: Mapping[str, Any]) -> Config:
    """The configuration a trial's parameters give, over ``base``.

    ``base`` with :func:`trial_overrides` applied by
    :func:`~gripsight.config.apply_overrides`, exactly as ``--set`` applies them.

    Parameters
    ----------
    base : Config
        Values of everything not in ``params``.
    params : mapping
        Configuration keys to stored values (``FrozenTrial.params``);
        ``slip.threshold_px`` may be given too.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        A name that is not a configuration key, or a value the configuration refuses.
    """
    return apply_overrides(base, trial_overrides(params))


def config_digest(config: Config) -> str:
    """SHA-256 of ``config`` less ``slip.threshold_px`` (each trial finds its own).

    Each trial records the digest of the configuration it evaluated (user attribute
    ``config_sha256``), so a configuration can be checked against a trial.
    """
    plain = config_to_dict(config)
    plain["slip"].pop("threshold_px", None)
    text = json.dumps(plain, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _condition_holds(
    dimension: Dimension, drawn: Mapping[str, Any], base_plain: Mapping[str, Any]
) -> bool:
    return all(
        (drawn[k] if k in drawn else _lookup(base_plain, k)) == v for k, v in dimension.when
    )


def _contains(domain: Domain, value: Any) -> bool:
    if isinstance(domain, Choice):
        return _stored(value) in [_stored(v) for v in domain.values]
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    if isinstance(domain, Integers):
        return domain.low <= value <= domain.high and (value - domain.low) % domain.step == 0
    return domain.low <= value <= domain.high


def base_params(base: Config, space: SearchSpace) -> dict[str, Any]:
    """The base configuration's values as trial parameters, where they lie in ``space``.

    Parameters
    ----------
    base : Config
    space : SearchSpace

    Returns
    -------
    dict
        Configuration keys to stored values; a key whose base value is outside its
        domain (or whose condition the base does not meet) is left out, to be drawn.
    """
    return _base_params(base, space.over(base))


def _base_params(base: Config, dimensions: tuple[Dimension, ...]) -> dict[str, Any]:
    plain = config_to_dict(base)
    out: dict[str, Any] = {}
    for d in dimensions:
        value = _lookup(plain, d.key)
        if _condition_holds(d, out, plain) and _contains(d.domain, value):
            stored = _stored(value)
            out[d.key] = float(stored) if isinstance(d.domain, Uniform) else stored
    return out


def _suggest(
    trial: optuna.Trial, dimensions: tuple[Dimension, ...], base: Config
) -> dict[str, Any]:
    """Draw one parameter set, define-by-run: a dimension only where its condition holds."""
    plain = config_to_dict(base)
    drawn: dict[str, Any] = {}
    for d in dimensions:
        if not _condition_holds(d, drawn, plain):
            continue
        dom = d.domain
        if isinstance(dom, Uniform):
            drawn[d.key] = trial.suggest_float(d.key, dom.low, dom.high, log=dom.log)
        elif isinstance(dom, Integers):
            drawn[d.key] = trial.suggest_int(d.key, dom.low, dom.high, step=dom.step)
        else:
            drawn[d.key] = trial.suggest_categorical(d.key, [_stored(v) for v in dom.values])
    return drawn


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
        The best trial's parameters: configuration keys to the values Optuna stored
        (:func:`trial_overrides` makes them ``--set`` overrides).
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
        # First, so that a process opening the study while another creates it never sees
        # the other attributes without it.
        _ATTR_FORMAT: _FORMAT,
        _ATTR_OBJECTIVE: objective,
        _ATTR_BASE: plain,
        _ATTR_SPACE: space.describe(),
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
    _refuse_older_study(optuna, study, study_name, existing)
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


def _refuse_older_study(
    optuna: Any, study: Any, study_name: str, existing: Mapping[str, Any]
) -> None:
    """UsageError when the study's trial parameters are not named by configuration keys."""
    older = any(k.startswith("gripsight.") for k in existing) and (
        existing.get(_ATTR_FORMAT) != _FORMAT
    )
    if not older:
        older = any(
            not _is_config_key(name)
            for t in study.get_trials(deepcopy=False)
            for name in t.params
        )
    if older:
        raise UsageError(
            f"--study {study_name}: this study was made by an older gripsight search space "
            "(its parameters are not named by configuration keys), so its trials cannot be "
            "read as configurations; pick a new --study name"
        )


def _best(optuna: Any, study: Any) -> Any | None:
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not complete:
        return None
    return max(complete, key=lambda t: (t.value, -t.number))


def _searched_keys(params: Mapping[str, Any]) -> tuple[str, ...]:
    return (*(k for k in params if k != "slip.threshold_px"), "slip.threshold_px")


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
        trial is this configuration (its values inside ``space``). The search is of S0's
        temporal layers: ``slip.method`` is set to ``"layers"``.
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
        Optuna is not installed, a bad argument, or a study started differently (or by
        an older search space).
    InputError
        ``space`` searches a value ``base`` refuses for its key.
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
    ``seconds``, ``host``, ``pid`` and ``config_sha256`` (:func:`config_digest` of the
    configuration it evaluated). Its parameters are stored under their configuration keys;
    a study made by an older search space, whose parameters are named otherwise, is
    refused.
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise UsageError(f"--trials: expected 1 or more, got {trials!r}")
    _check_objective(objective)
    optuna = _import_optuna()
    base = Config() if base is None else base
    if base.slip.method != "layers":
        # The searched keys are S0's: each trial runs its temporal layers.
        base = dataclasses.replace(base, slip=dataclasses.replace(base.slip, method="layers"))
    space = SearchSpace() if space is None else space
    dimensions = space.over(base)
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
        study.enqueue_trial(_base_params(base, dimensions), user_attrs={"baseline": True})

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
                drawn = _suggest(trial, dimensions, base)
                config = config_from_params(base, drawn)
                trial.set_user_attr("config_sha256", config_digest(config))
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


def best_config_toml(result: TuneResult) -> str:
    """The best trial's parameters as a TOML snippet for ``gripsight --config``.

    Only the keys the search set are written (``result.searched_keys``, threshold
    included), and ``slip.method = "layers"`` (the search is of S0's layers), in their
    ``[slip...]`` tables, after a comment naming the study, the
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
    # The search ran S0's layers: the snippet says so, or merged into a configuration of
    # the default detector its values would not be used.
    keys = ("slip.method", *(k for k in result.searched_keys if k != "slip.method"))
    for key in keys:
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
    _check_snippet(text, keys, full)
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
