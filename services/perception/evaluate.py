"""``huggiebot evaluate``: the live classifier, the same code, over recordings.

Accuracy is the paper's validation-study definition (§07): per hug, the detections of the
instructed gesture or of hold divided by all detections between hug start and end; per user,
the mean over their hugs. Detection delay: from the true onset of a gesture (where the corpus
knows it) to the first detection of that gesture.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from common.config import Source
from services.perception.classify import Classifier, load_classifier
from services.perception.dataset import GESTURE_OF
from services.perception.model_file import ModelFileError
from services.perception.recordings import Recording, RecordingError, read_recordings
from services.perception.stream import ChestStream, StreamSettings, Window

PAPER_MEAN = 0.859
PAPER_SD = 0.125


@dataclass(frozen=True)
class Detection:
    t: float
    label: str


@dataclass(frozen=True)
class HugResult:
    hug_id: str
    user_id: str
    instructed: str
    detections: int
    accuracy: float | None
    delays_s: dict[str, list[float]]


def detect(rec: Recording, clf: Classifier, step: int = 10) -> list[Detection]:
    """What the live service would publish for this recording, in order."""
    stream = ChestStream(StreamSettings(window=clf.window, step=step))
    windows: list[Window] = []
    for i in range(len(rec.t)):
        for out in stream.feed(i, float(rec.t[i]), float(rec.pressure_pa[i]), float(rec.mic[i])):
            if isinstance(out, Window):
                windows.append(out)
    if not windows:
        return []
    estimates = clf.classify(np.stack([w.samples for w in windows]))
    return [Detection(w.t, e.label) for w, e in zip(windows, estimates, strict=True)]


def score(rec: Recording, dets: list[Detection]) -> HugResult:
    instructed = GESTURE_OF.get(rec.instructed, rec.instructed)
    good = sum(d.label in (instructed, "hold") for d in dets)
    delays: dict[str, list[float]] = {}
    for seg in rec.truth:
        gesture = GESTURE_OF.get(seg.label)
        if gesture is None or gesture == "hold":
            continue
        hit = next((d.t for d in dets if d.label == gesture and seg.start_s <= d.t), None)
        if hit is not None and hit <= seg.end_s + 1.0:
            delays.setdefault(gesture, []).append(hit - seg.start_s)
    return HugResult(
        rec.hug_id, rec.user_id, instructed, len(dets), good / len(dets) if dets else None, delays
    )


def per_user(results: list[HugResult]) -> dict[str, float]:
    users: dict[str, list[float]] = {}
    for r in results:
        if r.accuracy is not None:
            users.setdefault(r.user_id, []).append(r.accuracy)
    return {u: float(np.mean(a)) for u, a in sorted(users.items())}


def plot_users(path: Path, accuracy: dict[str, float]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    users = list(accuracy)
    values = [accuracy[u] * 100 for u in users]
    fig, ax = plt.subplots(figsize=(max(4.0, 0.35 * len(users) + 1.5), 3.2), dpi=120)
    ax.bar(range(len(users)), values, color="#4a7ab5")
    mean = float(np.mean(values))
    ax.axhline(mean, color="#4a7ab5", ls="-", lw=1, label=f"mean {mean:.1f} %")
    ax.axhline(PAPER_MEAN * 100, color="k", ls="--", lw=0.8, label="paper mean 85.9 %")
    ax.set_xticks(range(len(users)), users, rotation=90, fontsize=7)
    ax.set_ylim(0, 100)
    ax.set_ylabel("accuracy (%)")
    ax.set_title("per-user accuracy (instructed gesture or hold / all detections)", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[1] if __doc__ else ""
    parser.add_argument("corpus", type=Path, help="corpus or recordings directory")
    parser.add_argument("--model", type=Path, default=Path("models/gesture.onnx"))
    parser.add_argument("--out", type=Path, default=Path("runs/evaluate"))


def evaluate(recs: list[Recording], clf: Classifier) -> list[HugResult]:
    return [score(rec, detect(rec, clf)) for rec in recs]


def run(args: argparse.Namespace, source: Source) -> int:
    try:
        clf = load_classifier(str(args.model))
        recs = list(read_recordings(args.corpus).recordings)
    except (ModelFileError, RecordingError) as exc:
        print(f"huggiebot evaluate: {exc}", file=sys.stderr)
        return 2
    results = evaluate(recs, clf)
    users = per_user(results)
    args.out.mkdir(parents=True, exist_ok=True)
    plot_users(args.out / "per_user.png", users)
    delays: dict[str, list[float]] = {}
    for r in results:
        for g, d in r.delays_s.items():
            delays.setdefault(g, []).extend(d)
    median_delay = {g: float(np.median(d)) for g, d in sorted(delays.items())}
    summary: dict[str, Any] = {
        "model": str(args.model),
        "corpus": str(args.corpus),
        "mean_user_accuracy": float(np.mean(list(users.values()))),
        "sd_user_accuracy": float(np.std(list(users.values()), ddof=1)) if len(users) > 1 else 0.0,
        "paper": {"mean": PAPER_MEAN, "sd": PAPER_SD},
        "per_user": users,
        "median_delay_s": median_delay,
        "hugs": [asdict(r) for r in results],
    }
    (args.out / "evaluate.json").write_text(json.dumps(summary, indent=1))
    print("| user | accuracy |\n|---|---|")
    for u, a in users.items():
        print(f"| {u} | {a:.1%} |")
    print(
        f"mean {summary['mean_user_accuracy']:.1%} (SD {summary['sd_user_accuracy']:.1%}) over "
        f"{len(users)} users; the paper: 85.9 % (SD 12.5 %) over 16"
    )
    for g, delay in median_delay.items():
        print(f"median delay from {g} onset to its first detection: {delay:.2f} s")
    print(f"figure and details: {args.out}")
    return 0
