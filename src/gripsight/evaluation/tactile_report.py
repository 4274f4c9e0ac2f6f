"""Pictures of a tactile evaluation: each sequence's signals against the robot's (S1 Fig. 9).

    gripsight evaluate DATASET --task tactile --report DIR

writes ``DIR/index.html`` (the pairs table, a row per sequence) and one PNG per sequence
with, per pair, the normalised estimate, the normalised truth and the truth moved by the
best lag.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gripsight.errors import SourceError, UsageError
from gripsight.evaluation.report import _new_figure, _safe_stem
from gripsight.evaluation.tactile import TactileRun
from gripsight.evaluation.trajectory import normalise_signal

__all__ = ["write_tactile_report"]


def _plot(path: Path, run: TactileRun) -> None:
    pairs = list(run.correlations.items())
    figure = _new_figure((7.0, 1.9 * max(1, len(pairs))))
    axes = figure.subplots(max(1, len(pairs)), 1, squeeze=False)[:, 0]
    t = np.asarray(run.stamps_s)
    for ax, (pair, c) in zip(axes, pairs, strict=False):
        estimate, truth = pair.split(":")
        sign = -1.0 if estimate.startswith("-") else 1.0
        e = normalise_signal(sign * np.asarray(run.signals[estimate.removeprefix("-")]))
        g = normalise_signal(np.asarray(run.signals[truth]))
        ax.plot(t, g, color="0.3", lw=1.2, ls="--", label=f"{truth} (truth)")
        if np.isfinite(c.best_lag_s) and c.best_lag_s != 0:
            ax.plot(
                t + c.best_lag_s,
                g,
                color="0.6",
                lw=1.0,
                ls=":",
                label=f"truth {c.best_lag_s:+.1f} s",
            )
        ax.plot(t, e, color="tab:blue", lw=1.2, label=estimate)
        ax.set_title(f"{pair}: rho {c.rho:.3f}, at best lag {c.rho_at_best_lag:.3f}", fontsize=9)
        ax.set_ylabel("normalised", fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    figure.savefig(path)


def write_tactile_report(
    out_dir: str | Path, summary: dict[str, Any], runs: Sequence[TactileRun]
) -> Path:
    """Write the report into ``out_dir``; returns the path of ``index.html``."""
    try:
        import matplotlib  # noqa: F401
    except ImportError as err:
        raise UsageError("--report needs matplotlib: pip install 'gripsight[report]'") from err
    out = Path(out_dir)
    rows = []
    try:
        (out / "sequences").mkdir(parents=True, exist_ok=True)
        for i, run in enumerate(sorted(runs, key=lambda r: r.sequence)):
            png = f"sequences/{i:03d}-{_safe_stem(run.sequence)}.png"
            _plot(out / png, run)
            rows.append(
                f"<h3>{html.escape(run.sequence)}</h3><p>LK points "
                f"{run.lk_points_final} of {run.lk_points_initial} at the end</p>"
                f'<img src="{png}" alt="{html.escape(run.sequence)}">'
            )
        table = "".join(
            f"<tr><td>{html.escape(p)}</td><td>{v['sequences']}</td>"
            f"<td>{_num(v['rho'])}</td><td>{_num(v['best_lag_s'], '.2f')}</td>"
            f"<td>{_num(v['rho_at_best_lag'])}</td></tr>"
            for p, v in summary["pairs"].items()
        )
        page = (
            "<!doctype html><meta charset='utf-8'><title>gripsight tactile evaluation</title>"
            "<h1>Tactile tracking against the robot</h1>"
            f"<p>{summary['sequences']} sequences, {summary['frames']} frames; Spearman's "
            "correlation (S1 §3), mean over sequences.</p>"
            "<table border=1 cellpadding=4><tr><th>pair</th><th>sequences</th><th>rho</th>"
            f"<th>best lag s</th><th>rho at best lag</th></tr>{table}</table>" + "".join(rows)
        )
        index = out / "index.html"
        index.write_text(page, encoding="utf-8")
    except OSError as err:
        raise SourceError(f"{out}: cannot write the report: {err.strerror or err}") from err
    return index


def _num(value: float | None, fmt: str = ".3f") -> str:
    return "-" if value is None else format(value, fmt)
