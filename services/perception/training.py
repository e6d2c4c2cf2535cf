"""The paper's training protocol and a user-independent one, side by side (no I/O but numpy).

Paper (§06): segments of every hug pooled, split at random 70 % train / 20 % validation /
10 % test; a random forest per point of the W × O × T grid scored on the validation part; the
chosen configuration scored on the test part. Overlapping windows of one hug then sit on both
sides of the split, so the test part holds near-copies of training rows and the figure is
optimistic. The user-independent protocol keeps people apart instead, the situation of a robot
meeting someone new: grouped k-fold over all users (each user in exactly one test fold), the
grid chosen inside each fold on a validation part made of other users, so no test user
influences any choice; its figures are the mean and SD over folds with a 95 % t-interval.
Every protocol is scored by accuracy and, per window and class, by balanced accuracy and
macro-F1, next to what "hold" for every window would score (``scoring.py``).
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
from services.perception.pipeline import PAPER, Pipeline
from services.perception.recordings import Recording
from services.perception.scoring import Scores, scores_of

PAPER_GRID_W = (50, 75, 100)
PAPER_GRID_O = (37, 25, 12)
PAPER_GRID_T = (0.75, 0.5, 0.25)
PAPER_CHOICE = (50, 37, 0.75)
PAPER_TEST_ACCURACY = 0.88
SPLIT = (0.7, 0.2, 0.1)
MAX_FOLDS = 8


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
    context: NDArray[np.float64]  # (n, K): the pipeline's context features, K may be 0

    @property
    def rows(self) -> NDArray[np.float64]:
        """What the forest sees: the window features, then the context."""
        return np.hstack([self.X, self.context]) if self.context.shape[1] else self.X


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

    def __init__(
        self, recs: list[Recording], spans: list[HugSpan | None], base: Pipeline = PAPER
    ) -> None:
        self.recs = recs
        self.spans = spans
        self.base = base
        self._seg: dict[tuple[int, int], tuple[Segments, NDArray[np.float64]]] = {}

    def labelled(self, config: Config) -> Labelled:
        key = (config.window, config.overlap)
        if key not in self._seg:
            seg = segment(self.recs, self.spans, config.window, config.overlap, self.base)
            self._seg[key] = (seg, features_of(seg))
        seg, X = self._seg[key]
        y = label_segments(seg, self.recs, config.threshold)
        users = np.array([self.recs[h].user_id for h in seg.hug])
        return Labelled(config, X, y, users, seg.hug, seg.context)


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
    val_accuracy: float  # nan: not measured (a single configuration needs no choice)


@dataclass(frozen=True)
class MeanCI:
    """Mean and SD over folds, with a 95 % t-interval of the mean."""

    mean: float
    sd: float
    lo: float
    hi: float
    n: int


@dataclass(frozen=True)
class FoldResult:
    test_users: tuple[str, ...]
    chosen: Config
    scores: Scores
    val_rows: tuple[GridRow, ...]


@dataclass(frozen=True)
class ProtocolResult:
    name: str
    rows: list[GridRow]
    chosen: Config
    test_accuracy: float
    test_confusion: list[list[int]]
    per_user: dict[str, float]  # test accuracy per user present in the test part
    test_segments: int
    test_scores: Scores
    folds: tuple[FoldResult, ...] = ()  # grouped folds: one per fold, every user tested once

    def over_folds(self, figure: Callable[[Scores], float]) -> MeanCI | None:
        """A figure's mean, SD and 95 % t-interval over the folds (None without folds)."""
        return t_interval([figure(f.scores) for f in self.folds]) if self.folds else None


def t_interval(values: list[float], level: float = 0.95) -> MeanCI:
    """Mean ± t(level, n − 1) · SD / √n: the folds taken as a sample of test groups."""
    from scipy.stats import t as student_t

    arr = np.asarray(values, dtype=np.float64)
    n = len(arr)
    mean = float(arr.mean())
    if n < 2:
        return MeanCI(mean, 0.0, float("nan"), float("nan"), n)
    sd = float(arr.std(ddof=1))
    half = float(student_t.ppf(0.5 + level / 2, n - 1)) * sd / np.sqrt(n)
    return MeanCI(mean, sd, mean - half, mean + half, n)


def _fit_predict(
    data: Labelled, train: NDArray[np.bool_], test: NDArray[np.bool_], trees: int, seed: int
) -> NDArray[np.str_]:
    forest = make_forest(trees, seed)
    forest.fit(data.rows[train], data.y[train])  # type: ignore[attr-defined]
    return np.asarray(forest.predict(data.rows[test]))  # type: ignore[attr-defined]


def _per_user(
    truth: NDArray[np.str_], pred: NDArray[np.str_], users: NDArray[np.str_]
) -> dict[str, float]:
    return {
        str(u): accuracy(truth[users == u], pred[users == u]) for u in sorted(set(users.tolist()))
    }


def run_protocol(
    name: str,
    cache: FeatureCache,
    configs: list[Config],
    choose: Callable[[list[GridRow]], Config],
    trees: int,
    seed: int,
    tick: Callable[[str], None] = lambda _msg: None,
) -> ProtocolResult:
    """Grid on validation, then the chosen configuration on test (one split: ``paper`` at
    random by segment, ``users`` by person)."""
    rows: list[GridRow] = []
    splits: dict[Config, Split] = {}
    for config in configs:
        data = cache.labelled(config)
        rng = np.random.default_rng(seed)
        split = random_split(len(data.y), rng) if name == "paper" else user_split(data.users, rng)
        splits[config] = split
        forest = make_forest(trees, seed)
        forest.fit(data.rows[split.train], data.y[split.train])  # type: ignore[attr-defined]
        pred = forest.predict(data.rows[split.val])  # type: ignore[attr-defined]
        rows.append(GridRow(config, len(data.y), accuracy(data.y[split.val], pred)))
        tick(f"{name} W={config.window} O={config.overlap} T={config.threshold}")
    chosen = choose(rows)
    data = cache.labelled(chosen)
    split = splits.get(chosen) or random_split(len(data.y), np.random.default_rng(seed))
    forest = make_forest(trees, seed)
    forest.fit(data.rows[split.train], data.y[split.train])  # type: ignore[attr-defined]
    pred = np.asarray(forest.predict(data.rows[split.test]))  # type: ignore[attr-defined]
    truth = data.y[split.test]
    result = scores_of(truth, pred)
    return ProtocolResult(
        name,
        rows,
        chosen,
        accuracy(truth, pred),
        confusion(truth, pred),
        _per_user(truth, pred, data.users[split.test]),
        len(truth),
        result,
    )


def user_folds(users: Iterable[str], k: int, seed: int) -> list[tuple[str, ...]]:
    """Grouped k-fold: the users shuffled and dealt into k test groups, each user in exactly
    one; sizes differ by at most one."""
    names = sorted(set(users))
    if not 2 <= k <= len(names):
        raise ValueError(f"{k} folds need 2 to {len(names)} users' worth of folds")
    order = [names[i] for i in np.random.default_rng(seed).permutation(len(names))]
    return [tuple(sorted(order[i::k])) for i in range(k)]


def fold_count(users: int, asked: int | None = None) -> int:
    """k = min(MAX_FOLDS, users) unless asked for."""
    return min(MAX_FOLDS, users) if asked is None else asked


def _validation_users(rest: list[str], rng: np.random.Generator) -> set[str]:
    """Of the users outside the test fold, the share the paper gives validation (20 of 90)."""
    n = max(1, round(SPLIT[1] / (SPLIT[0] + SPLIT[1]) * len(rest)))
    return set(rng.choice(rest, size=min(n, len(rest) - 1), replace=False).tolist())


def _choose_in_fold(
    cache: FeatureCache,
    configs: list[Config],
    choose: Callable[[list[GridRow]], Config],
    rest: list[str],
    trees: int,
    seed: int,
    tick: Callable[[str], None],
) -> tuple[Config, tuple[GridRow, ...]]:
    """The grid on a validation part of ``rest`` users only (no test user is looked at)."""
    if len(configs) == 1:
        return configs[0], ()
    val_users = _validation_users(rest, np.random.default_rng(seed))
    rows = []
    for config in configs:
        data = cache.labelled(config)
        val = np.isin(data.users, list(val_users))
        train = np.isin(data.users, rest) & ~val
        pred = _fit_predict(data, train, val, trees, seed)
        rows.append(GridRow(config, len(data.y), accuracy(data.y[val], pred)))
        tick(f"fold W={config.window} O={config.overlap} T={config.threshold}")
    return choose(rows), tuple(rows)


def run_grouped_folds(
    cache: FeatureCache,
    configs: list[Config],
    choose: Callable[[list[GridRow]], Config],
    trees: int,
    seed: int,
    k: int | None = None,
    tick: Callable[[str], None] = lambda _msg: None,
) -> ProtocolResult:
    """User-independent: every user tested once, by a forest that never saw them, with the
    configuration chosen on other users; pooled scores plus one Scores per fold.

    When the rule does not look at the data (the paper's choice, in the grid), only the first
    fold runs the grid on its validation users, for the report's by-user grid table; the
    others test the fixed choice (the grid in every fold would choose it eight times over)."""
    all_users = sorted({r.user_id for r in cache.recs})
    groups = user_folds(all_users, fold_count(len(all_users), k), seed)
    fixed = choose is choose_paper and Config(*PAPER_CHOICE) in configs
    folds: list[FoldResult] = []
    truth_all: list[NDArray[np.str_]] = []
    pred_all: list[NDArray[np.str_]] = []
    users_all: list[NDArray[np.str_]] = []
    for index, test_users in enumerate(groups):
        rest = [u for u in all_users if u not in test_users]
        val_rows: tuple[GridRow, ...] = ()
        if fixed and index > 0:
            chosen = Config(*PAPER_CHOICE)
        else:
            chosen, val_rows = _choose_in_fold(cache, configs, choose, rest, trees, seed, tick)
        data = cache.labelled(chosen)
        test = np.isin(data.users, list(test_users))
        pred = _fit_predict(data, ~test, test, trees, seed)
        folds.append(FoldResult(test_users, chosen, scores_of(data.y[test], pred), val_rows))
        truth_all.append(data.y[test])
        pred_all.append(pred)
        users_all.append(data.users[test])
        tick(f"fold of {', '.join(test_users)}")
    truth, pred, users = (np.concatenate(x) for x in (truth_all, pred_all, users_all))
    return ProtocolResult(
        "users",
        _mean_rows(cache, configs, folds),
        _most_chosen(folds),
        accuracy(truth, pred),
        confusion(truth, pred),
        _per_user(truth, pred, users),
        len(truth),
        scores_of(truth, pred),
        tuple(folds),
    )


def _mean_rows(
    cache: FeatureCache, configs: list[Config], folds: list[FoldResult]
) -> list[GridRow]:
    """Per configuration: the validation accuracy averaged over the folds."""
    rows = []
    for config in configs:
        vals = [r.val_accuracy for f in folds for r in f.val_rows if r.config == config]
        segments = len(cache.labelled(config).y)
        rows.append(GridRow(config, segments, float(np.mean(vals)) if vals else float("nan")))
    return rows


def _most_chosen(folds: list[FoldResult]) -> Config:
    picks = [f.chosen for f in folds]
    return max(picks, key=picks.count)


def choose_paper(rows: list[GridRow]) -> Config:
    """The paper's choice when it is in the grid (accuracy varied by only 1-3 % across it)."""
    want = Config(*PAPER_CHOICE)
    return want if any(r.config == want for r in rows) else choose_best(rows)


def choose_best(rows: list[GridRow]) -> Config:
    return max(rows, key=lambda r: r.val_accuracy).config
