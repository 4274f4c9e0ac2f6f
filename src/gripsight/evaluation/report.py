"""An HTML report of a slip evaluation: tables, threshold curves and per-sequence plots.

The page is one self-contained ``index.html`` (inline CSS, no script, nothing fetched
from the network) next to the PNG files it shows:

- ``metrics_vs_threshold.png``: accuracy, precision, recall, F1 and the ``recall2``
  objective against the threshold, from the stored per-frame statistics (no flow is
  recomputed);
- ``sequences/NNN-NAME.png``: one magnitude-over-time plot per sequence;
- ``frames/NNN-NAME.png``: one colour frame of each of the worst misses.

References
----------
S0 §3: accuracy and recall-weighted objectives of the threshold search.
"""

from __future__ import annotations

import html
import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from gripsight.errors import GripsightError, SourceError, UsageError
from gripsight.evaluation.metrics import OBJECTIVES, objective_value
from gripsight.evaluation.slip import SequenceRun, confusions, predict

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["write_report"]

_MATPLOTLIB_MISSING = "--report needs matplotlib: pip install 'gripsight[report]'"

_CORRECT_COLOUR = "#1e7b34"
_WRONG_COLOUR = "#b3261e"
_SCORE_COLOUR = "#1f4e99"
_PRE_GRASP_COLOUR = "#9aa4b1"
_THRESHOLD_COLOUR = "#b3261e"
_ONSET_COLOUR = "#e08a00"
_OPTIMIZED_COLOURS = ("#6a3d9a", "#1b9e77", "#d95f02", "#7570b3")

_SEQUENCE_FIGSIZE_IN = (4.4, 2.5)
_METRICS_FIGSIZE_IN = (8.0, 4.2)
_DPI = 90
_THUMBNAIL_WIDTH_PX = 320
#: Points of the regular threshold grid of the metric-vs-threshold plot.
_THRESHOLD_GRID_POINTS = 301
#: Up to this many distinct sequence maxima are added to the grid, so every step of the
#: curves is drawn exactly; beyond it the grid alone is used.
_MAX_EXACT_STEPS = 200
#: The threshold axis runs this far past the largest value it must show.
_THRESHOLD_AXIS_HEADROOM = 1.1
#: The threshold axis turns logarithmic when the values it shows span this ratio.
_LOG_AXIS_MIN_RANGE = 30.0
_MAX_FILE_STEM = 60


@dataclass(frozen=True)
class _Case:
    """One sequence's verdict at the report's threshold."""

    index: int
    run: SequenceRun
    predicted: bool
    first_slip_frame: int | None
    stem: str

    @property
    def correct(self) -> bool:
        return self.predicted == bool(self.run.label_slip)

    @property
    def outcome(self) -> str:
        if self.run.label_slip:
            return "TP" if self.predicted else "FN"
        return "FP" if self.predicted else "TN"

    def miss_margin_px(self, threshold_px: float) -> float:
        """How far the largest counted score lies on the wrong side of the threshold."""
        peak = self.run.max_magnitude_px
        if self.outcome == "FN":
            return math.inf if peak is None else threshold_px - peak
        if self.outcome == "FP":
            return -math.inf if peak is None else peak - threshold_px
        return 0.0


def write_report(
    out_dir: Path,
    summary: Mapping[str, Any],
    runs: Sequence[SequenceRun],
    *,
    optimized: Mapping[str, float] | None = None,
    max_sequence_plots: int = 60,
    worst: int = 6,
    dataset: str | Path | None = None,
) -> Path:
    """Write an HTML report of a slip evaluation into ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        Folder for ``index.html`` and its PNG files; created if missing. Files of an
        earlier report there are overwritten.
    summary : mapping
        From :func:`gripsight.evaluation.slip.summarise` over ``runs``; its numbers fill
        the tables, its ``threshold_px`` is the threshold the plots mark.
    runs : sequence of SequenceRun
        The evaluated sequences (their folders are read again only for the frames shown
        of the worst misses).
    optimized : mapping of str to float, optional
        Thresholds found by a search, by objective name (``"accuracy"``, ``"recall2"``),
        marked on the metric-vs-threshold plot and listed with their values.
    max_sequence_plots : int
        At most this many per-sequence plots, misses first (worst first), then the
        correct sequences by name.
    worst : int
        How many false negatives and how many false positives the *worst misses* section
        shows, each with one colour frame.
    dataset : str or Path, optional
        Dataset folder named in the title; by default found from the runs' paths.

    Returns
    -------
    Path
        ``out_dir / "index.html"``.

    Raises
    ------
    UsageError
        matplotlib is not installed, or ``max_sequence_plots`` or ``worst`` is negative.
    SourceError
        A file of the report cannot be written.

    Notes
    -----
    A false negative's distance is ``threshold - max magnitude`` (a sequence without a
    valid frame counts as the farthest), a false positive's ``max magnitude -
    threshold``. The frame shown is the onset frame of a false negative (the middle
    frame without an onset) and the first slip frame of a false positive.
    """
    try:
        import matplotlib  # noqa: F401
    except ImportError as err:
        raise UsageError(_MATPLOTLIB_MISSING) from err
    if max_sequence_plots < 0:
        raise UsageError(f"max_sequence_plots: expected >= 0, got {max_sequence_plots}")
    if worst < 0:
        raise UsageError(f"worst: expected >= 0, got {worst}")

    out = Path(out_dir)
    threshold = float(summary["threshold_px"])
    marked = dict(optimized or {})
    ordered = sorted(runs, key=lambda r: r.sequence)
    cases = []
    for i, run in enumerate(ordered):
        predicted, first = predict(run, threshold)
        cases.append(_Case(i, run, predicted, first, f"{i:03d}-{_safe_stem(run.sequence)}"))
    misses = sorted(
        (c for c in cases if not c.correct),
        key=lambda c: (-c.miss_margin_px(threshold), c.run.sequence),
    )
    fn = [c for c in misses if c.outcome == "FN"][:worst]
    fp = [c for c in misses if c.outcome == "FP"][:worst]
    shown = (misses + [c for c in cases if c.correct])[:max_sequence_plots]

    try:
        (out / "sequences").mkdir(parents=True, exist_ok=True)
        (out / "frames").mkdir(exist_ok=True)
        metrics_png = "metrics_vs_threshold.png"
        _plot_metrics(out / metrics_png, ordered, threshold, marked)
        plotted: set[str] = set()
        for case in [*shown, *fn, *fp]:
            if case.stem not in plotted:
                _plot_sequence(out / _sequence_png(case), case, threshold)
                plotted.add(case.stem)
        thumbnails = {c.stem: _write_thumbnail(out, c) for c in [*fn, *fp]}
        page = _page(
            summary,
            cases,
            shown=shown,
            fn=fn,
            fp=fp,
            misses=misses,
            thumbnails=thumbnails,
            metrics_png=metrics_png,
            optimized=marked,
            runs=ordered,
            dataset=_dataset_name(dataset, ordered),
        )
        index = out / "index.html"
        index.write_text(page, encoding="utf-8")
    except OSError as err:
        raise SourceError(f"{out}: cannot write the report: {err.strerror or err}") from err
    return index


# ----------------------------------------------------------------------------- names


def _safe_stem(name: str) -> str:
    """A file-name stem from a sequence name: letters, digits, ``_`` and ``-`` only."""
    stem = re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_-")
    return (stem or "sequence")[:_MAX_FILE_STEM]


def _sequence_png(case: _Case) -> str:
    return f"sequences/{case.stem}.png"


def _dataset_name(dataset: str | Path | None, runs: Sequence[SequenceRun]) -> str:
    if dataset is not None:
        return str(dataset)
    roots = set()
    for run in runs:
        path = Path(run.path)
        depth = 0 if run.sequence == "." else len(PurePosixPath(run.sequence).parts)
        inside = 0 < depth <= len(path.parents)
        roots.add(str(path.parents[depth - 1]) if inside else str(path))
    if not roots:
        return "(no sequence evaluated)"
    return roots.pop() if len(roots) == 1 else "(several folders)"


# ----------------------------------------------------------------------------- plots


def _new_figure(size_in: tuple[float, float]) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size_in, dpi=_DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _threshold_axis(
    runs: Sequence[SequenceRun], marked: Sequence[float]
) -> tuple[np.ndarray, float | None]:
    """Thresholds to evaluate and, when the maxima span decades, a symlog linear range."""
    maxima = sorted({m for r in runs if (m := r.max_magnitude_px) is not None})
    top = max([*maxima, *marked, 0.0])
    top = top * _THRESHOLD_AXIS_HEADROOM if top > 0 else 1.0
    grid = np.linspace(0.0, top, _THRESHOLD_GRID_POINTS)
    positive = [m for m in [*maxima, *marked] if m > 0]
    linthresh = None
    if positive:
        low = 10.0 ** math.floor(math.log10(min(positive)))
        if top / low >= _LOG_AXIS_MIN_RANGE:
            linthresh = low
            grid = np.union1d(grid, np.geomspace(low, top, _THRESHOLD_GRID_POINTS))
    if len(maxima) <= _MAX_EXACT_STEPS:
        grid = np.union1d(grid, np.asarray(maxima, dtype=np.float64))
    return grid, linthresh


def _plot_metrics(
    path: Path, runs: Sequence[SequenceRun], threshold: float, marked: Mapping[str, float]
) -> None:
    points, linthresh = _threshold_axis(runs, [threshold, *marked.values()])
    curves: dict[str, list[float]] = {
        "accuracy": [], "precision": [], "recall": [], "F1": [], "recall2": []
    }
    for t in points:
        c = confusions(runs, float(t))["overall"]
        curves["accuracy"].append(c.accuracy)
        curves["precision"].append(c.precision)
        curves["recall"].append(c.recall)
        curves["F1"].append(c.f1)
        curves["recall2"].append(objective_value(c, "recall2"))
    figure = _new_figure(_METRICS_FIGSIZE_IN)
    ax = figure.add_subplot()
    styles = {
        "accuracy": ("#1f4e99", "-"),
        "precision": ("#2ca02c", "-"),
        "recall": ("#d62728", "-"),
        "F1": ("#7f7f7f", "--"),
        "recall2": ("#9467bd", ":"),
    }
    for name, values in curves.items():
        colour, style = styles[name]
        label = "recall2 = (2 recall + accuracy) / 3" if name == "recall2" else name
        ax.plot(points, values, drawstyle="steps-post", color=colour, linestyle=style,
                linewidth=1.6, label=label)
    ax.axvline(threshold, color="black", linewidth=1.2, label=f"threshold {threshold:.4g} px")
    for i, (name, value) in enumerate(sorted(marked.items())):
        ax.axvline(value, color=_OPTIMIZED_COLOURS[i % len(_OPTIMIZED_COLOURS)],
                   linestyle="-.", linewidth=1.2, label=f"best {name}: {value:.4g} px")
    ax.set_xlim(0.0, float(points[-1]))
    if linthresh is not None:
        ax.set_xscale("symlog", linthresh=linthresh, linscale=0.3)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("threshold (px)" if linthresh is None else
                  f"threshold (px; logarithmic above {linthresh:.3g})")
    ax.set_ylabel("value over all sequences")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    figure.savefig(path)


def _plot_sequence(path: Path, case: _Case, threshold: float) -> None:
    run = case.run
    scores = np.asarray(run.scores_px, dtype=np.float64)
    frames = np.arange(scores.size)
    start = run.grasp_start_frame
    figure = _new_figure(_SEQUENCE_FIGSIZE_IN)
    ax = figure.add_subplot()
    if start > 0:
        ax.axvspan(-0.5, start - 0.5, color=_PRE_GRASP_COLOUR, alpha=0.15, linewidth=0)
        ax.plot(frames[: start + 1], scores[: start + 1], color=_PRE_GRASP_COLOUR,
                linewidth=1.2)
    ax.plot(frames[start:], scores[start:], color=_SCORE_COLOUR, linewidth=1.4)
    ax.axhline(threshold, color=_THRESHOLD_COLOUR, linestyle="--", linewidth=1.0)
    if start > 0:
        ax.axvline(start, color="#555555", linestyle=":", linewidth=1.0)
    if run.label_slip and run.onset_frame is not None:
        ax.axvline(run.onset_frame, color=_ONSET_COLOUR, linewidth=1.4)
    with np.errstate(invalid="ignore"):
        fired = np.flatnonzero(scores[start:] > threshold) + start
    if fired.size:
        ax.scatter(fired, scores[fired], s=9, color=_WRONG_COLOUR, zorder=3)
    finite = scores[np.isfinite(scores)]
    top = max(float(finite.max()) if finite.size else 0.0, threshold)
    ax.set_ylim(0.0, top * 1.15 if top > 0 else 1.0)
    ax.set_xlim(-0.5, max(scores.size - 0.5, 0.5))
    ax.set_xlabel("frame", fontsize=8)
    ax.set_ylabel("magnitude (px)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, alpha=0.25)
    ax.set_title(
        f"{_shorten(run.sequence, 48)}\n"
        f"label {_slip_word(run.label_slip)}, predicted {_slip_word(case.predicted)}",
        fontsize=8,
        color=_CORRECT_COLOUR if case.correct else _WRONG_COLOUR,
    )
    figure.savefig(path)


def _shorten(text: str, width: int) -> str:
    return text if len(text) <= width else "…" + text[-(width - 1) :]


def _slip_word(value: bool | None) -> str:
    if value is None:
        return "unknown"
    return "slip" if value else "no slip"


# ----------------------------------------------------------------------------- frames


def _shown_frame(case: _Case) -> int:
    run = case.run
    if case.outcome == "FP" and case.first_slip_frame is not None:
        index = case.first_slip_frame
    elif run.onset_frame is not None:
        index = run.onset_frame
    else:
        index = run.frames // 2
    return min(max(index, 0), max(run.frames - 1, 0))


def _write_thumbnail(out: Path, case: _Case) -> tuple[str | None, int, str | None]:
    """``(relative PNG path or None, frame index, reason when not written)``."""
    from gripsight.sources.sequence import SequenceSource

    index = _shown_frame(case)
    try:
        colour = None
        for frame in SequenceSource(case.run.path):
            if frame.index >= index:
                colour = frame.colour
                break
    except (GripsightError, cv2.error) as err:
        return None, index, str(err)
    if colour is None:
        return None, index, f"the sequence has no frame {index}"
    height, width = colour.shape[:2]
    if width > _THUMBNAIL_WIDTH_PX:
        size = (_THUMBNAIL_WIDTH_PX, max(1, round(height * _THUMBNAIL_WIDTH_PX / width)))
        colour = np.asarray(
            cv2.resize(colour, size, interpolation=cv2.INTER_AREA), dtype=np.uint8
        )
    relative = f"frames/{case.stem}.png"
    ok, encoded = cv2.imencode(".png", np.ascontiguousarray(colour[:, :, ::-1]))
    if not ok:
        return None, index, "cannot encode the frame as PNG"
    (out / relative).write_bytes(encoded.tobytes())
    return relative, index, None


# ----------------------------------------------------------------------------- HTML

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 1.5em auto;
       max-width: 1200px; padding: 0 1em; color: #1d1d1f; line-height: 1.4; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; }
h2 { font-size: 1.2em; margin-top: 1.8em; border-bottom: 1px solid #ddd; }
h3 { font-size: 1.05em; }
.sub { color: #555; margin-top: 0; }
table { border-collapse: collapse; margin: 0.6em 0; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #d0d0d0; padding: 0.25em 0.7em; text-align: right; }
th { background: #f3f4f6; }
td.name, th.name { text-align: left; }
td.ok { color: #1e7b34; } td.bad { color: #b3261e; font-weight: 600; }
.confusion td { min-width: 5em; text-align: center; font-size: 1.1em; }
.grid { display: flex; flex-wrap: wrap; gap: 6px; }
.grid figure { margin: 0; }
.grid figcaption, .miss .facts { font-size: 0.85em; }
.miss { display: flex; flex-wrap: wrap; gap: 12px; align-items: flex-start;
        border: 1px solid #e3e3e3; padding: 8px; margin: 8px 0; }
.miss h4 { margin: 0 0 0.3em 0; width: 100%; }
img.frame { height: 225px; }
.facts dt { font-weight: 600; } .facts dd { margin: 0 0 0.3em 0; }
.key span { display: inline-block; margin-right: 1.2em; }
code, pre { font-size: 0.85em; }
pre { background: #f6f8fa; padding: 0.8em; overflow-x: auto; }
"""


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def _pct(value: float) -> str:
    return f"{100.0 * value:.1f} %"


def _num(value: float | None, unit: str = "", digits: int = 2) -> str:
    if value is None:
        return "—"
    return f"{value:.{digits}f}{unit}"


def _px(value: float | None) -> str:
    return "—" if value is None else f"{value:.4g} px"


def _report_date() -> str | None:
    """The date to stamp: ``SOURCE_DATE_EPOCH`` (UTC) when set, else none.

    No wall-clock stamp, so the same evaluation gives a byte-identical report
    (https://reproducible-builds.org/specs/source-date-epoch/).

    Raises
    ------
    UsageError
        ``SOURCE_DATE_EPOCH`` is not a whole number of seconds.
    """
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is None or not epoch.strip():
        return None
    try:
        stamp = datetime.fromtimestamp(int(epoch), tz=UTC)
    except (ValueError, OverflowError, OSError) as err:
        raise UsageError(
            f"SOURCE_DATE_EPOCH: expected whole seconds since 1970, got {epoch!r}"
        ) from err
    return stamp.strftime("%Y-%m-%d %H:%M UTC")


def _page(
    summary: Mapping[str, Any],
    cases: Sequence[_Case],
    *,
    shown: Sequence[_Case],
    fn: Sequence[_Case],
    fp: Sequence[_Case],
    misses: Sequence[_Case],
    thumbnails: Mapping[str, tuple[str | None, int, str | None]],
    metrics_png: str,
    optimized: Mapping[str, float],
    runs: Sequence[SequenceRun],
    dataset: str,
) -> str:
    threshold = float(summary["threshold_px"])
    when = _report_date()
    seconds = float(summary.get("seconds", 0.0))
    frames = int(summary.get("frames", 0))
    rate = f", {frames / seconds:.1f} frames/s" if seconds > 0 else ""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>Slip evaluation: {_e(dataset)}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>Slip evaluation of {_e(dataset)}</h1>",
        f'<p class="sub">threshold {_e(_px(threshold))} · '
        + ("" if when is None else f"report written {_e(when)} · ")
        + f"{_e(summary.get('sequences', len(cases)))} sequences evaluated, "
        f"{_e(len(summary.get('skipped', [])))} skipped · {_e(frames)} frames in "
        f"{_e(f'{seconds:.1f}')} s{_e(rate)}</p>",
    ]
    parts += _results_section(summary, threshold)
    parts += _timing_section(summary)
    parts += _skipped_section(summary)
    parts += _threshold_section(metrics_png, threshold, optimized, runs)
    parts += _worst_section(fn, fp, misses, thumbnails, threshold)
    parts += _sequences_section(cases, shown, threshold)
    parts += _config_section(summary)
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _results_section(summary: Mapping[str, Any], threshold: float) -> list[str]:
    rows = []
    for key, title in (("overall", "All"), ("textured", "Textured"),
                       ("untextured", "Untextured")):
        g = summary[key]
        n = g["tp"] + g["fp"] + g["tn"] + g["fn"]
        cells = [_pct(g[m]) for m in ("accuracy", "precision", "recall", "f1")]
        cells += [str(g[k]) for k in ("tp", "fp", "tn", "fn")]
        rows.append(
            f'<tr><td class="name">{_e(title)}</td><td>{_e(n)}</td>'
            + "".join(f"<td>{_e(c)}</td>" for c in cells)
            + "</tr>"
        )
    g = summary["overall"]
    return [
        "<h2>Results</h2>",
        f"<p>A sequence is predicted to slip when any valid frame from the grasp start on "
        f"has a magnitude above {_e(_px(threshold))}. Textured and untextured count only "
        f"sequences whose <code>sequence.json</code> says so.</p>",
        '<table class="results"><tr><th class="name">sequences</th><th>n</th>'
        "<th>accuracy</th><th>precision</th><th>recall</th><th>F1</th>"
        "<th>TP</th><th>FP</th><th>TN</th><th>FN</th></tr>",
        *rows,
        "</table>",
        "<h3>Confusion matrix (all sequences)</h3>",
        '<table class="confusion"><tr><th></th><th>predicted slip</th>'
        "<th>predicted no slip</th></tr>",
        f'<tr><th>labelled slip</th><td class="ok">{_e(g["tp"])} TP</td>'
        f'<td class="bad">{_e(g["fn"])} FN</td></tr>',
        f'<tr><th>labelled no slip</th><td class="bad">{_e(g["fp"])} FP</td>'
        f'<td class="ok">{_e(g["tn"])} TN</td></tr>',
        "</table>",
    ]


def _timing_section(summary: Mapping[str, Any]) -> list[str]:
    frames = summary.get("delay_frames", {})
    secs = summary.get("delay_s", {})
    early = summary.get("false_alarms_before_onset", {})
    return [
        "<h2>Detection delay and early alarms</h2>",
        "<p>Delay: frames from the labelled onset to the first slip frame at or after it, "
        "over slipping sequences detected after their onset.</p>",
        '<table class="delay"><tr><th class="name"></th><th>median</th><th>90th percentile'
        "</th></tr>",
        f'<tr><td class="name">delay (frames)</td><td>{_e(_num(frames.get("median"), "", 1))}'
        f'</td><td>{_e(_num(frames.get("p90"), "", 1))}</td></tr>',
        f'<tr><td class="name">delay (seconds)</td><td>{_e(_num(secs.get("median"), " s", 3))}'
        f'</td><td>{_e(_num(secs.get("p90"), " s", 3))}</td></tr>',
        "</table>",
        f"<p>False alarms before the onset (slipping sequences that fired between the grasp "
        f"start and the labelled onset): {_e(early.get('sequences', 0))} sequences, "
        f"{_e(early.get('frames', 0))} frames.</p>",
    ]


def _skipped_section(summary: Mapping[str, Any]) -> list[str]:
    skipped = summary.get("skipped", [])
    out = ['<h2 id="skipped">Skipped sequences</h2>']
    if not skipped:
        return [*out, "<p>None.</p>"]
    out.append('<table class="skipped"><tr><th class="name">sequence</th>'
               '<th class="name">reason</th></tr>')
    out += [
        f'<tr><td class="name">{_e(s["sequence"])}</td><td class="name">{_e(s["reason"])}</td>'
        "</tr>"
        for s in skipped
    ]
    out.append("</table>")
    return out


def _threshold_section(
    metrics_png: str,
    threshold: float,
    optimized: Mapping[str, float],
    runs: Sequence[SequenceRun],
) -> list[str]:
    out = [
        "<h2>Metrics against the threshold</h2>",
        f'<img src="{_e(metrics_png)}" alt="accuracy, precision, recall, F1 and recall2 '
        'against the threshold">',
        f"<p>Black line: the threshold evaluated ({_e(_px(threshold))}). recall2 is the "
        "objective that weights recall twice as much as accuracy.</p>",
    ]
    if optimized:
        out.append('<table class="optimized"><tr><th class="name">objective</th>'
                   "<th>threshold</th><th>accuracy</th><th>recall</th><th>objective value"
                   "</th></tr>")
        for name, value in sorted(optimized.items()):
            c = confusions(runs, value)["overall"]
            objective = (
                _pct(objective_value(c, name)) if name in OBJECTIVES else "—"
            )
            out.append(
                f'<tr><td class="name">{_e(name)}</td><td>{_e(_px(value))}</td>'
                f"<td>{_e(_pct(c.accuracy))}</td><td>{_e(_pct(c.recall))}</td>"
                f"<td>{_e(objective)}</td></tr>"
            )
        out.append("</table>")
    return out


def _facts(case: _Case, threshold: float, frame_note: str) -> str:
    run = case.run
    margin = case.miss_margin_px(threshold)
    side = "below" if case.outcome == "FN" else "above"
    items = [
        ("max magnitude", _px(run.max_magnitude_px)),
        (f"{side} threshold by", "—" if math.isinf(margin) else _px(margin)),
        ("label onset", "—" if run.onset_frame is None else str(run.onset_frame)),
        ("grasp start", str(run.grasp_start_frame)),
        ("first slip frame",
         "—" if case.first_slip_frame is None else str(case.first_slip_frame)),
        ("frame shown", frame_note),
    ]
    return '<dl class="facts">' + "".join(
        f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in items
    ) + "</dl>"


def _miss_card(
    case: _Case,
    thumbnails: Mapping[str, tuple[str | None, int, str | None]],
    threshold: float,
) -> str:
    png, index, reason = thumbnails[case.stem]
    if png is None:
        image = f"<p>frame {_e(index)} not shown: {_e(reason)}</p>"
        note = f"{index} (not readable)"
    else:
        image = f'<img class="frame" src="{_e(png)}" alt="colour frame {_e(index)}">'
        note = str(index)
    name = case.run.sequence
    return (
        f'<div class="miss" data-sequence="{_e(name)}" data-outcome="{_e(case.outcome)}">'
        f"<h4>{_e(name)}</h4>{image}"
        f'<img src="{_e(_sequence_png(case))}" alt="magnitude of {_e(name)}">'
        f"{_facts(case, threshold, note)}</div>"
    )


def _worst_section(
    fn: Sequence[_Case],
    fp: Sequence[_Case],
    misses: Sequence[_Case],
    thumbnails: Mapping[str, tuple[str | None, int, str | None]],
    threshold: float,
) -> list[str]:
    n_fn = sum(1 for c in misses if c.outcome == "FN")
    n_fp = len(misses) - n_fn
    out = ['<section id="worst-misses">', "<h2>Worst misses</h2>"]
    for title, chosen, total, order in (
        ("False negatives: slip labelled, not detected", fn, n_fn,
         "farthest below the threshold first; frame shown: the labelled onset (the middle "
         "frame without one)"),
        ("False positives: no slip labelled, slip detected", fp, n_fp,
         "farthest above the threshold first; frame shown: the first slip frame"),
    ):
        out.append(f"<h3>{_e(title)} ({_e(len(chosen))} of {_e(total)})</h3>")
        if not chosen:
            out.append("<p>None.</p>")
            continue
        out.append(f"<p>{_e(order)}.</p>")
        out += [_miss_card(c, thumbnails, threshold) for c in chosen]
    out.append("</section>")
    return out


def _sequences_section(
    cases: Sequence[_Case], shown: Sequence[_Case], threshold: float
) -> list[str]:
    out = [
        "<h2>Sequences</h2>",
        f"<p>{_e(len(shown))} of {_e(len(cases))} sequences plotted, misses first. "
        "Title green: correct, red: wrong.</p>",
        '<p class="key"><span>blue: magnitude counted</span>'
        "<span>grey: before the grasp start (not counted)</span>"
        f"<span>red dashed: threshold {_e(_px(threshold))}</span>"
        "<span>orange: labelled onset</span><span>red dots: slip frames</span></p>",
        '<div class="grid">',
    ]
    out += [
        f'<figure><img src="{_e(_sequence_png(c))}" alt="magnitude of {_e(c.run.sequence)}">'
        "</figure>"
        for c in shown
    ]
    out += ["</div>", "<details><summary>Every sequence</summary>",
            '<table class="per-sequence"><tr><th class="name">sequence</th><th>label</th>'
            "<th>predicted</th><th>outcome</th><th>first slip frame</th>"
            "<th>max magnitude</th></tr>"]
    for c in cases:
        css = "ok" if c.correct else "bad"
        first = "—" if c.first_slip_frame is None else str(c.first_slip_frame)
        out.append(
            f'<tr><td class="name">{_e(c.run.sequence)}</td>'
            f"<td>{_e(_slip_word(c.run.label_slip))}</td><td>{_e(_slip_word(c.predicted))}"
            f'</td><td class="{css}">{_e(c.outcome)}</td><td>{_e(first)}</td>'
            f"<td>{_e(_px(c.run.max_magnitude_px))}</td></tr>"
        )
    out += ["</table>", "</details>"]
    return out


def _config_section(summary: Mapping[str, Any]) -> list[str]:
    config = summary.get("config")
    if config is None:
        return []
    text = json.dumps(config, indent=2, default=str)
    return [
        "<h2>Configuration</h2>",
        f"<details><summary>slip parameters used</summary><pre>{_e(text)}</pre></details>",
    ]
