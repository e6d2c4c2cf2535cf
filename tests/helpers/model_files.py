"""Gesture model files made in a test: a fitted forest saved the way training saves one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from skl2onnx import to_onnx
from sklearn.ensemble import RandomForestClassifier

from services.perception.features import FEATURE_NAMES
from services.perception.model_file import ModelMeta, save


def meta(**over: object) -> ModelMeta:
    """The paper's W, O, T and our features, with any field changed."""
    base: dict[str, object] = dict(
        window=50,
        overlap=37,
        threshold=0.75,
        features=FEATURE_NAMES,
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
    onx = to_onnx(
        forest,
        X[:1].astype(np.float32),
        options={id(forest): {"zipmap": False}},
        target_opset={"": 17, "ai.onnx.ml": 3},
    )
    save(path, onx, meta(**meta_over))
    return path
