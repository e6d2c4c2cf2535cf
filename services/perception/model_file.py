"""The gesture model file: ONNX, checked before anything runs, evaluated by onnxruntime.

Why ONNX: a pickled scikit-learn forest runs arbitrary code when loaded, and scikit-learn's
per-call ``predict`` costs milliseconds for one row. An ONNX file is a protobuf of a tree
ensemble (data, no code) that onnxruntime evaluates in microseconds. On top of the format we
refuse: anything that is not a protobuf ONNX model (a pickle is named as such), graphs with
operators outside a short list, tensors stored in external files, metadata that is missing
or whose graph hash does not match (a tampered or corrupted file), and a model whose feature
list is not the one this code computes.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

META_KEY = "huggiebot"
HASH_KEY = "huggiebot_graph_sha256"
FORMAT = "huggiebot-gesture-model"
FORMAT_VERSION = 1
MAX_MODEL_BYTES = 512 * 1024 * 1024
# What a converted scikit-learn random forest is made of; nothing else may appear.
TRUSTED_OPS = frozenset(
    {"TreeEnsembleClassifier", "TreeEnsemble", "Cast", "Identity", "Normalizer", "ZipMap"}
)
TRUSTED_DOMAINS = frozenset({"", "ai.onnx", "ai.onnx.ml"})


class ModelFileError(ValueError):
    """A model file that must not be used; the message says why."""


@dataclass(frozen=True)
class ModelMeta:
    window: int
    overlap: int
    threshold: float
    features: tuple[str, ...]
    classes: tuple[str, ...]
    training_data_sha256: str
    versions: dict[str, str]
    protocol: str  # e.g. "paper-random-split" or "user-independent"
    created: str
    notes: str = ""

    @property
    def step(self) -> int:
        return self.window - self.overlap


def graph_hash(model: Any) -> str:
    """SHA-256 of the model with its metadata removed: what the metadata vouches for."""
    import onnx

    bare = onnx.ModelProto()
    bare.CopyFrom(model)
    del bare.metadata_props[:]
    return hashlib.sha256(bare.SerializeToString(deterministic=True)).hexdigest()


def save(path: Path, model: Any, meta: ModelMeta) -> None:
    """Write ``model`` (an onnx.ModelProto) with our metadata and its graph hash."""
    import onnx

    out = onnx.ModelProto()
    out.CopyFrom(model)
    del out.metadata_props[:]
    digest = graph_hash(out)
    doc = {"format": FORMAT, "format_version": FORMAT_VERSION, **asdict(meta)}
    onnx.helper.set_model_props(out, {META_KEY: json.dumps(doc), HASH_KEY: digest})
    path.write_bytes(out.SerializeToString(deterministic=True))


def _refuse_non_onnx(data: bytes, path: Path) -> None:
    if data[:1] == b"\x80" and data[1:2] in (b"\x02", b"\x03", b"\x04", b"\x05"):
        raise ModelFileError(
            f"{path} is a Python pickle, not an ONNX model: refusing to load it (unpickling "
            "runs arbitrary code). Train with 'huggiebot train', which writes ONNX."
        )
    if data[:2] == b"PK":
        raise ModelFileError(f"{path} is a zip archive (joblib/skops?), not an ONNX model")


def load_checked(path: Path, expected_features: tuple[str, ...]) -> tuple[bytes, ModelMeta]:
    """Read and check a model file; returns its bytes (for onnxruntime) and its metadata."""
    import onnx
    from google.protobuf.message import DecodeError

    try:
        size = path.stat().st_size
    except OSError as exc:
        raise ModelFileError(f"cannot read model file {path}: {exc.strerror}") from None
    if size > MAX_MODEL_BYTES:
        raise ModelFileError(f"{path} is {size} bytes, above the {MAX_MODEL_BYTES} limit")
    data = path.read_bytes()
    _refuse_non_onnx(data, path)
    model = onnx.ModelProto()
    try:
        model.ParseFromString(data)
    except DecodeError:
        raise ModelFileError(f"{path} is not an ONNX model (it does not parse)") from None
    if not model.graph.node:
        raise ModelFileError(f"{path} holds no ONNX graph")
    _check_graph(model, path)
    props = {p.key: p.value for p in model.metadata_props}
    if META_KEY not in props or HASH_KEY not in props:
        raise ModelFileError(f"{path} has no HuggieBot metadata: not written by 'huggiebot train'")
    if graph_hash(model) != props[HASH_KEY]:
        raise ModelFileError(
            f"{path} has been modified since it was written: its graph no longer matches the "
            "hash in its metadata"
        )
    meta = _parse_meta(props[META_KEY], path)
    if meta.features != expected_features:
        missing = [f for f in meta.features if f not in expected_features][:5]
        raise ModelFileError(
            f"{path} was trained on a different feature list ({len(meta.features)} features"
            f"{', e.g. ' + ', '.join(missing) if missing else ', in another order'}) than this "
            f"version computes ({len(expected_features)}): retrain it"
        )
    return data, meta


def _check_graph(model: Any, path: Path) -> None:
    import onnx

    for node in model.graph.node:
        if node.domain not in TRUSTED_DOMAINS or node.op_type not in TRUSTED_OPS:
            raise ModelFileError(
                f"{path} uses operator {node.domain or 'ai.onnx'}.{node.op_type}, which a "
                "gesture model never needs: refusing it"
            )
    for tensor in model.graph.initializer:
        if tensor.data_location == onnx.TensorProto.EXTERNAL:
            raise ModelFileError(f"{path} points at external data files: refusing it")


def _parse_meta(text: str, path: Path) -> ModelMeta:
    try:
        doc = json.loads(text)
        if doc.pop("format") != FORMAT or doc.pop("format_version") != FORMAT_VERSION:
            raise ValueError("unknown format or version")
        doc["features"] = tuple(doc["features"])
        doc["classes"] = tuple(doc["classes"])
        meta = ModelMeta(**doc)
    except (ValueError, KeyError, TypeError) as exc:
        raise ModelFileError(f"{path} has unreadable metadata: {exc}") from None
    if not 0 <= meta.overlap < meta.window or not 0 < meta.threshold <= 1:
        raise ModelFileError(f"{path} metadata has impossible W/O/T: {meta}")
    return meta


class GestureModel:
    """A checked model, ready to classify feature rows with onnxruntime (one thread)."""

    def __init__(self, path: Path, expected_features: tuple[str, ...]) -> None:
        import onnxruntime as ort

        data, self.meta = load_checked(path, expected_features)
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        self._session = ort.InferenceSession(data, options, providers=["CPUExecutionProvider"])
        self._input = self._session.get_inputs()[0].name
        outputs = [o.name for o in self._session.get_outputs()]
        self._proba = "probabilities" if "probabilities" in outputs else outputs[-1]
        self.classes = self.meta.classes

    def predict_proba(self, features: NDArray[np.floating]) -> NDArray[np.float32]:
        rows = np.ascontiguousarray(features, dtype=np.float32)
        (proba,) = self._session.run([self._proba], {self._input: rows})
        return np.asarray(proba, dtype=np.float32)
