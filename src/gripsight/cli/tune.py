"""``gripsight tune``: an Optuna search over the slip detector's parameters.

Argument parsing and printing only; the search is :func:`gripsight.evaluation.tune.tune`.
``python -m gripsight.cli.tune DATASET ...`` runs the command on its own.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gripsight.cli.common import add_scaleout_options, run_handler
from gripsight.config import load_config
from gripsight.errors import UsageError
from gripsight.evaluation.metrics import OBJECTIVES
from gripsight.evaluation.tune import (
    DEFAULT_STORAGE_FILE,
    SearchSpace,
    TuneProgress,
    TuneResult,
    best_config_toml,
    tune,
)

__all__ = ["add_tune_parser", "build_tune_parser", "main"]


def _space_text() -> str:
    indent = " " * 39
    lines = [
        textwrap.fill(
            f"  {key:<36} {span}", width=100, subsequent_indent=indent, break_on_hyphens=False
        )
        for key, span in SearchSpace().describe().items()
    ]
    return "\n".join(lines)


_DESCRIPTION = f"""\
Search the S0 slip detector's parameters (its temporal layers: slip.method = layers,
whatever the base configuration says) on a labelled DATASET (a folder of sequence
folders whose sequence.json carry label.slip) with Optuna. Each trial draws one set
of parameters, runs the detector once over every sequence, and finds the exact best
threshold_px for the objective (the threshold is not drawn). The first trial of a new
study is the base configuration (--config / --set), so the best is never worse than it.

Searched, by configuration key (everything else stays at the base configuration):
{_space_text()}
The cutoff is drawn on a log scale as a fraction of the configured
slip.filter.sample_rate_hz (5 to 250 Hz at the default 1000 Hz) and stored in Hz.
--flow-methods and --flow-scales add slip.flow.method (with slip.flow.dis_preset in DIS
trials) and slip.flow.scale to the search. Each trial's parameters are stored in the
study under these keys, with the values `--set KEY=VALUE` takes.

Trials are kept in an Optuna storage: by default the SQLite file ./{DEFAULT_STORAGE_FILE}
in the current folder. A study is continued when it exists, so a run can be stopped
(Ctrl-C finishes the running trial and keeps every finished one) and started again
later. To share one study between processes on several machines, give them all the same
PostgreSQL --storage URL and --study name (and different --seed values); each adds its
own --trials, and the best over all of them is printed. The study must have been started
with the same objective, base configuration and search space; a study made by an older
gripsight, whose parameters are not named by configuration keys, is refused: pick a new
--study name.

At the end the best value and its sequence-level confusion numbers (as TOML comments)
and a TOML snippet are printed on stdout: the searched keys and threshold_px, to merge
into the configuration file given to `gripsight --config` (stdout as a whole is valid
TOML). Progress goes to stderr."""

_EPILOG = f"""\
Examples:
  gripsight tune grasps/ --trials 100
  gripsight tune grasps/ --trials 100 --objective recall2 --config gripper.toml
  gripsight tune grasps/ --trials 50 --seed 1 > tuned.toml
  # on each machine, one study in PostgreSQL (pip install 'gripsight[tune]'):
  gripsight tune /data/grasps --trials 50 --seed $RANDOM \\
      --storage postgresql://user:password@db-host:5432/gripsight --study grasps-v1

Optuna is optional: pip install 'gripsight[tune]' (Optuna and the PostgreSQL driver).
Objectives: {', '.join(OBJECTIVES)} (S0 Tables 1 and 2)."""


def add_tune_parser(commands: Any, common: argparse.ArgumentParser) -> None:
    """Add the ``tune`` command to the ``gripsight`` parser.

    Parameters
    ----------
    commands : argparse subparsers action
        ``parser.add_subparsers(...)`` of the main parser.
    common : argparse.ArgumentParser
        Parent parser with the options every command takes (``--debug``).
    """
    parser: argparse.ArgumentParser = commands.add_parser(
        "tune",
        parents=[common],
        help="search the slip detector's parameters on a labelled dataset (Optuna)",
        description=_DESCRIPTION,
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_arguments(parser)


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "dataset", metavar="DATASET", type=Path,
        help="folder of sequence folders, each with sequence.json and label.slip",
    )
    parser.add_argument(
        "--trials", metavar="N", type=int, required=True,
        help="trials for this process to run (processes sharing a study add theirs)",
    )
    parser.add_argument(
        "--objective", choices=OBJECTIVES, default="accuracy",
        help="what to maximise: accuracy (S0 Table 1) or recall2 = (2 recall + accuracy) / 3 "
        "(S0 Table 2); default accuracy",
    )
    parser.add_argument(
        "--storage", metavar="URL",
        help=f"Optuna storage URL (SQLAlchemy), e.g. sqlite:///tune.db or "
        f"postgresql://user:password@host:5432/db; default: sqlite file "
        f"./{DEFAULT_STORAGE_FILE} in the current folder",
    )
    parser.add_argument(
        "--study", metavar="NAME", dest="study_name",
        help="study name; default: the dataset folder's name and the objective, "
        "e.g. grasps-accuracy. An existing study is continued",
    )
    parser.add_argument(
        "--seed", metavar="N", type=int,
        help="seed of the TPE sampler (same seed, fresh study, one process: same trials)",
    )
    add_scaleout_options(parser)
    parser.add_argument(
        "--quiet", action="store_true", help="no progress bar on stderr"
    )
    parser.add_argument(
        "--flow-methods", metavar="LIST", type=_flow_methods,
        help="also search the flow method among these, comma-separated, e.g. "
        "farneback,dis:ultrafast,dis:fast (choices: farneback, dis:ultrafast, dis:fast, "
        "dis:medium); Farneback's own values are searched only in Farneback trials. "
        "Default: the base configuration's method, unsearched",
    )
    parser.add_argument(
        "--flow-scales", metavar="LIST", type=_flow_scales,
        help="also search slip.flow.scale among these factors, e.g. 1,0.5; "
        "default: the base configuration's, unsearched",
    )
    parser.add_argument(
        "--config", metavar="FILE", type=Path,
        help="base TOML configuration: values of everything not searched",
    )
    parser.add_argument(
        "--paper", action="store_const", const="paper", default="gripsight", dest="preset",
        help="base configuration: the published pipeline as written (see gripsight "
        "slip --help); --config and --set apply on top",
    )
    parser.add_argument(
        "--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
        help="override one base configuration value, e.g. --set slip.background.max_depth_m=0.4 "
        "(repeatable; the value is read as TOML)",
    )
    parser.set_defaults(handler=run_tune)


class _Bar:
    """A tqdm bar over trials on stderr, showing the best value so far."""

    def __init__(self, total: int, enabled: bool) -> None:
        self._bar: Any = None
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit="trial", file=sys.stderr, dynamic_ncols=True)

    def update(self, report: TuneProgress) -> None:
        if self._bar is None:
            return
        best = "-" if report.best_value is None else f"{report.best_value:.4f}"
        self._bar.set_postfix_str(
            f"trial {report.done}/{report.total} (#{report.trial_number}), "
            f"best {best} (#{report.best_trial_number})",
            refresh=False,
        )
        self._bar.update(1)

    def write(self, text: str) -> None:
        if self._bar is None:
            print(text, file=sys.stderr)
        else:
            self._bar.write(text, file=sys.stderr)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _flow_methods(text: str) -> tuple[str, ...]:
    methods = tuple(m.strip() for m in text.split(",") if m.strip())
    try:
        SearchSpace(flow_method=methods)
    except ValueError as err:  # InputError is a ValueError
        raise argparse.ArgumentTypeError(str(err).split(": ", 1)[-1]) from None
    return methods


def _flow_scales(text: str) -> tuple[float, ...]:
    try:
        scales = tuple(float(v) for v in text.split(",") if v.strip())
        SearchSpace(flow_scale=scales)
    except ValueError as err:  # InputError is a ValueError
        raise argparse.ArgumentTypeError(str(err).split(": ", 1)[-1]) from None
    return scales


def run_tune(args: argparse.Namespace) -> int:
    """Handler of ``gripsight tune``: run the search and print the best trial.

    Returns 0, or 130 when Ctrl-C stopped the search early (the best so far is printed).
    """
    if args.trials < 1:
        raise UsageError(f"--trials: expected 1 or more, got {args.trials}")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed: expected 0 or more, got {args.seed}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers: expected 1 or more, got {args.workers}")
    base = load_config(args.config, args.overrides, preset=args.preset)
    space = SearchSpace(flow_method=args.flow_methods, flow_scale=args.flow_scales)
    bar = _Bar(args.trials, enabled=not args.quiet)
    try:
        result = tune(
            args.dataset,
            trials=args.trials,
            objective=args.objective,
            base=base,
            space=space,
            storage=args.storage,
            study_name=args.study_name,
            seed=args.seed,
            workers=args.workers,
            dask_address=args.dask_address,
            progress=bar.update,
            on_interrupt=lambda: bar.write(
                "gripsight tune: stopping after the running trial (Ctrl-C again to abandon it)"
            ),
        )
    finally:
        bar.close()
    _print_result(result)
    return 130 if result.interrupted else 0


def _print_result(result: TuneResult) -> None:
    if result.interrupted:
        print(
            f"gripsight tune: interrupted after {result.trials_done} trial(s); "
            "finished trials are kept in the study",
            file=sys.stderr,
        )
    lines = [
        f"study             {result.study_name}",
        f"storage           {result.storage}",
        f"trials            {result.trials_done} by this process, "
        f"{result.trials_in_study} completed in the study",
    ]
    if result.best_value is None or result.best_confusion is None:
        lines.append("best              none (no trial completed)")
        print("\n".join(f"# {line}" for line in lines))
        return
    c = result.best_confusion
    lines += [
        f"best trial        #{result.best_trial_number}",
        f"objective         {result.objective} = {result.best_value:.4f}",
        f"accuracy          {c.accuracy:.4f}",
        f"precision         {c.precision:.4f}",
        f"recall            {c.recall:.4f}",
        f"confusion         tp {c.tp}  fp {c.fp}  tn {c.tn}  fn {c.fn}",
    ]
    # Comments, so that stdout as a whole is the TOML snippet `--config` reads.
    print("\n".join(f"# {line}" for line in lines))
    sys.stdout.write(best_config_toml(result))


def build_tune_parser() -> argparse.ArgumentParser:
    """A parser for ``tune`` alone (``python -m gripsight.cli.tune``)."""
    parser = argparse.ArgumentParser(
        prog="gripsight tune",
        description=_DESCRIPTION,
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback when something fails"
    )
    _add_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``gripsight tune`` with ``argv``; returns the exit status."""
    return run_handler(build_tune_parser().parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
