"""Perception figures: one window's features + inference, the training grid, a fleet.

    uv run --all-extras python -m benchmarks.perception_bench [--quick] [--skip-grid]

1. one window's features + inference, p50/p99: the one-call path (the feature graph and the
   forest in one onnxruntime call) next to the two-step path (numpy features, then the ONNX
   forest), and scikit-learn's ``predict`` on a forest of the same size, in the same run;
2. the 27-configuration grid (both protocols) on a 32-user corpus, wall time on this machine;
3. one perception process serving many robots: synthetic 45 Hz chest streams of N robots
   published on the bus from another process; the figure is the fleet size at which the
   perception process still classifies every window without falling behind.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from benchmarks._common import begin, bench_parser, pct


def _per_window(windows: np.ndarray, call: Callable[[np.ndarray], object]) -> list[float]:
    """Seconds per call of ``call`` on each window alone, after a short warm-up."""
    for w in windows[:50]:
        call(w[None])
    times = []
    for w in windows:
        start = time.perf_counter()
        call(w[None])
        times.append(time.perf_counter() - start)
    return times


def window_latency(model_path: Path, n: int) -> None:
    """One window: the one-call path (features and forest in one onnxruntime call) next to the
    two-step path (numpy features, then the forest alone in onnxruntime), interleaved in
    rounds so that both see the same machine load; then scikit-learn's ``predict``."""
    from sklearn.ensemble import RandomForestClassifier

    from services.perception.classify import load_classifier
    from services.perception.features import extract

    clf = load_classifier(str(model_path))
    width = clf.window
    rng = np.random.default_rng(0)
    windows = rng.normal(size=(n, width, 2)) * [30.0, 20.0]
    context = np.abs(rng.normal(size=(1, len(clf.context)))) * 50.0 if clf.context else None

    def one_call(w: np.ndarray) -> object:
        return clf.classify(w, context)

    def two_step(w: np.ndarray) -> object:
        rows = extract(w)
        return clf.model.predict_proba(rows if context is None else np.hstack([rows, context]))

    one, two, feats = [], [], []
    for part in np.array_split(windows, 10):
        one += _per_window(part, one_call)
        two += _per_window(part, two_step)
        feats += _per_window(part, extract)
    X = extract(windows[:2000])
    y = np.array(["hold", "pat", "rub", "squeeze"])[rng.integers(0, 4, len(X))]
    forest = RandomForestClassifier(100, min_samples_leaf=2, random_state=0, n_jobs=1).fit(X, y)
    sk = _per_window(X[:200], forest.predict)
    print(
        f"one window (W={width}), one call (features + forest in ONNX): "
        f"p50 {pct(one, 50) * 1e3:.3f} ms, p99 {pct(one, 99) * 1e3:.3f} ms (target p99 <= 0.2 ms)"
    )
    print(
        f"one window, two steps (numpy features, then the ONNX forest): "
        f"p50 {pct(two, 50) * 1e3:.3f} ms, p99 {pct(two, 99) * 1e3:.3f} ms; numpy features "
        f"alone p50 {pct(feats, 50) * 1e3:.3f} ms"
    )
    print(
        f"scikit-learn predict, one row, 100-tree forest: p50 {pct(sk, 50) * 1e3:.2f} ms, "
        f"p99 {pct(sk, 99) * 1e3:.2f} ms → the one-call path is "
        f"{pct(sk, 50) / pct(one, 50):.0f}x faster at p50"
    )


def train(corpus: Path, out: Path, model: Path, *extra: str) -> None:
    """``huggiebot train`` on ``corpus`` (report in ``out``, model at ``model``), quietly."""
    subprocess.run(
        [
            sys.executable,
            "-m",
            "common.cli",
            "train",
            str(corpus),
            *extra,
            "--out",
            str(out),
            "--model",
            str(model),
        ],
        check=True,
        stdout=subprocess.DEVNULL,
    )


def train_grid(corpus: Path, out: Path) -> Path:
    started = time.monotonic()
    train(corpus, out / "run", out / "model.onnx")
    print(
        f"27-configuration grid, both protocols, 32 users x 16 hugs: "
        f"{time.monotonic() - started:.0f} s wall including the final model (target <= 180 s)"
    )
    return out / "model.onnx"


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--skip-grid", action="store_true", help="train with --quick instead")
    parser.add_argument("--robots", type=int, nargs="*", default=[50, 100, 200, 300])
    args = begin(parser)
    from sim.touch.corpus import write_corpus

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        corpus = write_corpus(root / "corpus", users=8 if args.quick else 32, seed=0)
        if args.skip_grid or args.quick:
            model = root / "model.onnx"
            train(corpus, root / "run", model, "--quick")
        else:
            model = train_grid(corpus, root)
        window_latency(model, 500 if args.quick else 5000)
        robust = root / "robust.onnx"
        train(corpus, root / "run-robust", robust, "--quick", "--pipeline", "robust")
        print("our pipeline (W=36 and two context features, a window every 5 samples):")
        window_latency(robust, 500 if args.quick else 5000)
        from benchmarks.perception_fleet import fleet

        for n in args.robots[:2] if args.quick else args.robots:
            fleet(model, n, seconds=8.0 if args.quick else 15.0)


if __name__ == "__main__":
    main()
