"""``huggiebot evaluate``: the live classifier, the same code, over recordings.

Two accuracies, with what "hold" for every window would score beside each. Lenient: the
paper's validation-study definition (§07): per hug, the detections of the instructed gesture
or of hold divided by all detections between hug start and end; per user, the mean over their
hugs ("hold" for everything scores 100 % on it). Strict, where the corpus has per-sample
truth: each detection's window counts for the class covering three quarters of its truth
samples, and is right only when it names that class; per user and over everyone: accuracy,
balanced accuracy (mean recall), macro-F1, per-class recall and precision, the confusion.
Detection delay: from a gesture's true onset (a run of it lasting 0.3 s or more) to its
first detection.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from common.config import ConfigError, Source, load
from services.perception.classify import Classifier, load_classifier
from services.perception.dataset import CLASSES, GESTURE_OF, stream_windows
from services.perception.model_file import ModelFileError, ModelMeta
from services.perception.pipeline import pipeline_of
from services.perception.recordings import Recording, RecordingError, read_recordings
from services.perception.scoring import Scores, TruthTimeline, onset_delays, scores
from services.perception.settings import PerceptionSettings

PAPER_MEAN = 0.859
PAPER_SD = 0.125


@dataclass(frozen=True)
class Detection:
    t: float  # the time of the window's last sample
    label: str
    span_s: float  # the window's length in seconds

    @property
    def t_end(self) -> float:
        return self.t


@dataclass(frozen=True)
class HugResult:
    hug_id: str
    user_id: str
    instructed: str
    detections: int
    accuracy: float | None  # lenient, the paper's definition
    delays_s: dict[str, list[float]]
    strict: Scores | None = None  # None: the corpus has no per-sample truth
    missed: dict[str, int] = field(default_factory=dict)  # gesture runs never detected


def detect(rec: Recording, clf: Classifier, step: int | None = None) -> list[Detection]:
    """What the live service would publish for this recording, in order (``step``: every N
    samples, by default the model's pipeline's own)."""
    settings = pipeline_of(clf.model.meta).stream(step or None)
    windows = stream_windows(rec, settings)
    if not windows:
        return []
    span_s = clf.window / settings.rate_hz
    context = np.array([w.context for w in windows]) if clf.context else None
    estimates = clf.classify(np.stack([w.samples for w in windows]), context)
    return [Detection(w.t, e.label, span_s) for w, e in zip(windows, estimates, strict=True)]


def lenient_accuracy(rec: Recording, dets: list[Detection]) -> float | None:
    """The paper's: detections of the instructed gesture or of hold / all detections."""
    instructed = GESTURE_OF.get(rec.instructed, rec.instructed)
    good = sum(d.label in (instructed, "hold") for d in dets)
    return good / len(dets) if dets else None


def _script_delays(rec: Recording, dets: list[Detection]) -> dict[str, list[float]]:
    """Delays from the script's gesture segments (corpora without per-sample truth)."""
    delays: dict[str, list[float]] = {}
    for seg in rec.truth:
        gesture = GESTURE_OF.get(seg.label)
        if gesture is None or gesture == "hold":
            continue
        hit = next((d.t for d in dets if d.label == gesture and seg.start_s <= d.t), None)
        if hit is not None and hit <= seg.end_s + 1.0:
            delays.setdefault(gesture, []).append(hit - seg.start_s)
    return delays


def score(rec: Recording, dets: list[Detection]) -> HugResult:
    lenient = lenient_accuracy(rec, dets)
    instructed = GESTURE_OF.get(rec.instructed, rec.instructed)
    if rec.sample_truth is None:
        return HugResult(
            rec.hug_id, rec.user_id, instructed, len(dets), lenient, _script_delays(rec, dets)
        )
    truth = TruthTimeline(rec.t, rec.sample_truth)
    strict = scores((truth.window_class(d.t_end, d.span_s), d.label) for d in dets)
    delays, missed = onset_delays(truth.onsets(), [(d.t, d.label) for d in dets])
    return HugResult(
        rec.hug_id, rec.user_id, instructed, len(dets), lenient, delays, strict, missed
    )


def always_hold_lenient(rec: Recording, dets: list[Detection]) -> float | None:
    """The lenient figure of the same detections, every one "hold" (1.0: the point)."""
    return lenient_accuracy(rec, [replace(d, label="hold") for d in dets])


def per_user(results: list[HugResult]) -> dict[str, float]:
    users: dict[str, list[float]] = {}
    for r in results:
        if r.accuracy is not None:
            users.setdefault(r.user_id, []).append(r.accuracy)
    return {u: float(np.mean(a)) for u, a in sorted(users.items())}


def strict_per_user(results: list[HugResult]) -> dict[str, Scores]:
    """Each user's windows pooled over their hugs."""
    users: dict[str, Scores] = {}
    for r in results:
        if r.strict is not None:
            users[r.user_id] = users[r.user_id] + r.strict if r.user_id in users else r.strict
    return dict(sorted(users.items()))


def pooled(results: list[HugResult]) -> Scores | None:
    parts = [r.strict for r in results if r.strict is not None]
    if not parts:
        return None
    total = parts[0]
    for s in parts[1:]:
        total = total + s
    return total


def overlap_warnings(meta: ModelMeta, corpus_sha: str, corpus_people: list[str]) -> list[str]:
    """Why these figures may not be of unseen data: the model's training data is this
    corpus, or shares people with it."""
    out = []
    if meta.training_data_sha256 == corpus_sha:
        out.append(
            "the model was trained on this very corpus (same data hash): these figures are "
            "training accuracy, not accuracy on new hugs"
        )
    shared = sorted(set(meta.training_users) & set(corpus_people))
    if shared:
        names = ", ".join(shared[:8]) + (" …" if len(shared) > 8 else "")
        out.append(
            f"{len(shared)} of this corpus's people are among the model's training users "
            f"({names}): the figures are not user-independent"
        )
    return out


def seed_note(corpus_seed: int | None) -> str | None:
    """Simulated people are made from the seed: the same seed, the same people."""
    if corpus_seed is None:
        return None
    return (
        f"simulated corpus (seed {corpus_seed}): simulated corpora made with the same seed "
        "hold the same people (and every simulated corpus names them P01, P02, …), so a "
        "model trained on a corpus of this seed has met them"
    )


def _mean_sd(values: list[float]) -> tuple[float, float]:
    if not values:
        return float("nan"), float("nan")
    return float(np.mean(values)), float(np.std(values, ddof=1)) if len(values) > 1 else 0.0


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def plot_users(path: Path, lenient: dict[str, float], strict: dict[str, float]) -> None:
    """Per user: the lenient figure and, where there is truth, the strict balanced accuracy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    users = list(lenient)
    x = np.arange(len(users))
    fig, ax = plt.subplots(figsize=(max(4.0, 0.45 * len(users) + 1.5), 3.4), dpi=120)
    width = 0.4 if strict else 0.8
    ax.bar(x, [lenient[u] * 100 for u in users], width, color="#9bb7d9", label="lenient")
    if strict:
        values = [strict.get(u, float("nan")) * 100 for u in users]
        ax.bar(x + width, values, width, color="#2f5c94", label="strict balanced accuracy")
        ax.axhline(100 / len(CLASSES), color="#b53f3f", ls=":", lw=1, label="always hold, strict")
    ax.axhline(PAPER_MEAN * 100, color="k", ls="--", lw=0.8, label="paper mean 85.9 % (lenient)")
    ax.set_xticks(x + (width / 2 if strict else 0), users, rotation=90, fontsize=7)
    ax.set_ylim(0, 100)
    ax.set_ylabel("%")
    ax.set_title("per user: lenient (always hold = 100 %) and strict", fontsize=9)
    ax.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[1] if __doc__ else ""
    parser.add_argument("corpus", type=Path, help="corpus or recordings directory")
    parser.add_argument("--model", type=Path, default=Path("models/gesture.onnx"))
    parser.add_argument("--out", type=Path, default=Path("runs/evaluate"))
    parser.add_argument(
        "--step",
        help="classify every N samples, or 'model' for the model's W − O "
        "(default: what the live service uses, the [perception] step setting)",
    )


def evaluate(recs: list[Recording], clf: Classifier, step: int | None = None) -> list[HugResult]:
    return [score(rec, detect(rec, clf, step)) for rec in recs]


def resolve_step(text: str | None, clf: Classifier, source: Source) -> int:
    """--step N, --step model (W − O of the model), or what the live service would use: the
    configured [perception] step, whose default (0) is the model's pipeline's own."""
    if text is None:
        configured = load(PerceptionSettings, "perception", source).step
        return configured or pipeline_of(clf.model.meta).step
    if text == "model":
        return clf.model.meta.step
    try:
        step = int(text)
    except ValueError:
        raise ValueError(f"--step {text!r} is neither a number of samples nor 'model'") from None
    if step < 1:
        raise ValueError(f"--step {step}: must be at least 1")
    return step


def _strict_figures(results: list[HugResult]) -> dict[str, Any] | None:
    total = pooled(results)
    if total is None:
        return None
    users = strict_per_user(results)
    acc = [s.accuracy for s in users.values()]
    bal = [s.balanced_accuracy for s in users.values()]
    hold = total.always_hold()
    return {
        "overall": total.summary(),
        "always_hold": hold.summary(),
        "per_user": {
            u: {
                "windows": s.total,
                "accuracy": s.accuracy,
                "balanced_accuracy": s.balanced_accuracy,
                "macro_f1": s.macro_f1,
                "always_hold_accuracy": s.always_hold().accuracy,
                "always_hold_balanced_accuracy": s.always_hold().balanced_accuracy,
            }
            for u, s in users.items()
        },
        "user_accuracy_mean_sd": _mean_sd(acc),
        "user_balanced_accuracy_mean_sd": _mean_sd(bal),
    }


def _delay_figures(results: list[HugResult]) -> dict[str, Any]:
    delays: dict[str, list[float]] = {}
    missed: dict[str, int] = {}
    for r in results:
        for g, d in r.delays_s.items():
            delays.setdefault(g, []).extend(d)
        for g, n in r.missed.items():
            missed[g] = missed.get(g, 0) + n
    return {
        "median": {g: float(np.median(d)) for g, d in sorted(delays.items())},
        "p90": {g: _percentile(d, 90) for g, d in sorted(delays.items())},
        "detected": {g: len(d) for g, d in sorted(delays.items())},
        "missed": dict(sorted(missed.items())),
    }


def _hug_row(r: HugResult, hold_lenient: float | None) -> dict[str, Any]:
    return {
        "hug_id": r.hug_id,
        "user_id": r.user_id,
        "instructed": r.instructed,
        "detections": r.detections,
        "accuracy": r.accuracy,
        "always_hold_accuracy": hold_lenient,
        "strict": r.strict.summary() if r.strict is not None else None,
        "delays_s": r.delays_s,
        "missed": r.missed,
    }


def run(args: argparse.Namespace, source: Source) -> int:
    try:
        clf = load_classifier(str(args.model))
        corpus = read_recordings(args.corpus)
        step = resolve_step(args.step, clf, source)
    except (ModelFileError, RecordingError, ConfigError, ValueError) as exc:
        print(f"huggiebot evaluate: {exc}", file=sys.stderr)
        return 2
    recs = list(corpus.recordings)
    warnings = overlap_warnings(clf.model.meta, corpus.sha256, corpus.people)
    for w in warnings:
        print(f"huggiebot evaluate: WARNING: {w}", file=sys.stderr)
    note = seed_note(corpus.seed)
    if note:
        print(f"huggiebot evaluate: note: {note}", file=sys.stderr)
    dets = [detect(rec, clf, step) for rec in recs]
    results = [score(rec, d) for rec, d in zip(recs, dets, strict=True)]
    hold_lenient = [always_hold_lenient(rec, d) for rec, d in zip(recs, dets, strict=True)]
    users = per_user(results)
    hold_users = per_user(
        [replace(r, accuracy=a) for r, a in zip(results, hold_lenient, strict=True)]
    )
    strict = _strict_figures(results)
    delays = _delay_figures(results)
    mean, sd = _mean_sd(list(users.values()))
    summary: dict[str, Any] = {
        "model": str(args.model),
        "corpus": str(args.corpus),
        "corpus_sha256": corpus.sha256,
        "step": step,
        "warnings": warnings,
        "notes": [note] if note else [],
        "mean_user_accuracy": mean,
        "sd_user_accuracy": sd,
        "always_hold_mean_user_accuracy": _mean_sd(list(hold_users.values()))[0],
        "paper": {"mean": PAPER_MEAN, "sd": PAPER_SD},
        "per_user": users,
        "strict": strict,
        "median_delay_s": delays["median"],
        "p90_delay_s": delays["p90"],
        "delays": delays,
        "hugs": [_hug_row(r, h) for r, h in zip(results, hold_lenient, strict=True)],
    }
    _write(args.out, summary, strict)
    _print(summary, strict, users)
    print(f"figures and details: {args.out}")
    return 0


def _write(out: Path, summary: dict[str, Any], strict: dict[str, Any] | None) -> None:
    from services.perception.report import plot_confusion

    out.mkdir(parents=True, exist_ok=True)
    balanced = {u: s["balanced_accuracy"] for u, s in (strict or {}).get("per_user", {}).items()}
    plot_users(out / "per_user.png", summary["per_user"], balanced)
    if strict is not None:
        overall = strict["overall"]
        plot_confusion(
            out / "confusion.png",
            overall["confusion"],
            CLASSES,
            f"live windows vs truth: balanced accuracy {overall['balanced_accuracy']:.1%}",
        )
    (out / "evaluate.json").write_text(json.dumps(summary, indent=1))


def _print(summary: dict[str, Any], strict: dict[str, Any] | None, users: dict[str, float]) -> None:
    per = (strict or {}).get("per_user", {})
    print("| user | lenient | strict accuracy | strict balanced | always hold, strict |")
    print("|---|---|---|---|---|")
    for u, a in users.items():
        s = per.get(u)
        cells = (
            f"{s['accuracy']:.1%} | {s['balanced_accuracy']:.1%} | "
            f"{s['always_hold_accuracy']:.1%} / {s['always_hold_balanced_accuracy']:.1%}"
            if s
            else "– | – | –"
        )
        print(f"| {u} | {a:.1%} | {cells} |")
    print(
        f"lenient (the paper's definition): mean {summary['mean_user_accuracy']:.1%} "
        f"(SD {summary['sd_user_accuracy']:.1%}) over {len(users)} users; always hold scores "
        f"{summary['always_hold_mean_user_accuracy']:.1%} on it; the paper: 85.9 % (SD 12.5 %)"
    )
    if strict is None:
        print("strict: the corpus has no per-sample truth, so no strict scores")
    else:
        o, h = strict["overall"], strict["always_hold"]
        recall = ", ".join(f"{c} {r:.0%}" for c, r in o["recall"].items())
        precision = ", ".join(f"{c} {p:.0%}" for c, p in o["precision"].items())
        print(
            f"strict, {o['windows']} windows vs per-sample truth: accuracy {o['accuracy']:.1%}, "
            f"balanced accuracy {o['balanced_accuracy']:.1%}, macro-F1 {o['macro_f1']:.2f}; "
            f"always hold: accuracy {h['accuracy']:.1%}, balanced accuracy "
            f"{h['balanced_accuracy']:.1%}, macro-F1 {h['macro_f1']:.2f}"
        )
        print(f"strict recall: {recall}; precision: {precision}")
    d = summary["delays"]
    for g, median in d["median"].items():
        print(
            f"delay from {g} onset to its first detection: median {median:.2f} s, "
            f"p90 {d['p90'][g]:.2f} s ({d['detected'][g]} detected, "
            f"{d['missed'].get(g, 0)} missed)"
        )
    for w in summary["warnings"]:
        print(f"WARNING: {w}")
    for n in summary["notes"]:
        print(f"note: {n}")
