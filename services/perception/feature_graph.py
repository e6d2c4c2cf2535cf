"""``features.extract`` as an ONNX graph, joined to the forest: one onnxruntime call per window.

The numpy code stays the reference and the training path; this graph computes the same 80
features for windows of one fixed length W, in float64 inside (the input is float32, the
features handed to the forest are float32, as the forest's thresholds are). onnxruntime's
cost for windows this small is per operator, so the graph is laid out for few of them:

- the series are one tensor (n, 2, 4, W): axis 1 is [pressure, mic], axis 2 [x, d1, d2, |d1|]
  (|d1| of the pressure serves ``corr_dp_mic``; that of the mic is computed and unused), time
  last, so that each linear step is a single matrix product;
- every linear step (derivatives, sum, area, slope, quartiles, detrending, the spectrum and
  its bands) is a product with a constant matrix built from ``features._plan``'s definitions;
- the statistics are gathered into FEATURE_NAMES order by one final Gather.

Variances and third and fourth moments are taken about the mean (numpy's mean square minus
squared mean is the same number up to rounding), so the graph agrees with ``extract`` to
float32 precision except where a feature is decided by a sign or a tie at rounding level.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from services.perception import features as feat

OPSET: Final = 18
ML_OPSET: Final = 3
WINDOWS: Final = "windows"
CONTEXT: Final = "context"
FEATURES: Final = "features"
PROBABILITIES: Final = "probabilities"
# Every operator the feature part of the graph uses (the model file's trusted list is these
# plus the forest's TreeEnsembleClassifier): data, no control flow, no code.
FEATURE_OPS: Final = frozenset(
    {
        "Abs",
        "Add",
        "And",
        "Cast",
        "Concat",
        "Div",
        "Gather",
        "Greater",
        "GreaterOrEqual",
        "Less",
        "LessOrEqual",
        "MatMul",
        "Max",
        "Mul",
        "Pow",
        "Reciprocal",
        "ReduceMean",
        "ReduceSum",
        "Reshape",
        "Slice",
        "Sqrt",
        "Sub",
        "TopK",
        "Transpose",
        "Where",
    }
)
_TIME = -1  # the time axis of the series tensor (n, 2, 4, W)
_ORDERS = ("x", "d1", "d2", "adp")
_SIGNALS = ("pressure", "mic")


class _Graph:
    """Collects nodes and constant tensors; each op returns the name of its output."""

    def __init__(self) -> None:
        self.nodes: list[Any] = []
        self.initializers: list[Any] = []
        self._count = 0

    def name(self, hint: str) -> str:
        self._count += 1
        return f"fg_{hint}_{self._count}"

    def const(self, value: NDArray[Any] | float, hint: str = "c") -> str:
        from onnx import numpy_helper

        name = self.name(hint)
        array = np.asarray(value)
        if array.dtype.kind == "f":
            array = array.astype(np.float64)
        self.initializers.append(numpy_helper.from_array(array, name))
        return name

    def op(self, op_type: str, *inputs: str, hint: str = "", **attrs: Any) -> str:
        (out,) = self.ops(op_type, *inputs, n_out=1, hint=hint, **attrs)
        return out

    def ops(
        self, op_type: str, *inputs: str, n_out: int, hint: str = "", **attrs: Any
    ) -> list[str]:
        from onnx import helper

        outs = [self.name(hint or op_type.lower()) for _ in range(n_out)]
        self.nodes.append(helper.make_node(op_type, list(inputs), outs, **attrs))
        return outs

    def axes(self, *values: int) -> str:
        return self.const(np.array(values, np.int64), "axes")

    def reduce(self, op_type: str, x: str, axis: int = _TIME, hint: str = "") -> str:
        """Along ``axis``, keeping it."""
        return self.op(op_type, x, self.axes(axis), keepdims=1, hint=hint)

    def pick(self, x: str, signal: int, series: int) -> str:
        """One series of one signal, (n, 1, 1, …)."""
        a, b = self.axes(signal, series), self.axes(signal + 1, series + 1)
        return self.op("Slice", x, a, b, self.axes(1, 2))

    def window_slice(self, x: str, start: int, end: int) -> str:
        return self.op("Slice", x, self.axes(start), self.axes(end), self.axes(_TIME))


def _derivative_matrix(length: int) -> NDArray[np.float64]:
    """G with x @ G = features._gradient(x): central inside, one-sided at the ends."""
    r = feat.RATE_HZ
    g = np.zeros((length, length))
    for j in range(1, length - 1):
        g[j + 1, j], g[j - 1, j] = r / 2.0, -r / 2.0
    g[1, 0], g[0, 0] = r, -r
    g[length - 1, length - 1], g[length - 2, length - 1] = r, -r
    return g


def _unsorted_linear(length: int) -> NDArray[np.float64]:
    """Columns of sum, area under the curve and slope: series @ it."""
    dt = 1.0 / feat.RATE_HZ
    auc = np.full(length, dt)
    auc[[0, -1]] = 0.5 * dt
    slope = feat._plan(length).mean_slope[:, 1]
    return np.stack([np.ones(length), auc, slope], axis=1)


def _sorted_linear(length: int) -> NDArray[np.float64]:
    """Columns of min, max, median and interquartile range: sorted series @ it."""
    lo, hi, frac = feat._quartile_plan(length)
    quart = np.zeros((length, 3))
    for k in range(3):
        quart[lo[k], k] += 1.0 - frac[k]
        quart[hi[k], k] += frac[k]
    ends = np.zeros((length, 2))
    ends[0, 0] = ends[-1, 1] = 1.0
    return np.concatenate([ends, quart[:, 1:2], quart[:, 2:3] - quart[:, 0:1]], axis=1)


def _series(g: _Graph, wd: str, length: int) -> tuple[str, str]:
    """(n, W, 2) float64 → the signals (n, 2, W) and the series (n, 2, 4, W)."""
    x = g.op("Transpose", wd, perm=[0, 2, 1], hint="signals")
    d = _derivative_matrix(length)
    stack = np.concatenate([np.eye(length), d, d @ d, d], axis=1)
    four = g.op("Reshape", g.op("MatMul", x, g.const(stack)), g.axes(0, 2, 4, length))
    magnitude = np.array([False, False, False, True]).reshape(1, 1, 4, 1)
    return x, g.op("Where", g.const(magnitude), g.op("Abs", four), four, hint="series")


def _moments(g: _Graph, s: str, length: int) -> dict[str, str]:
    """mean, centred, var, std, rms (n, 2, 4, 1) and m34: [m3, m4] (n, 2, 4, 2)."""
    mean = g.reduce("ReduceMean", s, hint="mean")
    centred = g.op("Sub", s, mean, hint="centred")
    c2 = g.op("Mul", centred, centred)
    var = g.reduce("ReduceMean", c2, hint="var")
    both = g.op("Concat", g.op("Mul", c2, centred), g.op("Mul", c2, c2), axis=_TIME)
    means = np.kron(np.eye(2), np.full((length, 1), 1.0 / length))  # (2W, 2)
    return {
        "mean": mean,
        "centred": centred,
        "var": var,
        "std": g.op("Sqrt", var, hint="std"),
        "m34": g.op("MatMul", both, g.const(means), hint="m34"),
        "rms": g.op("Sqrt", g.reduce("ReduceMean", g.op("Mul", s, s)), hint="rms"),
    }


def _shape_stats(g: _Graph, m: dict[str, str]) -> str:
    """[skewness, excess kurtosis] (n, 2, 4, 2); for a flat series (var <= eps) the raw
    moments, as ``features._extras`` gives (its 1 / where(live, var, 1))."""
    live = g.op("Greater", m["var"], g.const(feat._EPS))
    scale = g.op("Pow", g.op("Reciprocal", m["var"]), g.const(np.array([1.5, 2.0])))
    standard = g.op("Sub", g.op("Mul", m["m34"], scale), g.const(np.array([0.0, 3.0])))
    return g.op("Where", live, standard, m["m34"], hint="shape")


def _peaks(g: _Graph, s: str, length: int, mean: str, std: str) -> str:
    """Local maxima above mean + PEAK_SIGMA std, counted (n, 2, 4, 1)."""
    from onnx import TensorProto

    mid = g.window_slice(s, 1, length - 1)
    prev = g.window_slice(s, 0, length - 2)
    nxt = g.window_slice(s, 2, length)
    bar = g.op("Add", mean, g.op("Mul", std, g.const(feat.PEAK_SIGMA)))
    above = g.op("Greater", mid, g.op("Max", prev, bar))
    peak = g.op("And", above, g.op("GreaterOrEqual", mid, nxt))
    return g.reduce("ReduceSum", g.op("Cast", peak, to=TensorProto.DOUBLE), hint="peaks")


def _joint(g: _Graph, m: dict[str, str]) -> str:
    """Correlation of each series with the mic (n, 2, 4, 1), 0 where either is flat: at
    [pressure, x] corr(pressure, mic), at [pressure, |d1|] corr(|d pressure/dt|, mic)."""
    cov = g.reduce("ReduceMean", g.op("Mul", m["centred"], g.pick(m["centred"], 1, 0)))
    denom = g.op("Mul", m["std"], g.pick(m["std"], 1, 0))
    flat = g.op("LessOrEqual", denom, g.const(feat._EPS))
    return g.op("Where", flat, g.const(0.0), g.op("Div", cov, denom), hint="corr")


def _per_signal(g: _Graph, x: str, length: int) -> tuple[str, str]:
    """Crossings (n, 2, 1) and the spectrum's three band shares and centroid (n, 2, 4)."""
    from onnx import TensorProto

    plan = feat._plan(length)
    detrended = g.op("MatMul", x, g.const(plan.detrend), hint="detrended")
    neg = g.op("Cast", g.op("Less", detrended, g.const(0.0)), to=TensorProto.DOUBLE)
    step = np.zeros((length, length - 1))
    idx = np.arange(length - 1)
    step[idx, idx], step[idx + 1, idx] = -1.0, 1.0
    step *= feat.RATE_HZ / (length - 1)
    changes = g.op("Abs", g.op("MatMul", neg, g.const(step)))
    crossings = g.reduce("ReduceSum", changes, hint="crossings")
    spectrum = g.op("MatMul", detrended, g.const(plan.dft))
    power = g.op("Mul", spectrum, spectrum)
    sums = g.op("MatMul", power, g.const(plan.spectral[:, :4]))
    total = g.op("Add", g.reduce("ReduceSum", power), g.const(feat._EPS))
    return crossings, g.op("Div", sums, total, hint="shares")


_PER_SERIES = (
    "sum",
    "auc",
    "slope",
    "min",
    "max",
    "median",
    "iqr",
    "mean",
    "std",
    "var",
    "peaks",
    "rms",
    "skew",
    "kurtosis",
    "corr",
)
_PER_SIGNAL = ("crossings", "band_low", "band_mid", "band_high", "centroid")


def _order() -> NDArray[np.int64]:
    """Where each of FEATURE_NAMES sits in the flat assembled tensor (n, 2 * (4 * 15 + 5)):
    per signal, the 15 statistics of each of its four series, then its five own."""
    index = {}
    per_signal = len(_ORDERS) * len(_PER_SERIES) + len(_PER_SIGNAL)
    for c, sig in enumerate(_SIGNALS):
        for s, order in enumerate(_ORDERS):
            for r, stat in enumerate(_PER_SERIES):
                index[f"{sig}_{order}_{stat}"] = c * per_signal + s * len(_PER_SERIES) + r
        for k, stat in enumerate(_PER_SIGNAL):
            index[f"{sig}_{stat}"] = c * per_signal + len(_ORDERS) * len(_PER_SERIES) + k
    alias = {
        f"{sig}_{stat}": f"{sig}_x_{stat}"
        for sig in _SIGNALS
        for stat in ("rms", "slope", "skew", "kurtosis")
    }
    alias["pressure_mic_corr"] = "pressure_x_corr"
    alias["pressure_mic_corr_dp_mic"] = "pressure_adp_corr"
    return np.array([index[alias.get(n, n)] for n in feat.FEATURE_NAMES], np.int64)


def _features(g: _Graph, windows: str, length: int, out: str) -> None:
    """The 80 features in FEATURE_NAMES order, (n, 80) float32, as ``out``."""
    from onnx import TensorProto, helper

    wd = g.op("Cast", windows, to=TensorProto.DOUBLE)
    x, s = _series(g, wd, length)
    m = _moments(g, s, length)
    srt, _ = g.ops("TopK", s, g.axes(length), n_out=2, axis=_TIME, largest=0, sorted=1)
    per_series = g.op(
        "Concat",
        g.op("MatMul", s, g.const(_unsorted_linear(length))),
        g.op("MatMul", srt, g.const(_sorted_linear(length))),
        m["mean"],
        m["std"],
        m["var"],
        _peaks(g, s, length, m["mean"], m["std"]),
        m["rms"],
        _shape_stats(g, m),
        _joint(g, m),
        axis=_TIME,
    )
    crossings, shares = _per_signal(g, x, length)
    flat = g.op("Reshape", per_series, g.axes(0, 2, -1))
    every = g.op("Concat", flat, crossings, shares, axis=_TIME)
    ordered = g.op("Gather", g.op("Reshape", every, g.axes(0, -1)), g.const(_order()), axis=1)
    g.nodes.append(helper.make_node("Cast", [ordered], [out], to=TensorProto.FLOAT))


def _inputs(window: int, n_context: int) -> list[Any]:
    from onnx import TensorProto, helper

    inputs = [helper.make_tensor_value_info(WINDOWS, TensorProto.FLOAT, ["n", window, 2])]
    if n_context:
        inputs.append(helper.make_tensor_value_info(CONTEXT, TensorProto.FLOAT, ["n", n_context]))
    return inputs


def _feature_nodes(g: _Graph, window: int, n_context: int) -> None:
    """Nodes from the inputs to FEATURES: the 80, then the context columns if any."""
    from onnx import helper

    if window < 8:
        raise ValueError(f"a window of {window} samples is too short for the features (>= 8)")
    if not n_context:
        _features(g, WINDOWS, window, FEATURES)
        return
    ours = g.name("window_features")
    _features(g, WINDOWS, window, ours)
    g.nodes.append(helper.make_node("Concat", [ours, CONTEXT], [FEATURES], axis=1))


def _opsets() -> list[Any]:
    from onnx import helper

    return [helper.make_opsetid("", OPSET), helper.make_opsetid("ai.onnx.ml", ML_OPSET)]


def feature_model(window: int, n_context: int = 0) -> Any:
    """A model computing only FEATURES (n, 80 + n_context) float32: for checks and tools."""
    from onnx import TensorProto, helper

    g = _Graph()
    _feature_nodes(g, window, n_context)
    inputs = _inputs(window, n_context)
    out = helper.make_tensor_value_info(
        FEATURES, TensorProto.FLOAT, ["n", feat.N_FEATURES + n_context]
    )
    graph = helper.make_graph(g.nodes, "huggiebot_features", inputs, [out], g.initializers)
    return helper.make_model(graph, opset_imports=_opsets(), ir_version=8)


def one_call_model(forest: Any, window: int, n_context: int = 0) -> Any:
    """The feature graph feeding ``forest`` (skl2onnx's forest, zipmap off, input of 80 +
    n_context columns): inputs WINDOWS (and CONTEXT), outputs PROBABILITIES and FEATURES."""
    from onnx import TensorProto, checker, helper

    trees = [n for n in forest.graph.node if n.op_type == "TreeEnsembleClassifier"]
    if len(forest.graph.node) != 1 or len(trees) != 1:
        raise ValueError("expected skl2onnx's forest as one TreeEnsembleClassifier (zipmap off)")
    (tree,) = trees
    width = feat.N_FEATURES + n_context
    declared = forest.graph.input[0].type.tensor_type.shape.dim[1].dim_value
    if declared != width:
        raise ValueError(f"the forest takes {declared} columns, the features are {width}")
    g = _Graph()
    _feature_nodes(g, window, n_context)
    node = helper.make_node(
        tree.op_type, [FEATURES], ["forest_label", PROBABILITIES], domain=tree.domain
    )
    node.attribute.extend(tree.attribute)
    inputs = _inputs(window, n_context)
    outputs = [
        helper.make_tensor_value_info(PROBABILITIES, TensorProto.FLOAT, ["n", _n_classes(tree)]),
        helper.make_tensor_value_info(FEATURES, TensorProto.FLOAT, ["n", width]),
    ]
    graph = helper.make_graph(
        [*g.nodes, node], "huggiebot_gesture", inputs, outputs, g.initializers
    )
    model = helper.make_model(graph, opset_imports=_opsets(), ir_version=forest.ir_version)
    checker.check_model(model)
    return model


def _n_classes(tree: Any) -> int:
    for attr in tree.attribute:
        if attr.name == "classlabels_strings":
            return len(attr.strings)
    raise ValueError("the forest has no string class labels")
