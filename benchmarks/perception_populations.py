"""The paper's pipeline and ours on simulated people they never saw, population by population.

    uv run --all-extras python -m benchmarks.perception_populations [--users 12] [--choose]

Both pipelines (services/perception/pipeline.py) are trained on the same corpus: a lab's
elicitation study in which some sessions had construction noise and some people pressed
lightly (the "lab" population, seed 0). The paper's pipeline is also shown trained on the default
corpus, which is what ``huggiebot sim``'s model was before. Each population
(sim/touch/populations.py) is then generated with its own seed, so no tested person was in
training, and every hug goes through the live stream (the same code as the service) and the
forest. Per population and pipeline:

- strict: window by window against the simulator's per-sample truth over the span the
  pipeline labels (services/perception/scoring.py): balanced accuracy, macro-F1, squeeze recall;
- lenient: the paper's validation accuracy (the instructed gesture or hold over all
  detections, mean over users), with the "always hold" figure beside it (always 100 %);
- false alarms: the share of true-hold windows answered with a gesture (noisy populations);
- median delay from a gesture's true onset to its first correct detection, per gesture.

``--choose`` scores the candidate pipelines on validation people (other seeds, never the test
ones). Ours is, among the candidates whose false alarms in the noisy validation populations stay
at or under 5 % and whose strict balanced accuracy is within 2 points of the best such one on
every validation population, the fastest (median onset to detection): chosen that way, never
on the test populations.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from benchmarks._common import begin, bench_parser
from services.perception.classify import Classifier, load_classifier
from services.perception.dataset import CLASSES, GESTURE_OF, find_hug, fitted
from services.perception.evaluate import detect
from services.perception.model_build import fit_and_save
from services.perception.pipeline import PAPER, ROBUST, Pipeline, pipeline_of
from services.perception.recordings import Interval, Recording
from services.perception.scoring import Scores, TruthTimeline, onset_delays, scores
from services.perception.training import Config, FeatureCache
from sim.touch.corpus import HugRecord, generate_corpus
from sim.touch.labels import Label
from sim.touch.person import Variability
from sim.touch.populations import population

TRAIN = population("lab")
TRAIN_USERS = 24
POPULATIONS = ("default", "light", "noisy", "combined", "all")
TEST_SEED = 300
VALIDATION_SEED = 100
TREES = 60


@dataclass
class Hug:
    rec: Recording
    truth: TruthTimeline
    instructed: str
    user: str
    noisy: bool


def as_hug(h: HugRecord, noisy: bool) -> Hug:
    marks = tuple(Interval(a.start_s, a.end_s, a.label) for a in h.annotations if a.label != "hug")
    mic = h.mic.astype(np.float64)
    rec = Recording(h.hug_id, h.user_id, h.instructed.value, h.t, h.pressure_pa, mic, marks, ())
    labels = [Label(int(c)).text for c in h.label]
    return Hug(rec, TruthTimeline(h.t, labels), h.instructed.value, h.user_id, noisy)


def hugs_of(users: int, seed: int, variability: Variability) -> list[Hug]:
    corpus = generate_corpus(users, 16, seed=seed, variability=variability)
    rooms = {r.user_id: r.person.chamber.room.value for r in corpus.users}
    return [as_hug(h, rooms[h.user_id] == "construction") for h in corpus.hugs]


def train(pipeline: Pipeline, hugs: list[Hug], folder: Path) -> Classifier:
    """The model ``huggiebot train --pipeline`` would write for these hugs, loaded as the
    service loads it (the one-call ONNX graph)."""
    recs = [h.rec for h in hugs]
    pipe = fitted(pipeline, recs)
    cache = FeatureCache(recs, [find_hug(r) for r in recs], base=pipe)
    path = folder / f"{pipe.name}-{len(list(folder.iterdir()))}.onnx"
    fit_and_save(
        cache,
        Config(pipe.window, pipe.overlap, pipe.threshold),
        TREES,
        0,
        path,
        "benchmark",
        protocol="benchmark",
        notes="",
        pipeline=pipe.to_dict(),
        context=pipe.context,
    )
    return load_classifier(str(path))


@dataclass
class Result:
    strict: Scores
    lenient: float
    false_alarm: float
    delays: dict[str, float]
    missed: dict[str, int]


def run(clf: Classifier, hugs: list[Hug]) -> Result:
    pairs: list[tuple[str | None, str]] = []
    per_user: dict[str, list[float]] = {}
    quiet_holds = alarms = 0
    delays: dict[str, list[float]] = {}
    missed: dict[str, int] = {}
    span_s = pipeline_of(clf.model.meta).span_s
    for h in hugs:
        found = detect(h.rec, clf)
        if not found:
            continue
        instructed = GESTURE_OF.get(h.instructed, h.instructed)
        right = [d.label in (instructed, "hold") for d in found]
        per_user.setdefault(h.user, []).append(float(np.mean(right)))
        for d in found:
            truth = h.truth.window_class(d.t, span_s)
            pairs.append((truth, d.label))
            if h.noisy and truth == "hold":
                quiet_holds += 1
                alarms += d.label != "hold"
        got, lost = onset_delays(h.truth.onsets(), [(d.t, d.label) for d in found])
        for g, v in got.items():
            delays.setdefault(g, []).extend(v)
        for g, n in lost.items():
            missed[g] = missed.get(g, 0) + n
    return Result(
        scores(pairs),
        float(np.mean([np.mean(v) for v in per_user.values()])),
        alarms / quiet_holds if quiet_holds else float("nan"),
        {g: float(np.median(v)) for g, v in sorted(delays.items())},
        missed,
    )


def _cell(r: Result, noisy: bool) -> str:
    squeeze = r.strict.recall.get("squeeze", float("nan"))
    fa = f" · FA {r.false_alarm:.1%}" if noisy else ""
    delay = "/".join(f"{r.delays.get(g, float('nan')):.2f}" for g in ("rub", "pat", "squeeze"))
    return (
        f"{r.strict.balanced_accuracy:.1%} · F1 {r.strict.macro_f1:.2f} · sq {squeeze:.0%}"
        f"{fa} · len {r.lenient:.1%} · {delay} s"
    )


HEADER = (
    "| population | pipeline (trained on) | strict balanced accuracy | macro-F1 | squeeze recall "
    "| gestures in true holds, noisy rooms | lenient (paper's) | always hold: lenient / strict "
    "| median onset → detection, rub / pat / squeeze (s) |"
)


def _row(population_name: str, label: str, r: Result, noisy: bool) -> str:
    squeeze = r.strict.recall.get("squeeze", float("nan"))
    hold = r.strict.always_hold()
    delay = " / ".join(f"{r.delays.get(g, float('nan')):.2f}" for g in ("rub", "pat", "squeeze"))
    fa = f"{r.false_alarm:.1%}" if noisy else "–"
    return (
        f"| {population_name} | {label} | {r.strict.balanced_accuracy:.1%} | "
        f"{r.strict.macro_f1:.2f} | {squeeze:.0%} | {fa} | {r.lenient:.1%} | "
        f"100 % / {hold.balanced_accuracy:.0%} | {delay} |"
    )


def table(users: int, seed: int, rows: list[tuple[str, Pipeline, list[Hug]]], folder: Path) -> None:
    tests = {name: hugs_of(users, seed + i, population(name)) for i, name in enumerate(POPULATIONS)}
    models = []
    for label, pipeline, train_hugs in rows:
        models.append((label, train(pipeline, train_hugs, folder)))
    print(HEADER)
    print("|---|---|---|---|---|---|---|---|---|")
    for name, hugs in tests.items():
        noisy = any(h.noisy for h in hugs)
        for label, clf in models:
            print(_row(name, label, run(clf, hugs), noisy), flush=True)


CANDIDATES = (
    replace(ROBUST, window=27, overlap=22, doubtful_min_p=0.0),
    replace(ROBUST, doubtful_min_p=0.0),
    replace(ROBUST, doubtful_min_p=0.45),
    ROBUST,
    replace(ROBUST, doubtful_min_p=0.55),
    replace(ROBUST, threshold=0.4),
    replace(ROBUST, window=50, overlap=45),
)


def choose(users: int, train_hugs: list[Hug], folder: Path) -> None:
    val = {
        n: hugs_of(users, VALIDATION_SEED + i, population(n))
        for i, n in enumerate(("default", "noisy", "combined", "light"))
    }
    print("validation people (seeds from 100, never the test seeds):")
    for cand in CANDIDATES:
        clf = train(cand, train_hugs, folder)
        cells = [f"{n}: {_cell(run(clf, h), any(x.noisy for x in h))}" for n, h in val.items()]
        print(
            f"W={cand.window} T={cand.threshold} min_p={cand.doubtful_min_p}: " + " | ".join(cells)
        )


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--users", type=int, default=12, help="people per tested population")
    parser.add_argument("--choose", action="store_true", help="score the candidates on validation")
    args = begin(parser)
    if args.quick:
        args.users = 2
    started = time.monotonic()
    train_hugs = hugs_of(TRAIN_USERS, 0, TRAIN)
    folder = Path(tempfile.mkdtemp(prefix="huggiebot-populations-"))
    if args.choose:
        choose(args.users, train_hugs, folder)
        return
    default_hugs = hugs_of(TRAIN_USERS, 0, Variability())
    print(f"classes {CLASSES}; {TRAIN_USERS} training users; {args.users} users per population")
    table(
        args.users,
        TEST_SEED,
        [
            ("paper (default corpus)", PAPER, default_hugs),
            ("paper (lab corpus)", PAPER, train_hugs),
            ("ours (lab corpus)", ROBUST, train_hugs),
        ],
        folder,
    )
    print(f"total {time.monotonic() - started:.0f} s")


if __name__ == "__main__":
    main()
