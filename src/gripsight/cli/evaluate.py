"""``gripsight evaluate``: the slip detector against a labelled dataset."""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gripsight.cli.common import (
    add_config_options,
    add_scaleout_options,
    load_args_config,
    progress_bar,
)
from gripsight.errors import SourceError, UsageError
from gripsight.evaluation.execute import RunResults, SequenceRunner, find_sequences, run_dataset
from gripsight.evaluation.metrics import OBJECTIVES

__all__ = ["add_evaluate_parser", "format_table", "check_scaleout_options", "with_run_state"]

_DESCRIPTION = """\
Run the slip detector over every sequence of DATASET (every folder below it holding a
sequence.json) and compare with label.slip. A sequence is predicted to slip when any
frame from the grasp start on fires; the grasp start is the closure's first plateau in
gripper.csv: the first frame, once the mean finger closure has risen, from which it stays
still for a few readings (frame 0 without gripper.csv; docs/evaluation.md has the rule).
Prints accuracy, precision, recall and F1 for all, textured and untextured objects, the
confusion matrix, and where labels give onset_frame the detection delay and the false
alarms before the onset. Sequences that cannot be read are listed as skipped; the exit
status is 1 only when nothing could be evaluated.

With --task grasp, every frame with a held label in labels.csv is one case: the S2 grasp
monitor's held against it. Prints per-frame accuracy, precision, recall and F1, ms per
frame and per-sequence accuracy. The gripper colour is --calibration, else each
sequence's calibration/ folder, else a [grasp.gripper_lab] set in --config; a sequence
with none of them is skipped.

With --detector tactile (for tactile sequences: a camera watching a marker array, such
as a GelSight), --task slip scores the marker-field slip model instead of S0: a frame's
score is a slip probability from the tracked markers' field (inhomogeneity, partial
slip, contact shrinking; docs/tactile.md), and its threshold is tactile.slip.threshold_px
(a probability, default 0.5).

With --task tactile, every sequence with a trajectory.csv beside its sequence.json
(columns stamp_s,x_m,y_m,z_m,qx,qy,qz,qw: the robot's pose on the frames' clock,
quaternions scalar last) is tracked by S1's methods and each pair of
tactile.evaluation.pairs (default lk_dx_px:ry_deg, blob_dx_px:ry_deg, brightness:tz_m)
is scored with Spearman's correlation, at lag 0 and at the best lag within
tactile.evaluation.max_lag_s (S1 saw about 2 s of hysteresis). The trajectory is turned
into the sensor's frame by tactile.evaluation.frame_rotation (S1 Eq. 4) and Euler angles
in tactile.evaluation.euler_sequence (S1: zxy, scipy's convention).
"""


def add_evaluate_parser(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
    common: argparse.ArgumentParser,
) -> None:
    """Declare ``gripsight evaluate`` on the main parser's sub-commands."""
    parser = commands.add_parser(
        "evaluate",
        parents=[common],
        help="score the slip detector, the grasp monitor (--task grasp) or the tactile "
        "trackers (--task tactile) on a labelled dataset",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("dataset", metavar="DATASET", type=Path, help="dataset folder")
    parser.add_argument(
        "--task",
        choices=["slip", "grasp", "tactile"],
        default="slip",
        help="slip: the slip detector against label.slip (default); grasp: the grasp "
        "monitor's per-frame held against labels.csv held; tactile: S1's tracked "
        "signals against trajectory.csv",
    )
    parser.add_argument(
        "--detector",
        choices=["s0", "tactile"],
        default="s0",
        help="with --task slip: s0, the RGB-D slip detector (default), or tactile, the "
        "marker-field decision for tactile sequences",
    )
    parser.add_argument(
        "--calibration",
        metavar="gripper.toml",
        type=Path,
        help="with --task grasp: the gripper colour for every sequence (default: each "
        "sequence's calibration/ folder)",
    )
    parser.add_argument("--json", metavar="OUT.json", type=Path, help="write the results as JSON")
    parser.add_argument(
        "--report",
        metavar="DIR",
        type=Path,
        help="write an HTML report (tables, plots, worst misses) into DIR",
    )
    parser.add_argument(
        "--optimize",
        choices=list(OBJECTIVES),
        help="also find the threshold that maximises accuracy, or recall weighted 2:1 over "
        "accuracy (recall2, S0 Table 2), and print the table at it (no flow is recomputed)",
    )
    add_scaleout_options(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_config_options(parser)
    parser.set_defaults(handler=run_evaluate)


def _pct(value: float) -> str:
    return f"{100 * value:.2f}%"


def format_table(summary: dict[str, Any]) -> str:
    """The All / Textured / Untextured table and the confusion matrix as text."""
    groups = [
        ("All", summary["overall"]),
        ("Textured", summary["textured"]),
        ("Untextured", summary["untextured"]),
    ]
    lines = [
        f"threshold      {summary['threshold_px']:.4g} "
        f"({summary.get('threshold_key', 'slip.threshold_px')})",
        f"{'':<14}" + "".join(f"{name:>12}" for name, _ in groups),
    ]
    for key in ("accuracy", "precision", "recall", "f1"):
        lines.append(
            f"{key:<14}"
            + "".join(
                f"{_pct(g[key]) if g['tp'] + g['fp'] + g['tn'] + g['fn'] else '-':>12}"
                for _, g in groups
            )
        )
    lines.append(
        f"{'sequences':<14}"
        + "".join(f"{g['tp'] + g['fp'] + g['tn'] + g['fn']:>12}" for _, g in groups)
    )
    for key in ("tp", "fp", "tn", "fn"):
        lines.append(f"{key:<14}" + "".join(f"{g[key]:>12}" for _, g in groups))
    o = summary["overall"]
    lines += [
        "",
        "confusion matrix (all)   predicted slip   predicted no slip",
        f"  labelled slip          {o['tp']:>14}   {o['fn']:>17}",
        f"  labelled no slip       {o['fp']:>14}   {o['tn']:>17}",
    ]
    d, ds = summary["delay_frames"], summary["delay_s"]
    if d["median"] is not None:
        lines.append(
            f"detection delay          median {d['median']:.1f} frames ({ds['median']:.3f} s), "
            f"p90 {d['p90']:.1f} frames ({ds['p90']:.3f} s)"
        )
    fa = summary["false_alarms_before_onset"]
    lines.append(f"false alarms before onset  {fa['sequences']} sequences, {fa['frames']} frames")
    return "\n".join(lines)


#: ``summary_of(results, seconds)``: a task's JSON summary of the results so far.
SummaryOf = Callable[[RunResults, float], dict[str, Any]]


def check_scaleout_options(args: argparse.Namespace) -> None:
    """``--workers``: 1 or more (a usage error before any data is read)."""
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers: expected 1 or more, got {args.workers}")


def with_run_state(summary: dict[str, Any], results: RunResults) -> dict[str, Any]:
    """``summary`` led by ``interrupted``, ``sequences_finished`` and ``sequences_total``."""
    return {
        "interrupted": results.interrupted,
        "sequences_finished": results.finished,
        "sequences_total": results.total,
        **summary,
    }


def _rewrite_every(total: int) -> int:
    # Each rewrite summarises every finished sequence: about 200 of them per run.
    return max(1, total // 200)


def _run_task(
    args: argparse.Namespace, params: Any, runner: SequenceRunner, summary_of: SummaryOf
) -> tuple[RunResults, float]:
    """Run ``runner`` over the dataset's sequences with a progress bar; the results and
    the seconds taken.

    With ``--json`` the file is written when the run starts and rewritten as sequences
    finish, so that it always holds the run so far.

    Raises
    ------
    SourceError
        No sequence could be evaluated.
    KeyboardInterrupt
        Ctrl-C came before any sequence could be evaluated.
    """
    sequences = find_sequences(args.dataset)
    start = time.perf_counter()
    every = _rewrite_every(len(sequences))

    def save(results: RunResults) -> None:
        if args.json is not None:
            summary = summary_of(results, time.perf_counter() - start)
            _write_json(args.json, with_run_state(summary, results))

    def saved(results: RunResults) -> None:
        if results.finished % every == 0:
            save(results)

    save(RunResults(total=len(sequences)))
    with progress_bar(len(sequences), "sequences", enabled=not args.quiet) as update:
        results = run_dataset(
            sequences,
            params,
            workers=args.workers,
            dask_address=args.dask_address,
            progress=update,
            runner=runner,
            on_result=saved,
        )
    seconds = time.perf_counter() - start
    if not results.runs:
        if results.interrupted:
            save(results)
            raise KeyboardInterrupt
        reasons = "; ".join(f"{s.sequence}: {s.reason}" for s in results.skipped[:3])
        raise SourceError(f"{args.dataset}: nothing could be evaluated ({reasons})")
    return results, seconds


def _print_run(
    args: argparse.Namespace, results: RunResults, evaluated: int, frames: str, seconds: float
) -> None:
    print(
        f"dataset        {args.dataset}: {evaluated} sequences evaluated, "
        f"{len(results.skipped)} skipped, {frames}, {seconds:.1f} s"
    )
    if results.interrupted:
        print(
            f"interrupted    {results.finished} of {results.total} sequences finished; "
            "the numbers cover those only"
        )
    for s in results.skipped:
        print(f"skipped        {s.sequence}: {s.reason}")


def run_evaluate(args: argparse.Namespace) -> int:
    """Handler of ``gripsight evaluate``."""
    if args.task != "slip" and args.detector != "s0":
        raise UsageError("--detector applies to --task slip only")
    if args.task == "grasp":
        return run_evaluate_grasp(args)
    if args.calibration is not None:
        raise UsageError("--calibration applies to --task grasp only")
    if args.task == "tactile":
        return run_evaluate_tactile(args)
    check_scaleout_options(args)
    from gripsight.evaluation.slip import (
        optimize_threshold,
        run_sequence,
        run_tactile_sequence,
        summarise,
        threshold_key,
    )

    config = load_args_config(args)
    detector = args.detector

    def summary_of(results: RunResults, seconds: float) -> dict[str, Any]:
        return summarise(results.runs, results.skipped, config, seconds=seconds, detector=detector)

    if detector == "tactile":
        results, seconds = _run_task(args, config.tactile, run_tactile_sequence, summary_of)
    else:
        results, seconds = _run_task(args, config.slip, run_sequence, summary_of)
    summary = summary_of(results, seconds)
    _print_run(args, results, summary["sequences"], f"{summary['frames']} frames", seconds)
    print(format_table(summary))
    optimized: dict[str, float] = {}
    if args.optimize is not None:
        threshold, value = optimize_threshold(results.runs, args.optimize)
        optimized[args.optimize] = threshold
        key = threshold_key(config, detector)
        at = summarise(
            results.runs,
            results.skipped,
            config,
            seconds=seconds,
            threshold_px=threshold,
            detector=detector,
        )
        summary["optimized"] = {
            "objective": args.optimize,
            "threshold_px": threshold,
            "value": value,
            **{
                k: at[k]
                for k in (
                    "overall",
                    "textured",
                    "untextured",
                    "delay_frames",
                    "delay_s",
                    "false_alarms_before_onset",
                    "per_sequence",
                )
            },
        }
        print()
        print(
            f"optimized for {args.optimize}: {key} = {threshold:.4g} "
            f"(objective {value:.4f}); use --set {key}={threshold:.4g}"
        )
        print(format_table(at))
    if args.json is not None:
        _write_json(args.json, with_run_state(summary, results))
        print(f"json written   {args.json}")
    if args.report is not None:
        from gripsight.evaluation.report import write_report

        index = write_report(args.report, summary, results.runs, optimized=optimized or None)
        print(f"report written {index}")
    return 130 if results.interrupted else 0


def _write_json(path: Path, summary: dict[str, Any]) -> None:
    # Beside it and renamed over it: a reader (or a Ctrl-C) never sees half a file.
    part = path.with_name(f".{path.name}.part")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        part.write_text(json.dumps(_finite(summary), indent=2) + "\n", encoding="utf-8")
        os.replace(part, path)
    except OSError as err:
        raise SourceError(f"{path}: cannot write: {err.strerror or err}") from err


def _finite(value: Any) -> Any:
    if isinstance(value, float) and value != value:  # NaN
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def run_evaluate_grasp(args: argparse.Namespace) -> int:
    """``gripsight evaluate --task grasp``."""
    import dataclasses

    from gripsight.cli.grasp import resolve_gripper_colour
    from gripsight.config import LabRange
    from gripsight.evaluation.grasp import GraspTask, run_grasp_task, summarise_grasp

    if args.optimize is not None or args.report is not None:
        raise UsageError("--optimize and --report apply to --task slip only")
    check_scaleout_options(args)
    config = load_args_config(args)
    given = args.calibration is not None
    if given:
        config, _ = resolve_gripper_colour(config, args.calibration, None)
    task = GraspTask(
        config.grasp,
        use_sequence_calibration=not given,
        require_calibration=not given and config.grasp.gripper_lab == LabRange(),
    )
    config = dataclasses.replace(config, grasp=task.params)

    def summary_of(results: RunResults, seconds: float) -> dict[str, Any]:
        return summarise_grasp(results.runs, results.skipped, config, seconds=seconds)

    results, seconds = _run_task(args, task, run_grasp_task, summary_of)
    summary = summary_of(results, seconds)
    o = summary["overall"]
    _print_run(
        args,
        results,
        summary["sequences"],
        f"{summary['frames']} frames ({summary['labelled_frames']} labelled, "
        f"{summary['invalid_frames']} not judged)",
        seconds,
    )
    print(
        "\n".join(
            [
                f"accuracy       {_pct(o['accuracy'])}",
                f"precision      {_pct(o['precision'])}",
                f"recall         {_pct(o['recall'])}",
                f"f1             {_pct(o['f1'])}",
                f"ms per frame   {summary['ms_per_frame']:.2f}",
                "",
                "confusion matrix (frames)  predicted held   predicted not held",
                f"  labelled held            {o['tp']:>14}   {o['fn']:>18}",
                f"  labelled not held        {o['fp']:>14}   {o['tn']:>18}",
                "",
                f"{'sequence':<32}{'frames':>8}{'accuracy':>10}{'ms/frame':>10}  colour from",
            ]
        )
    )
    for row in summary["per_sequence"]:
        print(
            f"{row['sequence']:<32}{row['labelled_frames']:>8}{_pct(row['accuracy']):>10}"
            f"{row['ms_per_frame']:>10.2f}  {row['calibration']}"
        )
    if args.json is not None:
        _write_json(args.json, with_run_state(summary, results))
        print(f"json written   {args.json}")
    return 130 if results.interrupted else 0


def format_tactile_table(summary: dict[str, Any]) -> str:
    """Per pair: mean Spearman correlation at lag 0 and at the best lag, and the lag."""
    lines = [f"{'pair':<28}{'sequences':>10}{'rho':>9}{'best lag s':>12}{'rho at lag':>12}"]
    for pair, row in summary["pairs"].items():

        def num(value: float | None, fmt: str) -> str:
            return "-" if value is None else format(value, fmt)

        lines.append(
            f"{pair:<28}{row['sequences']:>10}{num(row['rho'], '.3f'):>9}"
            f"{num(row['best_lag_s'], '.2f'):>12}{num(row['rho_at_best_lag'], '.3f'):>12}"
        )
    lines.append("")
    lines.append(f"{'sequence':<36}{'LK points kept':>16}  correlations (rho / at best lag)")
    for row in summary["per_sequence"]:
        kept = f"{row['lk_points_final']}/{row['lk_points_initial']}"
        cells = "  ".join(
            f"{pair.split(':')[0]} {c['rho']:.2f}/{c['rho_at_best_lag']:.2f}"
            for pair, c in row["correlations"].items()
            if c["rho"] is not None and c["rho"] == c["rho"]
        )
        lines.append(f"{row['sequence']:<36}{kept:>16}  {cells or '-'}")
    return "\n".join(lines)


def run_evaluate_tactile(args: argparse.Namespace) -> int:
    """``gripsight evaluate --task tactile``."""
    from gripsight.evaluation.tactile import run_tactile_task, summarise_tactile

    if args.optimize is not None:
        raise UsageError("--optimize applies to --task slip only")
    check_scaleout_options(args)
    config = load_args_config(args)

    def summary_of(results: RunResults, seconds: float) -> dict[str, Any]:
        return summarise_tactile(results.runs, results.skipped, config, seconds=seconds)

    results, seconds = _run_task(args, config.tactile, run_tactile_task, summary_of)
    summary = summary_of(results, seconds)
    _print_run(args, results, summary["sequences"], f"{summary['frames']} frames", seconds)
    print(format_tactile_table(summary))
    if args.json is not None:
        _write_json(args.json, with_run_state(summary, results))
        print(f"json written   {args.json}")
    if args.report is not None:
        from gripsight.evaluation.tactile_report import write_tactile_report

        index = write_tactile_report(args.report, summary, results.runs)
        print(f"report written {index}")
    return 130 if results.interrupted else 0
