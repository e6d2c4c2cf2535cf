"""The ONNX feature graph computes ``features.extract``, and the one-call model labels windows
as numpy features followed by the forest do.

Tolerance (features): the graph's float32 output against ``extract`` of the same float32
windows, per cell |graph − numpy| ≤ 1e-6·|numpy| + 1e-6·(the largest |value| of that feature
over the windows): float32 rounding of the result (about 6e-8 relative), with the absolute
part for features that are differences of large terms (sums of derivatives are near 0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
from numpy.typing import NDArray
from sklearn.ensemble import RandomForestClassifier

from services.perception.dataset import find_hug, label_segments, segment
from services.perception.feature_graph import FEATURE_OPS, feature_model, one_call_model
from services.perception.features import FEATURE_NAMES, extract
from services.perception.model_build import forest_to_onnx
from services.perception.model_file import FOREST_OP, TRUSTED_OPS
from services.perception.recordings import Recording, read_recordings
from sim.touch.corpus import write_corpus

pytestmark = pytest.mark.unit

RTOL = ATOL_OF_SCALE = 1e-6
GRID = ((36, 31), (50, 37), (75, 25), (100, 12))


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> list[Recording]:
    corpus = write_corpus(tmp_path_factory.mktemp("corpus"), users=2, hugs=4, seed=1)
    return list(read_recordings(corpus).recordings)


def _windows(recs: list[Recording], window: int, overlap: int) -> NDArray[np.float64]:
    return segment(recs, [find_hug(r) for r in recs], window, overlap).windows


def _session(model: object) -> ort.InferenceSession:
    return ort.InferenceSession(
        model.SerializeToString(),  # type: ignore[attr-defined]
        providers=["CPUExecutionProvider"],
    )


def _graph_features(windows: NDArray[np.floating], window: int) -> NDArray[np.float32]:
    (out,) = _session(feature_model(window)).run(
        ["features"], {"windows": windows.astype(np.float32)}
    )
    return np.asarray(out)


def _assert_close(got: NDArray[np.floating], ref: NDArray[np.floating]) -> None:
    scale = np.abs(ref).max(axis=0)
    bad = np.abs(got - ref) > RTOL * np.abs(ref) + ATOL_OF_SCALE * scale
    names = sorted({FEATURE_NAMES[j] for j in np.nonzero(bad)[1]})
    assert not bad.any(), f"{bad.sum()} cells differ, in {names}"


@pytest.mark.parametrize(("window", "overlap"), GRID)
def test_graph_features_equal_extract_on_corpus_windows(
    recordings: list[Recording], window: int, overlap: int
) -> None:
    windows = _windows(recordings, window, overlap)
    assert len(windows) >= 50
    got = _graph_features(windows, window)
    assert got.shape == (len(windows), len(FEATURE_NAMES)) and got.dtype == np.float32
    _assert_close(got, extract(windows.astype(np.float32).astype(np.float64)))


def test_graph_features_of_flat_steps_and_ramps() -> None:
    """Windows where the guarded features (0 for a flat signal) are decided."""
    t = np.arange(50) / 45.0
    windows = np.stack(
        [
            np.zeros((50, 2)),
            np.full((50, 2), 3.0),
            np.stack([np.full(50, 1000.5), np.full(50, 2.0)], axis=1),
            np.stack([100.0 * t, np.ones(50)], axis=1),
            np.stack([50.0 * (t > 0.5), 4.0 * (t > 0.3)], axis=1),
        ]
    )
    got = _graph_features(windows, 50)
    assert np.isfinite(got).all()
    ref = extract(windows)
    assert np.abs(got - ref).max() <= 1e-6 * (np.abs(ref).max() + 1)
    flat = FEATURE_NAMES.index("mic_skew"), FEATURE_NAMES.index("pressure_mic_corr")
    assert (got[:3, flat] == 0).all()


def test_a_mistake_in_a_feature_would_be_seen(recordings: list[Recording]) -> None:
    """The comparison has teeth: swapping two features' columns fails it."""
    windows = _windows(recordings, 50, 37)
    got = _graph_features(windows, 50)
    i, j = FEATURE_NAMES.index("pressure_skew"), FEATURE_NAMES.index("pressure_kurtosis")
    got[:, [i, j]] = got[:, [j, i]]
    with pytest.raises(AssertionError, match="pressure_kurtosis"):
        _assert_close(got, extract(windows.astype(np.float32).astype(np.float64)))


def test_one_call_labels_equal_two_step_labels(recordings: list[Recording]) -> None:
    """Trained the way training trains (numpy features of float64 windows); the two-step path
    is today's live one: numpy features, then the forest."""
    spans = [find_hug(r) for r in recordings]
    seg = segment(recordings, spans, 50, 37)
    X, y = extract(seg.windows), label_segments(seg, recordings, 0.75)
    forest = RandomForestClassifier(40, min_samples_leaf=2, random_state=0).fit(X, y)
    model = one_call_model(forest_to_onnx(forest, X.shape[1]), 50)
    proba, features = _session(model).run(
        ["probabilities", "features"], {"windows": seg.windows.astype(np.float32)}
    )
    one_call = forest.classes_[np.asarray(proba).argmax(axis=1)]
    two_step = forest.predict(X.astype(np.float32))
    same = float(np.mean(one_call == two_step))
    assert same >= 0.995, f"{same:.2%} of {len(X)} windows agree"
    assert len(set(two_step)) >= 3  # a forest that says one thing would agree trivially
    _assert_close(np.asarray(features), extract(seg.windows.astype(np.float32).astype(np.float64)))


def test_context_columns_follow_the_eighty() -> None:
    rng = np.random.default_rng(0)
    windows, ctx = rng.normal(size=(5, 50, 2)), rng.normal(size=(5, 3)).astype(np.float32)
    (out,) = _session(feature_model(50, 3)).run(
        ["features"], {"windows": windows.astype(np.float32), "context": ctx}
    )
    assert np.asarray(out).shape == (5, 83)
    assert (np.asarray(out)[:, 80:] == ctx).all()


def test_the_trusted_operators_are_exactly_those_used() -> None:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(100, 81))
    forest = RandomForestClassifier(3, random_state=0).fit(X, rng.integers(0, 2, 100).astype(str))
    model = one_call_model(forest_to_onnx(forest, 81), 50, n_context=1)
    used = {node.op_type for node in model.graph.node}
    assert used == TRUSTED_OPS == FEATURE_OPS | {FOREST_OP}
    assert {node.domain for node in model.graph.node} <= {"", "ai.onnx.ml"}


def test_short_windows_and_a_mismatched_forest_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="too short"):
        feature_model(5)
    rng = np.random.default_rng(0)
    X = rng.normal(size=(50, 80))
    forest = RandomForestClassifier(2, random_state=0).fit(X, rng.integers(0, 2, 50).astype(str))
    with pytest.raises(ValueError, match="81"):
        one_call_model(forest_to_onnx(forest, 80), 50, n_context=1)
