"""The model file: safe to load, refused when it should be, and in agreement with scikit-learn."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import onnx
import pytest
from sklearn.ensemble import RandomForestClassifier

from services.perception.classify import Classifier
from services.perception.features import FEATURE_NAMES
from services.perception.model_file import GestureModel, ModelFileError, graph_hash, save
from tests.helpers.model_files import meta, save_forest


@pytest.fixture(scope="module")
def forest_and_data() -> tuple[RandomForestClassifier, np.ndarray]:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(600, 80))
    y = np.array(["hold", "pat", "rub", "squeeze"])[(X[:, 0] > 0) * 1 + (X[:, 1] > 0.5) * 2]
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


def test_classifier_speaks_the_four_gestures(model_path: Path) -> None:
    clf = Classifier(GestureModel(model_path, FEATURE_NAMES))
    windows = np.random.default_rng(1).normal(size=(3, 50, 2))
    for est in clf.classify(windows):
        assert est.label in ("hold", "rub", "pat", "squeeze")
        assert abs(sum(est.probabilities) - 1) < 1e-5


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


def test_a_tampered_model_is_refused(model_path: Path) -> None:
    model = onnx.load(str(model_path))
    node = model.graph.node[0]
    for attr in node.attribute:
        if attr.name == "nodes_values":
            attr.floats[0] += 1.0
    onnx.save(model, str(model_path))
    with pytest.raises(ModelFileError, match="modified"):
        GestureModel(model_path, FEATURE_NAMES)


def test_a_model_without_our_metadata_is_refused(tmp_path: Path, model_path: Path) -> None:
    model = onnx.load(str(model_path))
    del model.metadata_props[:]
    bare = tmp_path / "bare.onnx"
    onnx.save(model, str(bare))
    with pytest.raises(ModelFileError, match="no HuggieBot metadata"):
        GestureModel(bare, FEATURE_NAMES)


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


def test_the_hash_covers_the_graph_not_the_metadata(model_path: Path) -> None:
    model = onnx.load(str(model_path))
    before = graph_hash(model)
    onnx.helper.set_model_props(model, {"x": "y"})
    assert graph_hash(model) == before
