"""Tactile slip on the GelSight Mini clips: in-sample and leave-one-object-out accuracy.

    python benchmarks/tactile_slip.py [DATA] [--cache FILE] [--train] [--per-clip] [--features a,b]

Runs :class:`gripsight.tactile.slip.TactileSlipDetector` over every labelled clip of DATA
(default shared/data/tactile/gelsight; objects = its top-level folders) and keeps each
judged frame's features. It then fits the logistic model (a clip's logit is a soft
maximum of its frames' logits, so that the fitted model decides as the detector does: a
clip slips when its most slip-like frame does) and prints

- the shipped model's accuracy (``SLIP_MODEL`` at ``tactile.slip.threshold_px``),
- the accuracy of a model fitted on all clips, scored on them (in-sample),
- leave-one-object-out: fitted on the other objects' clips, scored on the held-out
  object's, in turn.

and the recall (slip clips called slip) of each, then, per held-out object, its clips,
slip clips and accuracy. ``--per-clip`` lists each clip's verdict from the shipped model
(:func:`gripsight.tactile.slip.judge_sequence`) and the index of its most slip-like
frame, which shows whether a verdict comes from the contact's end or from a short clip's
start. A clip with no judged frame (or one that cannot be read) is one line naming it,
never a traceback.

``--features a,b`` fits and scores on those of ``FEATURE_NAMES`` only (the shipped
model's line still uses all of them), to see which features carry the decision.

``--train`` also prints the fitted model as the ``SLIP_MODEL`` literal to paste into
``src/gripsight/tactile/slip.py``. ``--cache FILE`` keeps the features (an ``.npz``) so
that a second run does not track the clips again. Object names are used only to group
clips for leave-one-object-out, never as features.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from scipy.special import logsumexp

from gripsight.config import TactileParams
from gripsight.errors import GripsightError
from gripsight.sources import open_source
from gripsight.tactile.slip import (
    FEATURE_NAMES,
    SLIP_MODEL,
    SequenceVerdict,
    SlipModel,
    TactileSlipDetector,
    judge_sequence,
    trailing_mean,
)

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "tactile" / "gelsight"
#: Soft-maximum temperature of a clip's frame logits while fitting.
TEMPERATURE = 0.5
#: L2 penalty on the standardised weights.
L2 = 1.0

Clip = tuple[str, str, bool, NDArray[np.float64]]  # name, object, label, (frames, features)


def collect(root: Path, params: TactileParams) -> tuple[list[Clip], list[SequenceVerdict]]:
    """Every labelled clip's per-frame features (frames that could not be judged left out)
    and the shipped model's verdict on it."""
    clips: list[Clip] = []
    verdicts: list[SequenceVerdict] = []
    for document in sorted(root.glob("*/*/sequence.json")):
        folder = document.parent
        if folder.parent.name == "excluded":
            continue
        label = json.loads(document.read_text())["label"]["slip"]
        if label is None:
            continue
        name = f"{folder.parent.name}/{folder.name}"
        detector = TactileSlipDetector(params)
        rows = []
        events = []
        try:
            for frame in open_source(folder):
                events.append(detector.update(frame))
                if detector.last_features is not None:
                    rows.append(detector.last_features)
        except GripsightError as err:
            print(f"  {name}: left out: {err}", flush=True)
            continue
        features = np.array(rows, dtype=np.float64).reshape(-1, len(FEATURE_NAMES))
        clips.append((name, folder.parent.name, bool(label), features))
        verdict = judge_sequence(events, name=name)
        verdicts.append(verdict)
        print(f"  {verdict.reason or f'{name}: {len(rows)} frames judged'}", flush=True)
    return clips, verdicts


def fit(clips: list[Clip]) -> SlipModel:
    """The logistic model of clip labels from the soft maximum of frame logits."""
    everything = np.vstack([c[3] for c in clips])
    if not len(everything):  # no judged frame to fit on: a model that never fires
        zeros = (0.0,) * everything.shape[1]
        return SlipModel(mean=zeros, scale=(1.0,) * len(zeros), weights=zeros, intercept=-50.0)
    mean, scale = everything.mean(axis=0), everything.std(axis=0) + 1e-9
    standard = [(c[3] - mean) / scale for c in clips]
    labels = np.array([c[2] for c in clips], dtype=np.float64)
    n = everything.shape[1]

    def loss(theta: NDArray[np.float64]) -> float:
        w, b = theta[:n], theta[n]
        logits = np.array(
            [TEMPERATURE * logsumexp((z @ w + b) / TEMPERATURE) if len(z) else -50.0
             for z in standard]
        )  # fmt: skip
        nll = np.logaddexp(0.0, -logits) * labels + np.logaddexp(0.0, logits) * (1 - labels)
        return float(nll.mean() + L2 * np.dot(w, w) / len(clips))

    result = minimize(loss, np.zeros(n + 1), method="L-BFGS-B")
    w = result.x
    return SlipModel(
        mean=tuple(float(x) for x in mean),
        scale=tuple(float(x) for x in scale),
        weights=tuple(float(x) for x in w[:n]),
        intercept=float(w[n]),
    )


def clip_probability(features: NDArray[np.float64], model: SlipModel) -> float:
    """The largest frame probability of a clip (0 when no frame was judged)."""
    if not len(features):
        return 0.0
    z = (features - np.asarray(model.mean)) / np.asarray(model.scale)
    logit = float((z @ np.asarray(model.weights) + model.intercept).max())
    return 1.0 / (1.0 + math.exp(-max(-500.0, min(500.0, logit))))


def accuracy(clips: list[Clip], model: SlipModel, threshold: float) -> float:
    right = [(clip_probability(c[3], model) > threshold) == c[2] for c in clips]
    return 100.0 * sum(right) / len(right)


def recall(clips: list[Clip], model: SlipModel, threshold: float) -> float:
    """Per cent of the slip clips called slip (nan when there are none)."""
    slips = [c for c in clips if c[2]]
    if not slips:
        return math.nan
    return 100.0 * sum(clip_probability(c[3], model) > threshold for c in slips) / len(slips)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", nargs="?", type=Path, default=DATA)
    parser.add_argument("--cache", type=Path, help="keep the features in this .npz")
    parser.add_argument("--train", action="store_true", help="print the fitted SLIP_MODEL")
    parser.add_argument(
        "--features",
        help="fit and score on these features only (comma-separated FEATURE_NAMES)",
    )
    parser.add_argument(
        "--per-clip", action="store_true", help="list the shipped model's verdict per clip"
    )
    args = parser.parse_args()
    chosen = FEATURE_NAMES if args.features is None else tuple(args.features.split(","))
    unknown = [name for name in chosen if name not in FEATURE_NAMES]
    if unknown or not chosen:
        parser.error(f"--features: expected names among {', '.join(FEATURE_NAMES)}, got {unknown}")
    if args.train and chosen != FEATURE_NAMES:
        parser.error("--train fits the shipped model: it takes every feature, not --features")
    params = TactileParams()
    threshold = params.slip.threshold_px
    verdicts: list[SequenceVerdict] = []
    if args.cache is not None and args.cache.exists():
        stored = np.load(args.cache, allow_pickle=False)
        meta = json.loads(str(stored["meta"]))
        clips = [(m[0], m[1], bool(m[2]), stored[f"f{i}"]) for i, m in enumerate(meta)]
        print(f"features of {len(clips)} clips read from {args.cache} (no per-clip verdicts)")
    else:
        print(f"tracking the clips of {args.data} ...")
        clips, verdicts = collect(args.data, params)
        if args.cache is not None:
            arrays = {f"f{i}": c[3] for i, c in enumerate(clips)}
            meta = json.dumps([[c[0], c[1], c[2]] for c in clips])
            np.savez(args.cache, meta=np.array(meta), **arrays)  # type: ignore[arg-type]
    if not any(len(c[3]) for c in clips):
        print(f"{args.data}: no labelled clip has a judged frame: nothing to fit")
        return
    # the detector scores each frame on its features' trailing mean: so does the fit
    clips = [(c[0], c[1], c[2], _averaged(c[3], params.slip.smooth_frames)) for c in clips]
    objects = sorted({c[1] for c in clips})
    slips = sum(c[2] for c in clips)
    print(
        f"\n{len(clips)} clips ({slips} slip, {len(clips) - slips} no slip), "
        f"{len(objects)} objects"
    )

    shipped_accuracy = accuracy(clips, SLIP_MODEL, threshold)
    shipped_recall = recall(clips, SLIP_MODEL, threshold)
    columns = [FEATURE_NAMES.index(name) for name in chosen]
    clips = [(c[0], c[1], c[2], c[3][:, columns]) for c in clips]
    print(f"fitted on: {', '.join(chosen)}")
    full = fit(clips)
    if len(objects) < 2:
        print(f"{args.data}: one object only: leave-one-object-out needs two or more")
        objects = []
    right_held_out = 0
    slips_found = 0
    per_object = []
    for name in objects:
        model = fit([c for c in clips if c[1] != name])
        test = [c for c in clips if c[1] == name]
        acc = accuracy(test, model, threshold)
        right_held_out += round(acc * len(test) / 100.0)
        found = sum(clip_probability(c[3], model) > threshold for c in test if c[2])
        slips_found += found
        per_object.append((name, len(test), sum(c[2] for c in test), found, acc))
    looo = 100.0 * right_held_out / len(clips) if objects else math.nan
    looo_recall = 100.0 * slips_found / slips if slips and objects else math.nan

    print(f"\n| model | accuracy at threshold {threshold} | recall |")
    print("|---|---|---|")
    print(
        f"| shipped SLIP_MODEL, all clips | {shipped_accuracy:.1f} % | {shipped_recall:.1f} % |"
    )
    print(
        f"| fitted on all clips, in-sample | {accuracy(clips, full, threshold):.1f} % "
        f"| {recall(clips, full, threshold):.1f} % |"
    )
    print(f"| leave-one-object-out | {looo:.1f} % | {looo_recall:.1f} % |")
    print("\n| held-out object | clips | slip clips | slips found | accuracy |")
    print("|---|---|---|---|---|")
    for name, count, slip_count, found, acc in per_object:
        print(f"| {name} | {count} | {slip_count} | {found} | {acc:.0f} % |")
    if args.per_clip and verdicts:
        labels = {c[0]: c[2] for c in clips}
        print("\n| clip | label | verdict | probability | at frame | judged |")
        print("|---|---|---|---|---|---|")
        for v in verdicts:
            probability = "-" if v.probability is None else f"{v.probability:.2f}"
            at = "-" if v.frame is None else str(v.frame)
            print(
                f"| {v.name} | {'slip' if labels[v.name] else 'no slip'} "
                f"| {'slip' if v.slip else 'no slip'} | {probability} | {at} "
                f"| {v.judged_frames} |"
            )
    if args.train:
        print("\nSLIP_MODEL = SlipModel(")
        print(f"    mean={_tuple(full.mean)},")
        print(f"    scale={_tuple(full.scale)},")
        print(f"    weights={_tuple(full.weights)},")
        print(f"    intercept={full.intercept:.6g},")
        print(")")
    print("\nweights (standardised): " + ", ".join(
        f"{n} {w:+.2f}" for n, w in zip(chosen, full.weights, strict=True)
    ))  # fmt: skip


def _averaged(features: NDArray[np.float64], frames: int) -> NDArray[np.float64]:
    return trailing_mean(features, frames) if len(features) else features


def _tuple(values: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{v:.6g}" for v in values) + ")"


if __name__ == "__main__":
    main()
