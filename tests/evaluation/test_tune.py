"""Tuning: trials re-evaluate to their stored values, the TOML snippet reproduces the best
configuration, and two processes share one PostgreSQL study."""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

from gripsight.config import Config, config_to_dict, load_config
from gripsight.errors import InputError, UsageError
from gripsight.evaluation.tune import (
    Choice,
    Dimension,
    SearchSpace,
    Uniform,
    base_params,
    best_config_toml,
    config_digest,
    config_from_params,
    default_study_name,
    evaluate_config,
    storage_url,
    trial_overrides,
    tune,
)
from gripsight.sinks.sequence import SequenceWriter
from gripsight.synthetic.grasp import (
    GraspScene,
    Squeeze,
    SyntheticGraspSource,
    finger_calibration,
)
from tests.optional import require

optuna = require("optuna")

POSTGRES_ENV = "GRIPSIGHT_TEST_POSTGRES_URL"

_SCENE = dict(width=160, height=120, frames=30, grasp_close_frame=5, lift_start_frame=8)
_SEQUENCES = {
    "slip-fast": dict(seed=1, slip_onset_frame=16, slip_speed_px_per_frame=1.5, slip_frames=10),
    "slip-slow": dict(seed=2, slip_onset_frame=14, slip_speed_px_per_frame=0.25, slip_frames=16),
    "held-squeeze": dict(seed=3, squeeze=Squeeze(start_frame=12, frames=6, stretch=1.10)),
    "held-drift": dict(seed=4, background_motion=(1.0, 0.5)),
}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Four labelled 160x120 sequences, two that slip and two that are held."""
    root = tmp_path_factory.mktemp("grasps")
    for name, extra in _SEQUENCES.items():
        source = SyntheticGraspSource(GraspScene(**_SCENE, **extra))  # type: ignore[arg-type]
        info = source.info
        with SequenceWriter(
            root / name, fps=info.fps, intrinsics=info.intrinsics, camera=info.camera,
            label=info.label, object=info.object,
        ) as writer:
            for frame in source:
                writer.write(frame)
    return root


@pytest.fixture(scope="module")
def base() -> Config:
    """Defaults plus the synthetic gripper's finger calibration, on S0's layers (what a
    tuning run searches and runs)."""
    left, right = finger_calibration(GraspScene(**_SCENE))  # type: ignore[arg-type]
    config = Config()
    fingers = dataclasses.replace(
        config.slip.fingers, left_closure_to_x_px=left, right_closure_to_x_px=right
    )
    slip = dataclasses.replace(config.slip, fingers=fingers, method="layers")
    return dataclasses.replace(config, slip=slip)


def _finger_overrides(config: Config) -> list[str]:
    f = config.slip.fingers
    return [
        f"slip.method=\"{config.slip.method}\"",
        f"slip.fingers.left_closure_to_x_px={[list(p) for p in f.left_closure_to_x_px]}",
        f"slip.fingers.right_closure_to_x_px={[list(p) for p in f.right_closure_to_x_px]}",
    ]


def test_trial_values_reproduce_and_snippet_loads(
    dataset: Path, base: Config, tmp_path: Path
) -> None:
    storage = f"sqlite:///{tmp_path / 'tune.db'}"
    result = tune(
        dataset, trials=4, objective="accuracy", base=base, storage=storage,
        study_name="s", seed=3, workers=1,
    )
    assert result.trials_done == 4 and result.trials_in_study == 4
    assert not result.interrupted
    assert result.best_config is not None and result.best_value is not None

    study = optuna.load_study(study_name="s", storage=storage)
    trials = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(trials) == 4
    # The first trial is the base configuration, so the best is never below it.
    baseline = evaluate_config(dataset, base, "accuracy")
    assert trials[0].user_attrs["baseline"] is True
    assert trials[0].params == base_params(base, SearchSpace())
    assert trials[0].value == baseline.value
    assert result.best_value == max(t.value for t in trials) >= baseline.value

    # The best trial's stored value, threshold and counts are what its parameters give.
    best = next(t for t in trials if t.number == result.best_trial_number)
    again = evaluate_config(dataset, config_from_params(base, best.params), "accuracy")
    assert again.value == best.value == result.best_value
    assert again.threshold_px == best.user_attrs["threshold_px"]
    assert result.best_confusion == again.confusion
    assert result.best_config.slip.threshold_px == again.threshold_px

    # The snippet, loaded with the base's other values, is the best configuration.
    snippet = best_config_toml(result)
    path = tmp_path / "tuned.toml"
    path.write_text(snippet, encoding="utf-8")
    assert load_config(path, _finger_overrides(base)) == result.best_config
    # Only searched keys and the threshold are written.
    written = load_config(path)
    assert written.slip.fingers == Config().slip.fingers
    assert "max_depth_m" not in snippet and "threshold_px" in snippet


def test_continue_study_and_refuse_other_objective(
    dataset: Path, base: Config, tmp_path: Path
) -> None:
    storage = f"sqlite:///{tmp_path / 'tune.db'}"
    first = tune(dataset, trials=1, base=base, storage=storage, study_name="s", workers=1)
    second = tune(dataset, trials=1, base=base, storage=storage, study_name="s", workers=1)
    assert (first.trials_in_study, second.trials_in_study) == (1, 2)
    with pytest.raises(UsageError, match="objective 'accuracy'"):
        tune(dataset, trials=1, objective="recall2", base=base, storage=storage,
             study_name="s", workers=1)
    with pytest.raises(UsageError, match="base configuration"):
        tune(dataset, trials=1, storage=storage, study_name="s", workers=1)


def test_cli_prints_best_and_toml(
    dataset: Path, base: Config, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from gripsight.cli.tune import add_tune_parser

    parser = argparse.ArgumentParser(prog="gripsight")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true")
    add_tune_parser(parser.add_subparsers(dest="command"), common)
    config = tmp_path / "base.toml"
    config.write_text(
        "[slip.fingers]\n"
        + "\n".join(o.removeprefix("slip.fingers.").replace("=", " = ", 1)
                    for o in _finger_overrides(base) if o.startswith("slip.fingers."))
        + "\n",
        encoding="utf-8",
    )
    monkeypatch.chdir(tmp_path)
    args = parser.parse_args(
        ["tune", str(dataset), "--trials", "1", "--workers", "1", "--quiet",
         "--config", str(config)]
    )
    assert args.handler(args) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "gripsight-tune.db").is_file()  # the default storage
    assert f"study             {default_study_name(dataset, 'accuracy')}" in out
    assert "confusion         tp " in out
    stdout_toml = tmp_path / "out.toml"
    stdout_toml.write_text(out, encoding="utf-8")
    # stdout as a whole is the TOML snippet; trial 0 is the base configuration.
    baseline = evaluate_config(dataset, base, "accuracy")
    tuned = load_config(stdout_toml, _finger_overrides(base))
    assert tuned == dataclasses.replace(
        base, slip=dataclasses.replace(base.slip, threshold_px=baseline.threshold_px)
    )


def test_help_names_what_is_searched() -> None:
    from gripsight.cli.tune import build_tune_parser

    text = build_tune_parser().format_help()
    for key in ("slip.majority", "slip.layers", "slip.flow.winsize_px", "postgresql://",
                "gripsight-tune.db", "gripsight[tune]"):
        assert key in text


def test_missing_optuna_names_the_extra(
    dataset: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "optuna", None)
    with pytest.raises(UsageError, match=r"pip install 'gripsight\[tune\]'"):
        tune(dataset, trials=1, storage="sqlite:///unused.db")


def test_bad_arguments(dataset: Path) -> None:
    with pytest.raises(UsageError, match="--trials"):
        tune(dataset, trials=0)
    with pytest.raises(UsageError, match="--objective"):
        tune(dataset, trials=1, objective="f1")  # type: ignore[arg-type]


def _postgres_url() -> str:
    url = os.environ.get(POSTGRES_ENV)
    if url:
        return url
    message = (
        f"{POSTGRES_ENV} is not set: run `.ci/postgres.sh` (as root) and export its URL, "
        f"e.g. export {POSTGRES_ENV}=\"$(.ci/postgres.sh)\""
    )
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI=true: the PostgreSQL test must run. {message}")
    pytest.skip(message)


def test_two_processes_share_one_postgres_study(
    dataset: Path, base: Config, tmp_path: Path
) -> None:
    url = _postgres_url()
    storage = storage_url(url)
    study_name = f"test-{uuid.uuid4().hex}"
    trials = 3
    command = [
        sys.executable, "-m", "gripsight.cli.tune", str(dataset), "--trials", str(trials),
        "--storage", url, "--study", study_name, "--workers", "1", "--quiet",
        *(arg for o in _finger_overrides(base) for arg in ("--set", o)),
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    procs = [
        subprocess.Popen(
            [*command, "--seed", str(seed)], cwd=tmp_path, env=env,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        for seed in (1, 2)
    ]
    outputs = [p.communicate(timeout=300) for p in procs]
    try:
        for proc, (out, err) in zip(procs, outputs, strict=True):
            assert proc.returncode == 0, f"exit {proc.returncode}\n{out}\n{err}"
            assert "# best trial" in out
        study = optuna.load_study(study_name=study_name, storage=storage)
        complete = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
        assert len(complete) == 2 * trials
        pids = {t.user_attrs["pid"] for t in complete}
        assert pids == {p.pid for p in procs}
        for pid in pids:
            assert sum(t.user_attrs["pid"] == pid for t in complete) == trials
        # The best printed by the process that finished last covers both processes' trials.
        assert f"{2 * trials} completed in the study" in "".join(o for o, _ in outputs)
    finally:
        optuna.delete_study(study_name=study_name, storage=storage)


def test_flow_method_search_draws_farneback_values_only_for_farneback(
    dataset: Path, base: Config, tmp_path: Path
) -> None:
    space = SearchSpace(flow_method=("farneback", "dis:ultrafast"), flow_scale=(1.0, 0.5))
    result = tune(
        dataset, trials=5, base=base, space=space, storage=f"sqlite:///{tmp_path / 't.db'}",
        study_name="flow", seed=0, workers=1,
    )
    study = optuna.load_study(study_name="flow", storage=f"sqlite:///{tmp_path / 't.db'}")
    trials = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    methods = {t.params["slip.flow.method"] for t in trials}
    assert methods <= {"farneback", "dis"}
    for t in trials:
        farneback = t.params["slip.flow.method"] == "farneback"
        assert ("slip.flow.winsize_px" in t.params) == farneback
        # The DIS preset is its own key, drawn only in DIS trials.
        assert t.params.get("slip.flow.dis_preset") == (None if farneback else "ultrafast")
        config = config_from_params(base, t.params)
        assert config.slip.flow.method == t.params["slip.flow.method"].split(":")[0]
        assert config.slip.flow.scale == t.params["slip.flow.scale"]
    assert result.best_config is not None
    path = tmp_path / "best.toml"
    path.write_text(best_config_toml(result), encoding="utf-8")
    loaded = load_config(path, _finger_overrides(base))
    assert loaded.slip.flow.method == result.best_config.slip.flow.method
    assert loaded.slip.flow.dis_preset == result.best_config.slip.flow.dis_preset
    assert loaded == result.best_config
    with pytest.raises(ValueError, match="flow_method"):
        SearchSpace(flow_method=("dis:slow",))


_ALL_FLOW = SearchSpace(
    flow_method=("farneback", "dis:ultrafast", "dis:fast", "dis:medium"), flow_scale=(1.0, 0.5)
)


def _config_value(config: Config, key: str) -> object:
    node: object = config_to_dict(config)
    for part in key.split("."):
        assert isinstance(node, dict) and part in node, f"{key}: no {part!r} here"
        node = node[part]
    return node


def test_every_searched_name_is_a_configuration_key() -> None:
    keys = _ALL_FLOW.keys
    assert len(set(keys)) == len(keys)
    assert {"slip.filter.cutoff_hz", "slip.flow.winsize_px", "slip.flow.poly_n",
            "slip.flow.poly_sigma", "slip.flow.method", "slip.flow.dis_preset"} <= set(keys)
    for key in keys:
        assert not isinstance(_config_value(Config(), key), dict), f"{key} is a section"
    assert set(_ALL_FLOW.describe()) == set(keys)  # what --help lists
    # A base configuration's own values, stored as trial parameters and set back with
    # --set, change nothing; over the paper preset (Farneback) that covers every key.
    for preset in ("gripsight", "paper"):
        config = load_config(None, preset=preset)
        params = base_params(config, _ALL_FLOW)
        assert set(params) <= set(keys)
        assert load_config(None, trial_overrides(params), preset=preset) == config
    paper = base_params(load_config(None, preset="paper"), _ALL_FLOW)
    assert set(paper) == set(keys) - {"slip.flow.dis_preset"}


def test_the_cutoff_is_searched_in_hz_over_the_configured_sample_rate() -> None:
    base = load_config(None, ["slip.filter.sample_rate_hz=30", "slip.filter.cutoff_hz=3"])
    (cutoff,) = (d for d in SearchSpace().over(base) if d.key == "slip.filter.cutoff_hz")
    assert isinstance(cutoff.domain, Uniform) and cutoff.domain.log
    assert (cutoff.domain.low, cutoff.domain.high) == pytest.approx((0.15, 7.5))
    # The base's own cutoff (20 Hz of 1000 Hz) is stored as it is, in Hz.
    assert base_params(Config(), SearchSpace())["slip.filter.cutoff_hz"] == 20.0


def test_trial_params_applied_as_set_overrides_give_the_evaluated_config(
    dataset: Path, base: Config, tmp_path: Path
) -> None:
    storage = f"sqlite:///{tmp_path / 'tune.db'}"
    space = SearchSpace(flow_method=("farneback", "dis:fast"))
    tune(dataset, trials=4, base=base, space=space, storage=storage, study_name="keys",
         seed=5, workers=1)
    study = optuna.load_study(study_name="keys", storage=storage)
    trials = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(trials) == 4
    drawn_keys: set[str] = set()
    for t in trials:
        assert set(t.params) <= set(space.keys)
        drawn_keys |= set(t.params)
        overrides = trial_overrides(t.params)
        assert [o.partition("=")[0] for o in overrides] == list(t.params)
        # The base given as --set, then the trial's parameters as --set: the configuration
        # the trial evaluated, byte for byte.
        config = load_config(None, [*_finger_overrides(base), *overrides])
        assert config_digest(config) == t.user_attrs["config_sha256"]
        assert config == config_from_params(base, t.params)
        for key, value in t.params.items():
            got = _config_value(config, key)
            assert got == (value if not isinstance(got, list) else _list_of(value))
    assert "slip.flow.winsize_px" in drawn_keys  # Farneback trials were drawn too
    # Re-evaluated through the --set route, a trial gives its stored value and threshold.
    last = trials[-1]
    again = evaluate_config(
        dataset, load_config(None, [*_finger_overrides(base), *trial_overrides(last.params)]),
        "accuracy",
    )
    assert (again.value, again.threshold_px) == (last.value, last.user_attrs["threshold_px"])


def _list_of(text: object) -> list[int]:
    assert isinstance(text, str) and text.startswith("[") and text.endswith("]")
    return [int(v) for v in text[1:-1].split(",")]


def test_searched_range_outside_the_declared_range_is_refused(
    dataset: Path, tmp_path: Path
) -> None:
    with pytest.raises(
        InputError,
        match=r"^search space: slip\.majority: 0 to 0\.7 lies outside the configuration's "
        r"range in \(0, 1\]$",
    ):
        Dimension("slip.majority", Uniform(0.0, 0.7))
    with pytest.raises(InputError, match=r"^search space: slip\.morphology\.kernel_px: choice 0"):
        Dimension("slip.morphology.kernel_px", Choice((0, 3)))
    with pytest.raises(InputError, match=r"^search space: slip\.flow\.scale: choice 2 "):
        SearchSpace(flow_scale=(1.0, 2.0))
    with pytest.raises(InputError, match=r"'slip\.filter\.cutoff_ratio': not a configuration"):
        Dimension("slip.filter.cutoff_ratio", Uniform(0.005, 0.25))
    with pytest.raises(InputError, match=r"slip\.layers: \[0, 1\] is refused"):
        layers = Dimension("slip.layers", Choice(((1,), (0, 1))))
        SearchSpace(dimensions=(layers,)).over(Config())
    # A range per the sample rate reaching its Nyquist limit, over a 30 Hz base: refused
    # by tune before any storage is opened or trial run, in one line naming the key.
    nyquist = SearchSpace(dimensions=(
        Dimension("slip.filter.cutoff_hz",
                  Uniform(0.005, 0.6, log=True, per="slip.filter.sample_rate_hz")),
    ))
    base = load_config(None, ["slip.filter.sample_rate_hz=30", "slip.filter.cutoff_hz=3"])
    refused = r"^search space: slip\.filter\.cutoff_hz: 18\.0 is refused .* 15\.0\), got 18\.0\)$"
    with pytest.raises(InputError, match=refused) as info:
        tune(dataset, trials=1, base=base, space=nyquist,
             storage=f"sqlite:///{tmp_path / 'never.db'}", workers=1)
    assert "\n" not in str(info.value)
    assert not (tmp_path / "never.db").exists()


def _older_study(storage: str, name: str, *, attrs: bool) -> None:
    """A study as an older search space wrote it: a cutoff ratio, not a configuration key."""
    study = optuna.create_study(storage=storage, study_name=name, direction="maximize")
    if attrs:
        study.set_user_attr("gripsight.objective", "accuracy")
    study.add_trial(optuna.trial.create_trial(
        params={"slip.majority": 0.5, "slip.filter.cutoff_ratio": 0.02},
        distributions={
            "slip.majority": optuna.distributions.FloatDistribution(0.3, 0.7),
            "slip.filter.cutoff_ratio": optuna.distributions.FloatDistribution(
                0.005, 0.25, log=True
            ),
        },
        value=0.75,
        user_attrs={"threshold_px": 1.0, "tp": 1, "fp": 0, "tn": 2, "fn": 1},
    ))


def test_study_made_by_an_older_search_space_is_refused(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from gripsight.cli.tune import main

    storage = f"sqlite:///{tmp_path / 'old.db'}"
    _older_study(storage, "old", attrs=True)
    _older_study(storage, "old-bare", attrs=False)
    for name in ("old", "old-bare"):
        with pytest.raises(UsageError, match=rf"^--study {name}: this study was made by an "
                           r"older gripsight search space.*pick a new --study name$"):
            tune(dataset, trials=1, storage=storage, study_name=name, workers=1)
    assert main([str(dataset), "--trials", "1", "--storage", storage, "--study", "old",
                 "--quiet", "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("gripsight: error: --study old: ") and "\n" not in err
    # Nothing was added to it.
    study = optuna.load_study(study_name="old", storage=storage)
    assert len(study.get_trials()) == 1
