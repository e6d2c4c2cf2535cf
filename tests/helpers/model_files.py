"""Gesture model files made in a test: a fitted forest saved the way training saves one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from sklearn.ensemble import RandomForestClassifier

from services.perception.feature_graph import one_call_model
from services.perception.features import FEATURE_NAMES
from services.perception.model_build import forest_to_onnx
from services.perception.model_file import ModelMeta, save


def meta(**over: object) -> ModelMeta:
    """The paper's W, O, T and our features (plus any ``context`` names), any field changed."""
    context: tuple[str, ...] = tuple(over.get("context", ()))  # type: ignore[arg-type]
    base: dict[str, object] = dict(
        window=50,
        overlap=37,
        threshold=0.75,
        features=(*FEATURE_NAMES, *context),
        classes=("hold", "pat", "rub", "squeeze"),
        training_data_sha256="0" * 64,
        versions={},
        protocol="test",
        created="now",
    )
    base.update(over)
    return ModelMeta(**base)  # type: ignore[arg-type]


def save_forest(
    path: Path, forest: RandomForestClassifier, X: np.ndarray, **meta_over: object
) -> Path:
    """``forest`` (fitted on ``X``: the 80 features, then any context columns) joined to the
    feature graph for the metadata's W, saved with that metadata."""
    info = meta(**meta_over)
    onx = forest_to_onnx(forest, X.shape[1])
    save(path, one_call_model(onx, info.window, len(info.context)), info)
    return path
