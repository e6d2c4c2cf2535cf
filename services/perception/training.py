"""The paper's training protocol and a user-independent one, side by side (no I/O but numpy).

Paper (§06): segments of every hug pooled, split at random 70 % train / 20 % validation /
10 % test; a random forest per point of the W × O × T grid scored on the validation part; the
chosen configuration scored on the test part. Overlapping windows of one hug then sit on both
sides of the split, so the test part holds near-copies of training rows and the figure is
optimistic. The user-independent protocol splits by person instead (70/20/10 of the users), the
situation of a robot meeting someone new.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.perception.dataset import (
    CLASSES,
    HugSpan,
    Segments,
    features_of,
    label_segments,
    segment,
)
from services.perception.recordings import Recording

PAPER_GRID_W = (50, 75, 100)
PAPER_GRID_O = (37, 25, 12)
PAPER_GRID_T = (0.75, 0.5, 0.25)
PAPER_CHOICE = (50, 37, 0.75)
PAPER_TEST_ACCURACY = 0.88
SPLIT = (0.7, 0.2, 0.1)


@dataclass(frozen=True)
class Config:
    window: int
    overlap: int
    threshold: float


@dataclass(frozen=True)
class Split:
    train: NDArray[np.intp]
    val: NDArray[np.intp]
    test: NDArray[np.intp]


@dataclass(frozen=True)
class Labelled:
    config: Config
    X: NDArray[np.float64]
    y: NDArray[np.str_]
    users: NDArray[np.str_]
    hugs: NDArray[np.int32]


def grid(
    windows: Iterable[int] = PAPER_GRID_W,
    overlaps: Iterable[int] = PAPER_GRID_O,
    thresholds: Iterable[float] = PAPER_GRID_T,
) -> list[Config]:
    return [Config(w, o, t) for w, o, t in itertools.product(windows, overlaps, thresholds)]


def random_split(n: int, rng: np.random.Generator) -> Split:
    """The paper's split: segments at random."""
    order = rng.permutation(n)
    a, b = int(SPLIT[0] * n), int((SPLIT[0] + SPLIT[1]) * n)
    return Split(order[:a], order[a:b], order[b:])


def user_split(users: NDArray[np.str_], rng: np.random.Generator) -> Split:
    """Whole people on each side: at least one user in validation and in test."""
    names = np.array(sorted(set(users.tolist())))
    order = names[rng.permutation(len(names))]
    n = len(order)
    n_test = max(1, round(SPLIT[2] * n))
    n_val = max(1, round(SPLIT[1] * n))
    test_u, val_u = set(order[:n_test]), set(order[n_test : n_test + n_val])
    idx = np.arange(len(users))
    in_test = np.isin(users, list(test_u))
    in_val = np.isin(users, list(val_u))
    return Split(idx[~in_test & ~in_val], idx[in_val], idx[in_test])


class FeatureCache:
    """Features depend on W and O only; T changes just the labels. Compute each (W, O) once."""

    def __init__(self, recs: list[Recording], spans: list[HugSpan | None]) -> None:
        self.recs = recs
        self.spans = spans
        self._seg: dict[tuple[int, int], tuple[Segments, NDArray[np.float64]]] = {}

    def labelled(self, config: Config) -> Labelled:
        key = (config.window, config.overlap)
        if key not in self._seg:
            seg = segment(self.recs, self.spans, config.window, config.overlap)
            self._seg[key] = (seg, features_of(seg))
        seg, X = self._seg[key]
        y = label_segments(seg, self.recs, config.threshold)
        users = np.array([self.recs[h].user_id for h in seg.hug])
        return Labelled(config, X, y, users, seg.hug)


def make_forest(trees: int, seed: int) -> object:
    from sklearn.ensemble import RandomForestClassifier

    return RandomForestClassifier(
        n_estimators=trees, min_samples_leaf=2, n_jobs=2, random_state=seed
    )


def accuracy(truth: NDArray[np.str_], pred: NDArray[np.str_]) -> float:
    return float((truth == pred).mean()) if len(truth) else float("nan")


def confusion(truth: NDArray[np.str_], pred: NDArray[np.str_]) -> list[list[int]]:
    """Rows: true class, columns: predicted, in CLASSES order."""
    index = {c: i for i, c in enumerate(CLASSES)}
    m = np.zeros((len(CLASSES), len(CLASSES)), dtype=int)
    for a, b in zip(truth, pred, strict=True):
        m[index[str(a)], index[str(b)]] += 1
    return m.tolist()


@dataclass(frozen=True)
class GridRow:
    config: Config
    segments: int
    val_accuracy: float


@dataclass(frozen=True)
class ProtocolResult:
    name: str
    rows: list[GridRow]
    chosen: Config
    test_accuracy: float
    test_confusion: list[list[int]]
    per_user: dict[str, float]  # test accuracy per user present in the test part
    test_segments: int


def run_protocol(
    name: str,
    cache: FeatureCache,
    configs: list[Config],
    choose: Callable[[list[GridRow]], Config],
    trees: int,
    seed: int,
    tick: Callable[[str], None] = lambda _msg: None,
) -> ProtocolResult:
    """Grid on validation, then the chosen configuration on test."""
    rows: list[GridRow] = []
    splits: dict[Config, Split] = {}
    for config in configs:
        data = cache.labelled(config)
        rng = np.random.default_rng(seed)
        split = random_split(len(data.y), rng) if name == "paper" else user_split(data.users, rng)
        splits[config] = split
        forest = make_forest(trees, seed)
        forest.fit(data.X[split.train], data.y[split.train])  # type: ignore[attr-defined]
        pred = forest.predict(data.X[split.val])  # type: ignore[attr-defined]
        rows.append(GridRow(config, len(data.y), accuracy(data.y[split.val], pred)))
        tick(f"{name} W={config.window} O={config.overlap} T={config.threshold}")
    chosen = choose(rows)
    data = cache.labelled(chosen)
    split = splits.get(chosen) or random_split(len(data.y), np.random.default_rng(seed))
    forest = make_forest(trees, seed)
    forest.fit(data.X[split.train], data.y[split.train])  # type: ignore[attr-defined]
    pred = forest.predict(data.X[split.test])  # type: ignore[attr-defined]
    truth = data.y[split.test]
    users = data.users[split.test]
    per_user = {
        str(u): accuracy(truth[users == u], pred[users == u]) for u in sorted(set(users.tolist()))
    }
    return ProtocolResult(
        name, rows, chosen, accuracy(truth, pred), confusion(truth, pred), per_user, len(truth)
    )


def choose_paper(rows: list[GridRow]) -> Config:
    """The paper's choice when it is in the grid (accuracy varied by only 1-3 % across it)."""
    want = Config(*PAPER_CHOICE)
    return want if any(r.config == want for r in rows) else choose_best(rows)


def choose_best(rows: list[GridRow]) -> Config:
    return max(rows, key=lambda r: r.val_accuracy).config
