"""The gesture model file: ONNX, checked before anything runs, evaluated by onnxruntime.

Why ONNX: a pickled scikit-learn forest runs arbitrary code when loaded, and scikit-learn's
per-call ``predict`` costs milliseconds for one row. An ONNX file is a protobuf of operators
and constant tensors (data, no code) that onnxruntime evaluates in microseconds. The graph
computes the window features and runs the forest in one call (feature_graph.py).

On top of the format we refuse: anything that is not a protobuf ONNX model (a pickle is named
as such), graphs with operators outside a short list, tensors stored in external files,
metadata that is missing, has a field too many or too few, or does not match its hash (one
SHA-256 over the graph and the metadata document together: editing either is caught), a
forest whose own class labels differ from the metadata's, a graph whose window length or
context width differs from the metadata's, features of another version, and a feature list
that is not the one this code computes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from services.perception.feature_graph import CONTEXT as CONTEXT_INPUT
from services.perception.feature_graph import FEATURE_OPS, PROBABILITIES
from services.perception.feature_graph import FEATURES as FEATURES_OUTPUT
from services.perception.feature_graph import WINDOWS as WINDOWS_INPUT
from services.perception.features import FEATURE_NAMES, FEATURE_VERSION, RATE_HZ

META_KEY = "huggiebot"
HASH_KEY = "huggiebot_sha256"
FORMAT = "huggiebot-gesture-model"
FORMAT_VERSION = 2
MAX_MODEL_BYTES = 512 * 1024 * 1024
FOREST_OP = "TreeEnsembleClassifier"
# The forest and what feature_graph.py builds the features from; nothing else may appear.
TRUSTED_OPS = FEATURE_OPS | {FOREST_OP}
TRUSTED_DOMAINS = frozenset({"", "ai.onnx", "ai.onnx.ml"})


class ModelFileError(ValueError):
    """A model file that must not be used; the message says why."""


@dataclass(frozen=True)
class ModelMeta:
    window: int
    overlap: int
    threshold: float
    features: tuple[str, ...]  # FEATURE_NAMES + context, the forest's columns
    classes: tuple[str, ...]  # must equal the forest's own labels, in its order
    training_data_sha256: str
    versions: dict[str, str]
    protocol: str  # e.g. "paper-random-split" or "user-independent"
    created: str
    notes: str = ""
    feature_version: str = FEATURE_VERSION
    rate_hz: float = RATE_HZ
    training_users: tuple[str, ...] = ()  # whose hugs trained it: overlap warnings
    pipeline: dict[str, Any] = field(default_factory=lambda: {"name": "paper"})
    context: tuple[str, ...] = ()  # extra scalar features after the 80, in this order

    @property
    def step(self) -> int:
        return self.window - self.overlap


_TUPLES = ("features", "classes", "training_users", "context")
_FIELDS = frozenset(f.name for f in dataclasses.fields(ModelMeta))


def meta_document(meta: ModelMeta) -> str:
    """The metadata as stored: canonical JSON (sorted keys, no spaces)."""
    doc = {"format": FORMAT, "format_version": FORMAT_VERSION, **asdict(meta)}
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)


def content_hash(model: Any, meta_text: str) -> str:
    """SHA-256 of the model without its metadata props, then the metadata document."""
    import onnx

    bare = onnx.ModelProto()
    bare.CopyFrom(model)
    del bare.metadata_props[:]
    graph = bare.SerializeToString(deterministic=True)
    digest = hashlib.sha256(f"{FORMAT}/{FORMAT_VERSION}\n{len(graph)}\n".encode())
    digest.update(graph)
    digest.update(meta_text.encode())
    return digest.hexdigest()


def save(path: Path, model: Any, meta: ModelMeta) -> None:
    """Write ``model`` (the one-call onnx.ModelProto) with our metadata and the hash of both."""
    import onnx

    out = onnx.ModelProto()
    out.CopyFrom(model)
    del out.metadata_props[:]
    text = meta_document(meta)
    onnx.helper.set_model_props(out, {META_KEY: text, HASH_KEY: content_hash(out, text)})
    path.write_bytes(out.SerializeToString(deterministic=True))


def _refuse_non_onnx(data: bytes, path: Path) -> None:
    if data[:1] == b"\x80" and data[1:2] in (b"\x02", b"\x03", b"\x04", b"\x05"):
        raise ModelFileError(
            f"{path} is a Python pickle, not an ONNX model: refusing to load it (unpickling "
            "runs arbitrary code). Train with 'huggiebot train', which writes ONNX."
        )
    if data[:2] == b"PK":
        raise ModelFileError(f"{path} is a zip archive (joblib/skops?), not an ONNX model")


def _read(path: Path) -> tuple[bytes, Any]:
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
    return data, model


def load_checked(
    path: Path, expected_features: tuple[str, ...] = FEATURE_NAMES
) -> tuple[bytes, ModelMeta, Any]:
    """Read and check a model file: its bytes (for onnxruntime), metadata and ModelProto.

    ``expected_features`` are the window features this code computes; the model's feature
    list must be them followed by its own context names.
    """
    data, model = _read(path)
    _check_ops(model, path)
    props = {p.key: p.value for p in model.metadata_props}
    if META_KEY not in props or HASH_KEY not in props:
        raise ModelFileError(f"{path} has no HuggieBot metadata: not written by 'huggiebot train'")
    if set(props) != {META_KEY, HASH_KEY}:
        extra = sorted(set(props) - {META_KEY, HASH_KEY})
        raise ModelFileError(f"{path} carries metadata nobody wrote ({', '.join(extra)})")
    if content_hash(model, props[META_KEY]) != props[HASH_KEY]:
        raise ModelFileError(
            f"{path} has been modified since it was written: its graph or its metadata no "
            "longer matches the hash stored with them"
        )
    meta = _parse_meta(props[META_KEY], path)
    _check_features(meta, expected_features, path)
    _check_interface(model, meta, path)
    return data, meta, model


def _check_ops(model: Any, path: Path) -> None:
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
    except ValueError as exc:
        raise ModelFileError(f"{path} has unreadable metadata: {exc}") from None
    if not isinstance(doc, dict):
        raise ModelFileError(f"{path} has unreadable metadata: not a JSON object")
    if doc.pop("format", None) != FORMAT or doc.pop("format_version", None) != FORMAT_VERSION:
        raise ModelFileError(
            f"{path} is not a {FORMAT} file of version {FORMAT_VERSION} (an older model file, "
            "or another kind): retrain it with 'huggiebot train'"
        )
    extra, missing = sorted(set(doc) - _FIELDS), sorted(_FIELDS - set(doc))
    if extra or missing:
        raise ModelFileError(
            f"{path} has unreadable metadata: unknown fields {extra}, missing fields {missing}"
        )
    fields: dict[str, Any] = {k: tuple(v) if k in _TUPLES else v for k, v in doc.items()}
    try:
        meta = ModelMeta(**fields)
    except TypeError as exc:
        raise ModelFileError(f"{path} has unreadable metadata: {exc}") from None
    if not 0 <= meta.overlap < meta.window or not 0 < meta.threshold <= 1:
        raise ModelFileError(f"{path} metadata has impossible W/O/T: {meta}")
    strings = (*meta.training_users, *meta.context, *meta.classes, *meta.features)
    if not isinstance(meta.pipeline, dict) or not all(isinstance(x, str) for x in strings):
        raise ModelFileError(f"{path} has unreadable metadata: a field of the wrong type")
    return meta


def _check_features(meta: ModelMeta, expected: tuple[str, ...], path: Path) -> None:
    if meta.feature_version != FEATURE_VERSION:
        raise ModelFileError(
            f"{path} was trained on features of version {meta.feature_version!r}; this code "
            f"computes version {FEATURE_VERSION!r}: retrain it"
        )
    if meta.rate_hz != RATE_HZ:
        raise ModelFileError(
            f"{path} was trained at {meta.rate_hz} Hz; the features are defined at {RATE_HZ} "
            "Hz: retrain it"
        )
    want = (*expected, *meta.context)
    if meta.features != want or len(set(want)) != len(want):
        missing = [f for f in meta.features if f not in want][:5]
        raise ModelFileError(
            f"{path} was trained on a different feature list ({len(meta.features)} features"
            f"{', e.g. ' + ', '.join(missing) if missing else ', in another order'}) than this "
            f"version computes ({len(want)}): retrain it"
        )


def forest_classes(model: Any) -> tuple[str, ...]:
    """The class labels stored in the graph's forest itself (its output columns, in order)."""
    forests = [n for n in model.graph.node if n.op_type == FOREST_OP]
    if len(forests) != 1:
        raise ValueError(f"expected one {FOREST_OP} in the graph, found {len(forests)}")
    for attr in forests[0].attribute:
        if attr.name == "classlabels_strings":
            return tuple(s.decode() for s in attr.strings)
    raise ValueError("the forest has no string class labels")


def _dims(value: Any) -> list[int | str]:
    shape = value.type.tensor_type.shape
    return [d.dim_value if d.HasField("dim_value") else d.dim_param for d in shape.dim]


def _check_interface(model: Any, meta: ModelMeta, path: Path) -> None:
    """The graph's own labels, window length and context width against the metadata."""
    try:
        labels = forest_classes(model)
    except ValueError as exc:
        raise ModelFileError(f"{path}: {exc}") from None
    if labels != meta.classes:
        raise ModelFileError(
            f"{path}: the forest's own classes {list(labels)} differ from the metadata's "
            f"{list(meta.classes)}: refusing it (the labels would be wrong)"
        )
    inputs = {i.name: _dims(i) for i in model.graph.input}
    want: dict[str, list[int | str]] = {WINDOWS_INPUT: ["n", meta.window, 2]}
    if meta.context:
        want[CONTEXT_INPUT] = ["n", len(meta.context)]
    if {k: v[1:] for k, v in inputs.items()} != {k: v[1:] for k, v in want.items()}:
        raise ModelFileError(
            f"{path}: the graph takes {inputs}, but its metadata says W={meta.window} and "
            f"{len(meta.context)} context features: refusing it"
        )
    outputs = {o.name: _dims(o)[1:] for o in model.graph.output}
    if outputs != {PROBABILITIES: [len(labels)], FEATURES_OUTPUT: [len(meta.features)]}:
        raise ModelFileError(f"{path}: the graph's outputs {outputs} are not a gesture model's")


def _session(data: bytes) -> Any:
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    return ort.InferenceSession(data, options, providers=["CPUExecutionProvider"])


class GestureModel:
    """A checked model: windows (and context) → class probabilities in one onnxruntime call."""

    def __init__(self, path: Path, expected_features: tuple[str, ...] = FEATURE_NAMES) -> None:
        data, self.meta, self._proto = load_checked(path, expected_features)
        self._session = _session(data)
        self._forest: Any = None
        self.classes = forest_classes(self._proto)
        self.window = self.meta.window
        self.context = self.meta.context

    def _feed(
        self, windows: NDArray[np.floating], context: NDArray[np.floating] | None
    ) -> dict[str, NDArray[np.float32]]:
        feed = {WINDOWS_INPUT: np.ascontiguousarray(windows, dtype=np.float32)}
        if self.context:
            if context is None:
                raise ValueError(f"this model needs its context features {self.context}")
            feed[CONTEXT_INPUT] = np.ascontiguousarray(context, dtype=np.float32)
        elif context is not None and np.size(context):
            raise ValueError("this model takes no context features")
        return feed

    def run(
        self, windows: NDArray[np.floating], context: NDArray[np.floating] | None = None
    ) -> NDArray[np.float32]:
        """Windows (n, W, 2) [pressure, mic] and context (n, K) → probabilities (n, classes)."""
        (proba,) = self._session.run([PROBABILITIES], self._feed(windows, context))
        return np.asarray(proba)

    def features(
        self, windows: NDArray[np.floating], context: NDArray[np.floating] | None = None
    ) -> NDArray[np.float32]:
        """What the forest sees: the graph's features (n, 80 + K), float32."""
        (out,) = self._session.run([FEATURES_OUTPUT], self._feed(windows, context))
        return np.asarray(out)

    def predict_proba(self, features: NDArray[np.floating]) -> NDArray[np.float32]:
        """The forest alone on feature rows (n, 80 + K), for tools that have features."""
        if self._forest is None:
            import onnx.utils

            part = onnx.utils.Extractor(self._proto).extract_model(
                [FEATURES_OUTPUT], [PROBABILITIES]
            )
            self._forest = _session(part.SerializeToString())
        rows = np.ascontiguousarray(features, dtype=np.float32)
        (proba,) = self._forest.run([PROBABILITIES], {FEATURES_OUTPUT: rows})
        return np.asarray(proba, dtype=np.float32)
