"""Features → probabilities → one of hold, rub, pat, squeeze: shared by the service and evaluate."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from common.messages import GESTURES
from services.perception.features import FEATURE_NAMES, extract
from services.perception.model_file import GestureModel, ModelFileError


@dataclass(frozen=True)
class Estimate:
    label: str
    probabilities: tuple[float, ...]  # in GESTURES order


class Classifier:
    """Wraps a checked model; maps its classes onto the bus's four gestures."""

    def __init__(self, model: GestureModel) -> None:
        self.model = model
        unknown = [c for c in model.classes if c not in GESTURES]
        if unknown:
            raise ModelFileError(f"model classes {unknown} are not among {GESTURES}")
        self._columns = [model.classes.index(g) if g in model.classes else -1 for g in GESTURES]

    @property
    def window(self) -> int:
        return self.model.meta.window

    def classify(self, windows: NDArray[np.float64]) -> list[Estimate]:
        """Windows (n, W, 2) → one estimate each."""
        proba = self.model.predict_proba(extract(windows))
        out = []
        for row in proba:
            probs = tuple(
                min(1.0, max(0.0, float(row[c]))) if c >= 0 else 0.0 for c in self._columns
            )
            out.append(Estimate(GESTURES[int(np.argmax(probs))], probs))
        return out


def load_classifier(path: str) -> Classifier:
    return Classifier(GestureModel(Path(path), FEATURE_NAMES))
