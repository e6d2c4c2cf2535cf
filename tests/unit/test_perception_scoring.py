"""The pipeline's accuracy check has teeth: an always-hold model fails it, naming the truth
passes it, and the paper's lenient figure would have passed the always-hold model."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier

from services.perception.classify import Classifier, load_classifier
from services.perception.evaluate import detect
from services.perception.evaluate import score as paper_score
from services.perception.features import FEATURE_NAMES
from sim.touch.labels import Action, Label
from tests.helpers.gesture_truth import (
    MIN_WINDOWS,
    Timeline,
    as_recording,
    check_strict,
    score,
    scripted_hugs,
)
from tests.helpers.model_files import save_forest

ACTIONS = (Action.PAT, Action.SQUEEZE)
SEED = 2024  # the hugs of tests/integration/test_perception_pipeline.py


@pytest.fixture(scope="module")
def always_hold(tmp_path_factory: pytest.TempPathFactory) -> Classifier:
    """A real model file with the four classes whose forest answers "hold" for any window a
    chest could give: the other classes were only ever seen at features of 10^12."""
    X = np.random.default_rng(0).normal(size=(40, len(FEATURE_NAMES)))
    X[-3:] = 1e12
    y = ["hold"] * (len(X) - 3) + ["pat", "rub", "squeeze"]
    forest = RandomForestClassifier(3, bootstrap=False, random_state=0).fit(X, y)
    path = tmp_path_factory.mktemp("always-hold") / "hold.onnx"
    return load_classifier(str(save_forest(path, forest, X, protocol="always hold")))


def test_an_always_hold_model_fails_the_strict_check(always_hold: Classifier) -> None:
    pairs = []
    for i, (trace, action) in enumerate(zip(scripted_hugs(ACTIONS, SEED), ACTIONS, strict=True)):
        rec = as_recording(trace, f"H{i}", action)
        dets = detect(rec, always_hold)
        assert dets and {d.label for d in dets} == {"hold"}
        assert paper_score(rec, dets).accuracy == 1.0  # what the paper's figure makes of it
        truth = Timeline(trace.t, trace.label)
        pairs += [(truth.window_class(d.t, always_hold.window), d.label) for d in dets]
    result = score(pairs)
    assert result.recall["hold"] == 1.0 and result.recall["squeeze"] == 0.0
    with pytest.raises(AssertionError, match="recall below"):
        check_strict(result)


def test_naming_the_truth_passes_and_hold_for_everything_does_not() -> None:
    truths = ["hold"] * 30 + ["pat"] * 20 + ["squeeze"] * 20 + [None] * 5
    check_strict(score((t, t or "hold") for t in truths))
    with pytest.raises(AssertionError, match="recall below"):
        check_strict(score((t, "hold") for t in truths))
    with pytest.raises(AssertionError, match="no gesture"):
        check_strict(score([("hold", "hold")] * 30))  # nothing but holds proves nothing
    few = score([("hold", "hold")] * 30 + [("pat", "hold")] * (MIN_WINDOWS - 1))
    assert "pat" not in few.recall


def test_balanced_accuracy_is_the_mean_recall() -> None:
    pairs = [("hold", "hold")] * 10 + [("rub", "rub")] * 6 + [("rub", "hold")] * 4
    result = score(pairs)
    assert result.recall == {"hold": 1.0, "rub": 0.6}
    assert result.balanced == pytest.approx(0.8)
    with pytest.raises(AssertionError, match="balanced accuracy"):
        check_strict(result, min_balanced=0.9)


def test_a_window_counts_for_the_class_of_three_quarters_of_its_samples() -> None:
    labels = [Label.HOLD] * 10 + [Label.SQUEEZE_RUB] * 8 + [Label.RUB] * 2
    truth = Timeline(np.arange(20) / 45, labels)
    assert truth.window_class(17 / 45, 8) == "squeeze"  # samples 10-17
    assert truth.window_class(17.4 / 45, 8) == "squeeze"  # the nearest sample ends it
    assert truth.window_class(13 / 45, 8) is None  # four holds, four squeezes: neither
    assert truth.window_class(11 / 45, 8) == "hold"  # six of eight holds: 3/4
    assert truth.window_class(7 / 45, 8) == "hold"  # samples 0-7
    assert truth.window_class(6 / 45, 8) is None  # not yet eight samples
