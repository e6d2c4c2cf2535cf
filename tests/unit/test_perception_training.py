"""The user-independent protocol: grouped folds test every user once, and no test user is
seen by any forest of their fold, neither in the grid's choice nor in the final fit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from services.perception import training
from services.perception.dataset import find_hug
from services.perception.recordings import read_recordings
from services.perception.training import (
    Config,
    FeatureCache,
    Labelled,
    choose_best,
    fold_count,
    run_grouped_folds,
    t_interval,
    user_folds,
)
from sim.calibrate import CalibrationPoint, Knobs, nearest
from sim.touch.corpus import write_corpus

pytestmark = pytest.mark.unit


def test_every_user_is_in_exactly_one_test_fold() -> None:
    users = [f"P{i:02d}" for i in range(1, 8)] * 3
    folds = user_folds(users, 3, seed=1)
    flat = [u for f in folds for u in f]
    assert sorted(flat) == sorted(set(users)) and len(flat) == 7
    assert sorted(len(f) for f in folds) == [2, 2, 3]
    assert folds == user_folds(users, 3, seed=1) and folds != user_folds(users, 3, seed=2)
    with pytest.raises(ValueError):
        user_folds(users, 8, seed=1)
    assert fold_count(32) == 8 and fold_count(5) == 5 and fold_count(32, 4) == 4


def test_the_t_interval_over_folds() -> None:
    ci = t_interval([0.8, 0.9, 1.0])
    assert ci.mean == pytest.approx(0.9) and ci.sd == pytest.approx(0.1)
    half = 4.302653 * 0.1 / np.sqrt(3)  # t(0.975, 2)
    assert (ci.lo, ci.hi) == pytest.approx((0.9 - half, 0.9 + half), abs=1e-6)
    assert ci.n == 3


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> FeatureCache:
    root = write_corpus(tmp_path_factory.mktemp("folds") / "c", users=4, hugs=4, seed=11)
    recs = list(read_recordings(root).recordings)
    return FeatureCache(recs, [find_hug(r) for r in recs])


def test_no_test_user_trains_or_chooses_in_its_fold(
    cache: FeatureCache, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[tuple[set[str], set[str]]] = []
    real = training._fit_predict

    def spy(
        data: Labelled, train: NDArray[np.bool_], test: NDArray[np.bool_], trees: int, seed: int
    ) -> NDArray[np.str_]:
        calls.append((set(data.users[train].tolist()), set(data.users[test].tolist())))
        return real(data, train, test, trees, seed)

    monkeypatch.setattr(training, "_fit_predict", spy)
    configs = [Config(50, 37, 0.75), Config(50, 37, 0.5)]
    result = run_grouped_folds(cache, configs, choose_best, trees=5, seed=0, k=4)
    assert len(result.folds) == 4 and len(calls) == 4 * (len(configs) + 1)
    tested = [u for f in result.folds for u in f.test_users]
    assert sorted(tested) == ["P01", "P02", "P03", "P04"]
    for i, fold in enumerate(result.folds):
        fold_calls = calls[i * 3 : (i + 1) * 3]
        for train_users, _ in fold_calls:
            assert not train_users & set(fold.test_users)
        for train_users, val_users in fold_calls[:2]:  # the grid: validation on other users
            assert val_users and not val_users & set(fold.test_users)
            assert not train_users & val_users
        assert fold_calls[2][1] == set(fold.test_users)
        assert len(fold.val_rows) == 2 and fold.chosen in configs
    assert set(result.per_user) == set(tested)
    assert (
        result.test_scores.total
        == result.test_segments
        == sum(f.scores.total for f in result.folds)
    )
    acc = result.over_folds(lambda s: s.accuracy)
    assert acc is not None and acc.n == 4 and acc.lo <= acc.mean <= acc.hi
    hold = result.test_scores.always_hold()
    assert hold.balanced_accuracy == pytest.approx(1 / len(hold.scored))


def test_a_single_configuration_is_not_chosen_on_anything(cache: FeatureCache) -> None:
    result = run_grouped_folds(cache, [Config(50, 37, 0.75)], choose_best, trees=5, seed=0)
    assert len(result.folds) == 4 and all(not f.val_rows for f in result.folds)
    assert np.isnan(result.rows[0].val_accuracy)


def test_calibration_chooses_on_validation_never_on_test() -> None:
    k = Knobs(0.3, 0.1, 0.35)
    by_val = CalibrationPoint(k, 0.881, 0.85, 0.95, 0.80)
    by_test = CalibrationPoint(Knobs(0.3, 0.03, 0.15), 0.95, 0.90, 0.880, 0.86)
    assert nearest([by_val, by_test]) is by_val


def test_folds_report_writes(cache: FeatureCache, tmp_path: Path) -> None:
    from services.perception.dataset import CLASSES
    from services.perception.report import write_report

    configs = [Config(50, 37, 0.75)]
    paper = training.run_protocol("paper", cache, configs, choose_best, 5, 0)
    users = run_grouped_folds(cache, configs, choose_best, trees=5, seed=0)
    paths = write_report(
        tmp_path,
        [paper, users],
        configs[0],
        corpus="c",
        data_sha="0" * 64,
        model="m",
        seconds=1.0,
        classes=CLASSES,
    )
    text = paths["markdown"].read_text()
    assert "4 grouped folds" in text and "always hold" in text and "| P04 |" in text
