"""The HTML report of a slip evaluation, on a small recorded synthetic dataset."""

from __future__ import annotations

import dataclasses
import html
import re
import sys
from pathlib import Path

import cv2
import pytest

from gripsight.config import Config, FingerParams, SlipParams
from gripsight.errors import UsageError
from gripsight.evaluation.report import write_report
from gripsight.evaluation.slip import (
    SequenceRun,
    Skipped,
    optimize_threshold,
    predict,
    run_sequence,
    summarise,
)
from gripsight.sinks.sequence import SequenceWriter
from gripsight.sources.base import SequenceLabel
from gripsight.synthetic.grasp import GraspScene, SyntheticGraspSource, finger_calibration
from tests.optional import require

require("matplotlib")

SMALL = {"width": 160, "height": 120, "frames": 40}
ODD_NAME = "odd <name> & co"
#: name -> (scene, label written, or None for the scene's own label)
SCENES: dict[str, tuple[GraspScene, SequenceLabel | None]] = {
    "textured/slip": (GraspScene(**SMALL, slip_onset_frame=20, slip_speed_px_per_frame=1.5), None),
    "textured/held": (GraspScene(**SMALL), None),
    "plain/slip": (GraspScene(**SMALL, slip_onset_frame=20, object_textured=False), None),
    "plain/held": (GraspScene(**SMALL, object_textured=False), None),
    # The box slips but the label says it is held: a false positive at any low threshold.
    ODD_NAME: (GraspScene(**SMALL, slip_onset_frame=20, seed=3), SequenceLabel(slip=False)),
    # No label: skipped by the evaluation.
    "unlabelled": (GraspScene(**SMALL), SequenceLabel(slip=None)),
}


def _write(folder: Path, scene: GraspScene, label: SequenceLabel | None) -> None:
    source = SyntheticGraspSource(scene)
    with SequenceWriter(folder, fps=scene.fps, label=label or source.info.label,
                        object=source.info.object, intrinsics=source.info.intrinsics) as w:
        for frame in source:
            w.write(frame)


def _params(scene: GraspScene) -> SlipParams:
    left, right = finger_calibration(scene)
    return dataclasses.replace(
        SlipParams(), fingers=FingerParams(left_closure_to_x_px=left, right_closure_to_x_px=right)
    )


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory: pytest.TempPathFactory
              ) -> tuple[Path, list[SequenceRun], list[Skipped]]:
    root = tmp_path_factory.mktemp("dataset")
    params = _params(GraspScene(**SMALL))
    runs: list[SequenceRun] = []
    skipped: list[Skipped] = []
    for name, (scene, label) in SCENES.items():
        _write(root / name, scene, label)
        result = run_sequence(root / name, name, params)
        if isinstance(result, SequenceRun):
            runs.append(result)
        else:
            skipped.append(result)
    # One more that cannot be read at all, with markup in its reason.
    skipped.append(Skipped("broken", "rgb/000003.png: <corrupt> image"))
    return root, runs, skipped


def _pct(value: float) -> str:
    return f"{100.0 * value:.1f} %"


def _cells(page: str, row_title: str) -> list[str]:
    match = re.search(rf'<tr><td class="name">{row_title}</td>(.*?)</tr>', page)
    assert match, row_title
    return re.findall(r"<td>(.*?)</td>", match.group(1))


def _misses(runs: list[SequenceRun], threshold: float) -> set[str]:
    return {r.sequence for r in runs if predict(r, threshold)[0] != r.label_slip}


@pytest.mark.parametrize("threshold", [1.0, 6.0])
def test_report_matches_the_summary(
    tmp_path: Path, evaluated: tuple[Path, list[SequenceRun], list[Skipped]], threshold: float
) -> None:
    root, runs, skipped = evaluated
    assert {s.sequence for s in skipped} == {"unlabelled", "broken"}
    summary = summarise(runs, skipped, Config(), seconds=1.0, threshold_px=threshold)
    optimized = {"accuracy": optimize_threshold(runs, "accuracy")[0],
                 "recall2": optimize_threshold(runs, "recall2")[0]}
    out = tmp_path / "report"
    index = write_report(out, summary, runs, optimized=optimized)
    assert index == out / "index.html" and index.is_file()
    page = index.read_text(encoding="utf-8")

    # The dataset, the threshold and the table, as in the summary.
    assert html.escape(str(root)) in page
    assert f"threshold {threshold:.4g} px" in page
    for key, title in (("overall", "All"), ("textured", "Textured"),
                       ("untextured", "Untextured")):
        g = summary[key]
        expected = [str(g["tp"] + g["fp"] + g["tn"] + g["fn"])]
        expected += [_pct(g[m]) for m in ("accuracy", "precision", "recall", "f1")]
        expected += [str(g[k]) for k in ("tp", "fp", "tn", "fn")]
        assert _cells(page, title) == expected
    g = summary["overall"]
    for count, outcome in ((g["tp"], "TP"), (g["fn"], "FN"), (g["fp"], "FP"), (g["tn"], "TN")):
        assert f"{count} {outcome}</td>" in page
    early = summary["false_alarms_before_onset"]
    assert f"{early['sequences']} sequences, {early['frames']} frames" in page

    # Every picture exists and is a real PNG of a sensible size; file names are plain.
    sources = re.findall(r'<img[^>]* src="([^"]+)"', page)
    assert "metrics_vs_threshold.png" in sources
    assert len(sources) >= len(runs) + 1
    for src in sources:
        assert re.fullmatch(r"[A-Za-z0-9._/-]+", src), src
        image = cv2.imread(str(out / src))
        assert image is not None, src
        assert 100 <= image.shape[0] <= 2000 and 150 <= image.shape[1] <= 2000, src

    # The worst misses are exactly the misses at this threshold.
    expected_misses = _misses(runs, threshold)
    assert expected_misses  # the dataset has misses at both thresholds
    section = re.search(r'<section id="worst-misses">(.*?)</section>', page, re.S)
    assert section
    named = {html.unescape(n) for n in re.findall(r'data-sequence="([^"]*)"', section.group(1))}
    assert named == expected_misses
    # ... each with a colour frame read from its sequence.
    frames = re.findall(r'<img[^>]* src="(frames/[^"]+)"', section.group(1))
    assert len(frames) == len(expected_misses)
    for src in frames:
        image = cv2.imread(str(out / src))
        assert image is not None and image.shape == (120, 160, 3)

    # Skipped sequences with their reasons, and names and reasons escaped.
    assert "<td class=\"name\">unlabelled</td><td class=\"name\">sequence.json has no " \
           "label.slip</td>" in page
    assert "rgb/000003.png: &lt;corrupt&gt; image" in page
    assert html.escape(ODD_NAME) in page
    assert "<name>" not in page and "<corrupt>" not in page
    # The optimised thresholds are listed.
    for value in optimized.values():
        assert f"{value:.4g} px" in page


def test_misses_come_first_and_plots_are_capped(
    tmp_path: Path, evaluated: tuple[Path, list[SequenceRun], list[Skipped]]
) -> None:
    _, runs, skipped = evaluated
    summary = summarise(runs, skipped, Config(), seconds=1.0, threshold_px=1.0)
    page = write_report(tmp_path, summary, runs, max_sequence_plots=2, worst=1).read_text(
        encoding="utf-8")
    grid = re.search(r'<div class="grid">(.*?)</div>', page, re.S)
    assert grid
    shown = [html.unescape(n) for n in re.findall(r'alt="magnitude of ([^"]*)"', grid.group(1))]
    misses = _misses(runs, 1.0)
    assert 1 <= len(misses) <= 2 and len(shown) == 2
    assert set(shown[: len(misses)]) == misses  # the misses first, then the rest
    assert "2 of 5 sequences plotted" in page


def test_report_needs_matplotlib(
    tmp_path: Path, evaluated: tuple[Path, list[SequenceRun], list[Skipped]],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _, runs, skipped = evaluated
    summary = summarise(runs, skipped, Config(), seconds=1.0)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(UsageError, match=r"pip install 'gripsight\[report\]'"):
        write_report(tmp_path, summary, runs)


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_two_reports_of_one_evaluation_are_byte_identical(
    tmp_path: Path, evaluated: tuple[Path, list[SequenceRun], list[Skipped]],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _, runs, skipped = evaluated
    summary = summarise(runs, skipped, Config(), seconds=1.0, threshold_px=1.0)
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    first = _files(write_report(tmp_path / "a", summary, runs).parent)
    second = _files(write_report(tmp_path / "b", summary, runs).parent)
    assert "index.html" in first and len(first) > 3  # the page and its pictures
    assert first == second
    assert "report written" not in first["index.html"].decode()
    # A date given as SOURCE_DATE_EPOCH is stamped, in UTC.
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "86400")
    page = write_report(tmp_path / "c", summary, runs).read_text(encoding="utf-8")
    assert "report written 1970-01-02 00:00 UTC" in page
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "yesterday")
    with pytest.raises(UsageError, match="SOURCE_DATE_EPOCH: expected whole seconds"):
        write_report(tmp_path / "d", summary, runs)
