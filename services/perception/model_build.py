"""Building the model file: fit the forest on feature rows, convert it, join it to the feature
graph (one onnxruntime call per window) and save it with its metadata."""

from __future__ import annotations

import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from services.perception.feature_graph import ML_OPSET, OPSET, one_call_model
from services.perception.features import FEATURE_NAMES, FEATURE_VERSION, RATE_HZ
from services.perception.model_file import ModelMeta, save
from services.perception.training import Config, FeatureCache, make_forest


def versions() -> dict[str, str]:
    import onnx
    import onnxruntime
    import skl2onnx
    import sklearn

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scikit-learn": sklearn.__version__,
        "skl2onnx": skl2onnx.__version__,
        "onnx": onnx.__version__,
        "onnxruntime": onnxruntime.__version__,
    }


def forest_to_onnx(forest: Any, n_columns: int) -> Any:
    """skl2onnx's forest (probabilities as a plain tensor, no ZipMap) for ``n_columns`` inputs."""
    from skl2onnx import to_onnx

    return to_onnx(
        forest,
        np.zeros((1, n_columns), np.float32),
        options={id(forest): {"zipmap": False}},
        target_opset={"": OPSET, "ai.onnx.ml": ML_OPSET},
    )


def with_context(
    X: NDArray[np.float64], names: tuple[str, ...], values: NDArray[np.floating] | None
) -> NDArray[np.float64]:
    """The 80 window features followed by the context columns (n, K), checked."""
    if not names:
        if values is not None and np.size(values):
            raise ValueError("context values given without context names")
        return X
    if values is None or np.shape(values) != (len(X), len(names)):
        raise ValueError(
            f"context must be ({len(X)}, {len(names)}) for {names}, got "
            f"{None if values is None else np.shape(values)}"
        )
    return np.concatenate([X, np.asarray(values, dtype=np.float64)], axis=1)


def fit_and_save(
    cache: FeatureCache,
    config: Config,
    trees: int,
    seed: int,
    path: Path,
    data_sha: str,
    protocol: str,
    notes: str,
    *,
    training_users: tuple[str, ...] | None = None,
    pipeline: dict[str, Any] | None = None,
    context: tuple[str, ...] = (),
    context_values: NDArray[np.floating] | None = None,
) -> int:
    """Fit on every segment of ``config``, save the one-call model at ``path``; the row count.

    ``training_users`` None: the users whose segments trained it. ``context_values`` (rows,
    len(context)) are appended to the window features, in the order of ``context``.
    """
    data = cache.labelled(config)
    X = with_context(data.X, context, data.context if context_values is None else context_values)
    forest = make_forest(trees, seed)
    forest.fit(X, data.y)  # type: ignore[attr-defined]
    onx = one_call_model(forest_to_onnx(forest, X.shape[1]), config.window, len(context))
    users = tuple(sorted(set(data.users.tolist()))) if training_users is None else training_users
    meta = ModelMeta(
        window=config.window,
        overlap=config.overlap,
        threshold=config.threshold,
        features=(*FEATURE_NAMES, *context),
        classes=tuple(str(c) for c in forest.classes_),  # type: ignore[attr-defined]
        training_data_sha256=data_sha,
        versions=versions(),
        protocol=protocol,
        created=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        notes=notes,
        feature_version=FEATURE_VERSION,
        rate_hz=RATE_HZ,
        training_users=users,
        pipeline=dict(pipeline) if pipeline is not None else {"name": "paper"},
        context=context,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    save(path, onx, meta)
    return len(data.y)
