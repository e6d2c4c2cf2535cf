"""The pipeline's accuracy check has teeth: an always-hold model fails it, naming the truth
passes it, and the paper's lenient figure would have passed the always-hold model. The
scores themselves (services/perception/scoring.py), the corpus's per-sample truth and
evaluate's warnings about data a model was trained on."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier

from common.config import Source
from services.perception.classify import Classifier, load_classifier
from services.perception.evaluate import (
    always_hold_lenient,
    detect,
    overlap_warnings,
    pooled,
    resolve_step,
    seed_note,
)
from services.perception.evaluate import score as paper_score
from services.perception.features import FEATURE_NAMES
from services.perception.recordings import read_recordings
from services.perception.scoring import (
    Scores,
    TruthTimeline,
    onset_delays,
    scores,
    scores_of,
    truth_class,
)
from sim.touch.corpus import write_corpus
from sim.touch.labels import Action, Label
from tests.helpers.gesture_truth import (
    MIN_WINDOWS,
    Timeline,
    as_recording,
    check_strict,
    score,
    scripted_hugs,
)
from tests.helpers.model_files import meta, save_forest

pytestmark = pytest.mark.unit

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


def test_always_hold_is_perfect_lenient_and_one_in_k_strict(always_hold: Classifier) -> None:
    actions = (Action.PAT, Action.RUB, Action.SQUEEZE)
    results = []
    for i, (trace, action) in enumerate(zip(scripted_hugs(actions, SEED), actions, strict=True)):
        rec = as_recording(trace, f"H{i}", action)
        dets = detect(rec, always_hold, 10)
        assert dets[0].span_s == pytest.approx(always_hold.window / 45.0)
        result = paper_score(rec, dets)
        assert result.accuracy == 1.0 and always_hold_lenient(rec, dets) == 1.0
        assert result.strict is not None and sum(result.missed.values()) >= 1
        results.append(result)
    total = pooled(results)
    assert total is not None
    k = len(total.scored)
    assert k >= 3 and "hold" in total.scored
    assert total.balanced_accuracy == pytest.approx(1 / k)
    assert total.macro_f1 < 0.25
    assert total == total.always_hold()  # it is its own baseline


def test_precision_recall_and_f1_of_a_hand_made_confusion() -> None:
    truth = ["hold"] * 20 + ["pat"] * 10 + ["rub"] * 10
    pred = ["hold"] * 16 + ["pat"] * 4 + ["pat"] * 6 + ["hold"] * 4 + ["rub"] * 10
    s = scores_of(truth, pred)
    assert s.confusion[0] == (16, 4, 0, 0) and s.confusion[1] == (4, 6, 0, 0)
    assert s.scored == ("hold", "pat", "rub")  # no squeeze window: not averaged over
    assert s.recall == pytest.approx({"hold": 0.8, "pat": 0.6, "rub": 1.0})
    assert s.precision == pytest.approx({"hold": 0.8, "pat": 0.6, "rub": 1.0})
    assert s.f1 == pytest.approx({"hold": 0.8, "pat": 0.6, "rub": 1.0})
    assert s.balanced_accuracy == pytest.approx(0.8)
    assert s.macro_f1 == pytest.approx(0.8)
    assert s.accuracy == pytest.approx(32 / 40)
    hold = s.always_hold()
    assert hold.accuracy == pytest.approx(0.5) and hold.balanced_accuracy == pytest.approx(1 / 3)
    assert hold.precision["pat"] == 0.0 and hold.macro_f1 == pytest.approx((2 / 3) / 3)
    assert (s + s).matrix.tolist() == (2 * s.matrix).tolist()


def test_precision_differs_from_recall_when_a_class_is_over_named() -> None:
    s = scores([("hold", "rub")] * 5 + [("hold", "hold")] * 15 + [("rub", "rub")] * 10)
    assert s.recall == pytest.approx({"hold": 0.75, "rub": 1.0})
    assert s.precision == pytest.approx({"hold": 1.0, "rub": 10 / 15})
    assert s.f1["rub"] == pytest.approx(2 * (10 / 15) / (10 / 15 + 1))


def test_the_window_class_is_taken_in_time() -> None:
    labels = ["none"] * 5 + ["hold"] * 5 + ["squeeze-rub"] * 8 + ["rub"] * 2
    t = np.arange(20) / 45 + 3.0
    truth = TruthTimeline(t, labels)
    span = 7.5 / 45  # eight samples
    assert truth.window_class(t[17], span) == "squeeze"  # samples 10-17
    assert truth.window_class(t[17] + 0.4 / 45, span) == "squeeze"  # 11-17 only: still
    assert truth.window_class(t[13], span) is None  # four holds, four squeezes: neither
    assert truth.window_class(t[11], span) == "hold"  # none is hold: six of eight
    assert truth.window_class(t[7], span) == "hold"
    assert truth.window_class(t[6], span) is None  # reaches before the truth begins
    assert truth.window_class(t[19], 1.5 / 45) == "rub"  # samples 18-19
    assert truth.window_class(t[19], 2.5 / 45) is None  # 17-19: two rubs of three
    assert truth_class("squeeze-pat") == "squeeze"
    with pytest.raises(ValueError, match="not a truth label"):
        truth_class("wave")


def test_onsets_are_runs_of_at_least_0_3_s_and_delays_the_first_naming() -> None:
    t = np.arange(100) / 45
    labels = ["hold"] * 10 + ["pat"] * 30 + ["hold"] * 10 + ["rub"] * 10 + ["squeeze"] * 40
    runs = TruthTimeline(t, labels).onsets()
    assert [(g, round(a * 45)) for g, a, _ in runs] == [("pat", 10), ("squeeze", 60)]
    dets = [(0.1, "pat"), (12 / 45, "hold"), (20 / 45, "pat"), (70 / 45, "squeeze")]
    delays, missed = onset_delays(runs, dets)
    assert set(delays) == {"pat", "squeeze"} and not missed
    assert delays["pat"] == pytest.approx([10 / 45]) and delays["squeeze"] == pytest.approx(
        [10 / 45]
    )
    late = onset_delays(runs, [(100 / 45 + 1.5, "squeeze")])
    assert late == ({}, {"pat": 1, "squeeze": 1})


def test_the_corpus_per_sample_truth_is_read(tmp_path: Path) -> None:
    root = write_corpus(tmp_path / "c", users=1, hugs=4, seed=5)
    corpus = read_recordings(root)
    assert corpus.seed == 5
    rec = corpus.recordings[0]
    assert rec.sample_truth is not None and len(rec.sample_truth) == len(rec.t)
    assert rec.sample_truth[0] == "none"
    labels = {x for r in corpus.recordings for x in r.sample_truth or ()}
    assert labels > {"none", "hold", "rub", "pat"}
    samples = root / "P01" / "H01.samples.csv"
    lines = samples.read_text().splitlines()
    samples.write_text("\n".join(",".join(x.split(",")[:3]) for x in lines) + "\n")
    bare = read_recordings(root).recordings[0]
    assert bare.sample_truth is None and len(bare.t) == len(rec.t)
    assert paper_score(bare, []).strict is None


def test_evaluate_warns_of_a_model_trained_on_the_corpus() -> None:
    m = meta(training_data_sha256="ab" * 32)
    assert overlap_warnings(m, "cd" * 32, ["P01"]) == []
    assert "this very corpus" in overlap_warnings(m, "ab" * 32, ["P01"])[0]
    m2 = SimpleNamespace(**{**dataclasses.asdict(m), "training_users": ("P01", "P02")})
    (warning,) = overlap_warnings(m2, "cd" * 32, ["P02", "P03"])  # type: ignore[arg-type]
    assert "1 of this corpus's people" in warning and "P02" in warning
    assert seed_note(None) is None and "same seed" in (seed_note(7) or "")


def test_the_step_is_the_configured_one_unless_given(always_hold: Classifier) -> None:
    assert resolve_step(None, always_hold, Source(env={})) == 10  # the paper pipeline's
    env = {"HUGGIEBOT_PERCEPTION_STEP": "7"}
    assert resolve_step(None, always_hold, Source(env=env)) == 7
    assert resolve_step("3", always_hold, Source(env=env)) == 3
    assert resolve_step("model", always_hold, Source(env={})) == 50 - 37
    with pytest.raises(ValueError, match="neither"):
        resolve_step("fast", always_hold, Source(env={}))
    assert isinstance(Scores(((0,) * 4,) * 4).accuracy, float)
