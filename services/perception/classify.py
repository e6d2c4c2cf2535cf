"""Windows → probabilities → one of hold, rub, pat, squeeze: shared by the service and evaluate.

One onnxruntime call per batch of windows computes the features and runs the forest
(feature_graph.py); ``features.extract`` in numpy stays the training path and the reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from common.messages import GESTURES
from services.perception.features import FEATURE_NAMES
from services.perception.model_file import GestureModel, ModelFileError
from services.perception.pipeline import DOUBTFUL, pipeline_of


@dataclass(frozen=True)
class Estimate:
    label: str
    probabilities: tuple[float, ...]  # in GESTURES order


class Classifier:
    """Wraps a checked model; maps the forest's own classes onto the bus's four gestures."""

    def __init__(self, model: GestureModel) -> None:
        self.model = model
        unknown = [c for c in model.classes if c not in GESTURES]
        if unknown:
            raise ModelFileError(f"model classes {unknown} are not among {GESTURES}")
        self._columns = [model.classes.index(g) if g in model.classes else -1 for g in GESTURES]
        self._min_p = pipeline_of(model.meta).doubtful_min_p
        self._doubtful = {GESTURES.index(g) for g in DOUBTFUL}
        self._hold = GESTURES.index("hold")

    @property
    def window(self) -> int:
        return self.model.meta.window

    @property
    def pipeline(self) -> dict[str, Any]:
        """The model's description of the live pipeline it was trained for (metadata)."""
        return self.model.meta.pipeline

    @property
    def context(self) -> tuple[str, ...]:
        """Names of the extra scalar features each window comes with, in order."""
        return self.model.meta.context

    def classify(
        self, windows: NDArray[np.floating], context: NDArray[np.floating] | None = None
    ) -> list[Estimate]:
        """Windows (n, W, 2) and, if the model has context features, context (n, K) → one
        estimate each, in one onnxruntime call."""
        proba = self.model.run(windows, context)
        # plain Python on a few floats: for the live single window, numpy's per-call
        # overhead would cost more than the onnxruntime call itself
        out = []
        for row in proba.tolist():
            row.append(0.0)  # column -1: a gesture the model does not know
            probs = tuple([min(1.0, max(0.0, row[c])) for c in self._columns])
            best = probs.index(max(probs))
            if best in self._doubtful and probs[best] < self._min_p:
                best = self._hold  # a doubtful rub or pat: noise is read as one (pipeline.py)
            out.append(Estimate(GESTURES[best], probs))
        return out


def load_classifier(path: str) -> Classifier:
    return Classifier(GestureModel(Path(path), FEATURE_NAMES))
