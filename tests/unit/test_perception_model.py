"""The model file: safe to load, refused when it should be, and in agreement with scikit-learn."""

from __future__ import annotations

import json
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import pytest
from sklearn.ensemble import RandomForestClassifier

from services.perception.classify import Classifier, load_classifier
from services.perception.features import FEATURE_NAMES, FEATURE_VERSION, extract
from services.perception.model_file import (
    HASH_KEY,
    META_KEY,
    GestureModel,
    ModelFileError,
    content_hash,
    save,
)
from tests.helpers.model_files import meta, save_forest

pytestmark = pytest.mark.unit

CLASSES = ("hold", "pat", "rub", "squeeze")


@pytest.fixture(scope="module")
def forest_and_data() -> tuple[RandomForestClassifier, np.ndarray]:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(600, 80))
    y = np.array(CLASSES)[(X[:, 0] > 0) * 1 + (X[:, 1] > 0.5) * 2]
    return RandomForestClassifier(20, random_state=0).fit(X, y), X


@pytest.fixture
def model_path(tmp_path: Path, forest_and_data: tuple[RandomForestClassifier, np.ndarray]) -> Path:
    forest, X = forest_and_data
    return save_forest(tmp_path / "gesture.onnx", forest, X)


def test_onnx_inference_agrees_with_scikit_learn(
    model_path: Path, forest_and_data: tuple[RandomForestClassifier, np.ndarray]
) -> None:
    forest, X = forest_and_data
    model = GestureModel(model_path, FEATURE_NAMES)
    ours = model.predict_proba(X)
    theirs = forest.predict_proba(X.astype(np.float32))
    assert np.abs(ours - theirs).max() < 1e-5
    assert model.classes == tuple(forest.classes_)


def test_one_call_equals_features_then_forest(
    model_path: Path, forest_and_data: tuple[RandomForestClassifier, np.ndarray]
) -> None:
    forest, _ = forest_and_data
    windows = np.random.default_rng(3).normal(size=(40, 50, 2)) * [1.0, 0.02]
    model = GestureModel(model_path)
    numpy_features = extract(windows.astype(np.float32))
    theirs = forest.predict_proba(numpy_features.astype(np.float32))
    assert np.abs(model.run(windows) - theirs).max() < 1e-5
    assert np.allclose(model.features(windows), numpy_features, rtol=1e-6, atol=1e-6)


def test_classifier_speaks_the_four_gestures(model_path: Path) -> None:
    clf = Classifier(GestureModel(model_path, FEATURE_NAMES))
    windows = np.random.default_rng(1).normal(size=(3, 50, 2))
    estimates = clf.classify(windows)
    assert len(estimates) == 3
    for est in estimates:
        assert est.label in ("hold", "rub", "pat", "squeeze")
        assert abs(sum(est.probabilities) - 1) < 1e-5
    assert clf.window == 50 and clf.pipeline == {"name": "paper"} and clf.context == ()


def test_classes_come_from_the_graph_and_map_onto_gestures(tmp_path: Path) -> None:
    """A forest that never saw "rub": its column is 0, the others land on their gestures."""
    rng = np.random.default_rng(2)
    X = rng.normal(size=(300, 80))
    y = np.array(["hold", "pat", "squeeze"])[(X[:, 0] > 0) * 1 + (X[:, 0] > 1) * 1]
    forest = RandomForestClassifier(10, random_state=0).fit(X, y)
    path = save_forest(tmp_path / "three.onnx", forest, X, classes=("hold", "pat", "squeeze"))
    clf = load_classifier(str(path))
    assert clf.model.classes == ("hold", "pat", "squeeze")
    windows = rng.normal(size=(20, 50, 2))
    proba = clf.model.run(windows)
    for est, row in zip(clf.classify(windows), proba, strict=True):
        hold, rub, pat, squeeze = est.probabilities  # GESTURES order
        assert rub == 0.0
        assert (hold, pat, squeeze) == pytest.approx(tuple(row), abs=1e-6)


def test_context_features_follow_the_window_features(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    X = rng.normal(size=(400, 82))
    y = np.array(CLASSES)[(X[:, 80] > 0) * 1 + (X[:, 81] > 0) * 2]  # only context decides
    forest = RandomForestClassifier(10, random_state=0).fit(X, y)
    path = save_forest(tmp_path / "ctx.onnx", forest, X, context=("contact_pa", "floor"))
    clf = load_classifier(str(path))
    assert clf.context == ("contact_pa", "floor")
    windows, ctx = rng.normal(size=(30, 50, 2)), rng.normal(size=(30, 2))
    rows = np.concatenate([extract(windows.astype(np.float32)), ctx], axis=1)
    want = forest.predict_proba(rows.astype(np.float32))
    assert np.abs(clf.model.run(windows, ctx) - want).max() < 1e-5
    assert np.abs(clf.model.run(windows, -ctx) - want).max() > 0.1  # the context counts
    with pytest.raises(ValueError, match="context"):
        clf.classify(windows)


def test_a_pickle_is_refused_and_never_unpickled(tmp_path: Path) -> None:
    path = tmp_path / "model.pkl"
    path.write_bytes(pickle.dumps({"forest": [1, 2, 3]}))
    with pytest.raises(ModelFileError, match="pickle"):
        GestureModel(path, FEATURE_NAMES)


def test_garbage_and_missing_files_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "garbage.onnx"
    path.write_bytes(b"\x00\xff not a model at all" * 10)
    with pytest.raises(ModelFileError):
        GestureModel(path, FEATURE_NAMES)
    with pytest.raises(ModelFileError, match="cannot read"):
        GestureModel(tmp_path / "absent.onnx", FEATURE_NAMES)


def test_a_foreign_operator_is_refused(model_path: Path) -> None:
    model = onnx.load(str(model_path))
    model.graph.node.append(onnx.helper.make_node("Loop", ["a"], ["b"]))
    onnx.save(model, str(model_path))
    with pytest.raises(ModelFileError, match="Loop"):
        GestureModel(model_path, FEATURE_NAMES)


def test_other_features_are_refused(tmp_path: Path, model_path: Path) -> None:
    model = onnx.load(str(model_path))
    other = tmp_path / "other.onnx"
    renamed = tuple(f"old_{name}" for name in FEATURE_NAMES)
    save(other, model, meta(features=renamed))
    with pytest.raises(ModelFileError, match="different feature list"):
        GestureModel(other, FEATURE_NAMES)


def test_the_hash_covers_the_graph_and_the_metadata(model_path: Path) -> None:
    model = onnx.load(str(model_path))
    text = {p.key: p.value for p in model.metadata_props}[META_KEY]
    before = content_hash(model, text)
    assert content_hash(model, text.replace('"pat","rub"', '"rub","pat"')) != before
    model.graph.node[-1].attribute[0].name += "x"
    assert content_hash(model, text) != before


# ---- tampering: each edit alone, then (rehash=True) with the hash recomputed to match -----


def _props(model: Any) -> dict[str, str]:
    return {p.key: p.value for p in model.metadata_props}


def _set_props(model: Any, props: dict[str, str]) -> None:
    del model.metadata_props[:]
    onnx.helper.set_model_props(model, props)


def _edit_meta(change: Callable[[dict[str, Any]], None]) -> Callable[[Any], None]:
    def edit(model: Any) -> None:
        props = _props(model)
        doc = json.loads(props[META_KEY])
        change(doc)
        props[META_KEY] = json.dumps(doc, sort_keys=True, separators=(",", ":"))
        _set_props(model, props)

    return edit


def _forest(model: Any) -> Any:
    return next(n for n in model.graph.node if n.op_type == "TreeEnsembleClassifier")


def _swap_graph_classes(model: Any) -> None:
    labels = next(a for a in _forest(model).attribute if a.name == "classlabels_strings")
    labels.strings[1], labels.strings[2] = labels.strings[2], labels.strings[1]


def _edit_threshold(model: Any) -> None:
    values = next(a for a in _forest(model).attribute if a.name == "nodes_values")
    values.floats[0] += 1.0


def _edit_hash(model: Any) -> None:
    props = _props(model)
    props[HASH_KEY] = ("0" if props[HASH_KEY][0] != "0" else "1") + props[HASH_KEY][1:]
    _set_props(model, props)


def _drop_hash(model: Any) -> None:
    _set_props(model, {META_KEY: _props(model)[META_KEY]})


def _extra_prop(model: Any) -> None:
    _set_props(model, {**_props(model), "note": "hello"})


def _swap_meta_classes(doc: dict[str, Any]) -> None:
    doc["classes"] = ["hold", "rub", "pat", "squeeze"]


def _rehash(model: Any) -> None:
    props = _props(model)
    props[HASH_KEY] = content_hash(model, props[META_KEY])
    _set_props(model, props)


TAMPERING: list[tuple[str, Callable[[Any], None], bool, str]] = [
    ("metadata notes edited", _edit_meta(lambda d: d.update(notes="x")), False, "modified"),
    ("graph threshold edited", _edit_threshold, False, "modified"),
    ("hash edited", _edit_hash, False, "modified"),
    ("hash removed", _drop_hash, False, "no HuggieBot metadata"),
    ("a prop added", _extra_prop, False, "nobody wrote"),
    ("classes swapped in metadata", _edit_meta(_swap_meta_classes), False, "modified"),
    ("classes swapped in metadata", _edit_meta(_swap_meta_classes), True, "differ from the"),
    ("classes swapped in the graph", _swap_graph_classes, False, "modified"),
    ("classes swapped in the graph", _swap_graph_classes, True, r"\['hold', 'rub', 'pat'"),
    ("W 50 → 75", _edit_meta(lambda d: d.update(window=75)), False, "modified"),
    ("W 50 → 75", _edit_meta(lambda d: d.update(window=75)), True, "W=75"),
    ("feature version", _edit_meta(lambda d: d.update(feature_version="1")), True, "retrain"),
    ("rate", _edit_meta(lambda d: d.update(rate_hz=50.0)), True, "retrain"),
    ("format version 1", _edit_meta(lambda d: d.update(format_version=1)), True, "retrain"),
    ("an unknown field", _edit_meta(lambda d: d.update(owner="me")), True, "unknown fields"),
    ("a missing field", _edit_meta(lambda d: d.pop("context")), True, "missing fields"),
    ("context names", _edit_meta(lambda d: d.update(context=["floor"])), True, "feature list"),
]


@pytest.mark.parametrize(
    ("edit", "rehash", "message"),
    [pytest.param(e, r, m, id=f"{name}{' + rehash' if r else ''}") for name, e, r, m in TAMPERING],
)
def test_a_tampered_file_is_refused(
    model_path: Path, edit: Callable[[Any], None], rehash: bool, message: str
) -> None:
    GestureModel(model_path)  # the untouched file loads
    model = onnx.load(str(model_path))
    edit(model)
    if rehash:
        _rehash(model)
    onnx.save(model, str(model_path))
    with pytest.raises(ModelFileError, match=message):
        GestureModel(model_path)


def test_the_feature_version_is_stored(model_path: Path) -> None:
    doc = json.loads(_props(onnx.load(str(model_path)))[META_KEY])
    assert doc["feature_version"] == FEATURE_VERSION and doc["rate_hz"] == 45.0
    assert GestureModel(model_path).meta.feature_version == FEATURE_VERSION
