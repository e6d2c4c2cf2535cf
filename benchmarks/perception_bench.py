"""Perception figures: one window's features + inference, the training grid, a fleet.

    uv run --all-extras python -m benchmarks.perception_bench [--quick] [--skip-grid]

1. features + ONNX inference for one window, p50/p99, next to scikit-learn's ``predict`` on the
   same forest (the ratio), measured in the same run;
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
from pathlib import Path

import numpy as np

from benchmarks._common import begin, bench_parser, pct


def window_latency(model_path: Path, n: int) -> None:
    from sklearn.ensemble import RandomForestClassifier

    from services.perception.classify import load_classifier
    from services.perception.features import extract

    clf = load_classifier(str(model_path))
    rng = np.random.default_rng(0)
    windows = rng.normal(size=(n, 50, 2)) * [30.0, 20.0]
    times = []
    for w in windows:
        start = time.perf_counter()
        clf.classify(w[None])
        times.append(time.perf_counter() - start)
    X = extract(windows[:2000])
    y = np.array(["hold", "pat", "rub", "squeeze"])[rng.integers(0, 4, len(X))]
    forest = RandomForestClassifier(100, min_samples_leaf=2, random_state=0, n_jobs=1).fit(X, y)
    sk = []
    for row in X[:200]:
        start = time.perf_counter()
        forest.predict(row[None])
        sk.append(time.perf_counter() - start)
    ours = []
    for w in windows[:2000]:
        start = time.perf_counter()
        extract(w[None])
        ours.append(time.perf_counter() - start)
    print(
        f"one window, features + ONNX inference: p50 {pct(times, 50) * 1e3:.3f} ms, "
        f"p99 {pct(times, 99) * 1e3:.3f} ms (target p99 <= 0.2 ms)"
    )
    print(f"  of which features alone: p50 {pct(ours, 50) * 1e3:.3f} ms")
    print(
        f"scikit-learn predict, one row, 100-tree forest: p50 {pct(sk, 50) * 1e3:.2f} ms, "
        f"p99 {pct(sk, 99) * 1e3:.2f} ms → ONNX path is {pct(sk, 50) / pct(times, 50):.0f}x "
        "faster at p50"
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
        from benchmarks.perception_fleet import fleet

        for n in args.robots[:2] if args.quick else args.robots:
            fleet(model, n, seconds=8.0 if args.quick else 15.0)


if __name__ == "__main__":
    main()
