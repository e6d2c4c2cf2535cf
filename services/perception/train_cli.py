"""``huggiebot train``: the gesture classifier from a corpus, with an honest report.

huggiebot train CORPUS [--out runs/train] [--model models/gesture.onnx]
huggiebot train --base CORPUS --add NEW_TORSO_CORPUS   (the paper's transfer recipe)
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from common.config import Source
from services.perception.classify import load_classifier
from services.perception.dataset import CLASSES, find_hug
from services.perception.features import FEATURE_NAMES
from services.perception.model_file import ModelMeta, save
from services.perception.recordings import Recording, RecordingError, read_recordings
from services.perception.report import write_report
from services.perception.training import (
    PAPER_CHOICE,
    Config,
    FeatureCache,
    ProtocolResult,
    choose_best,
    choose_paper,
    grid,
    make_forest,
    run_protocol,
)

log = logging.getLogger("huggiebot.train")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Train the hold/rub/pat/squeeze random forest. Runs the paper's protocol (random "
        "70/20/10 split of segments, the 27-point W/O/T grid on validation, test on the rest) "
        "and a user-independent protocol (split by person) side by side, writes a report "
        "(grid table, confusion matrices as PNG and JSON, per-user accuracy) and the model "
        "file (ONNX, with W, O, T, the feature list, the classes and a hash of the data)."
    )
    parser.add_argument("corpus", nargs="?", type=Path, help="corpus directory (manifest.json)")
    parser.add_argument("--out", type=Path, default=Path("runs/train"), help="report directory")
    parser.add_argument(
        "--model",
        type=Path,
        default=Path("models/gesture.onnx"),
        help="where to write the model file",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--select",
        choices=("paper", "best"),
        default="paper",
        help="the configuration to deploy: the paper's W=50 O=37 T=0.75, or the best on validation",
    )
    parser.add_argument("--trees", type=int, default=100, help="trees in the final forest")
    parser.add_argument("--grid-trees", type=int, default=50, help="trees per grid point")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="only the chosen configuration instead of the 27-point grid",
    )
    parser.add_argument("--base", type=Path, help="transfer: the original torso's corpus")
    parser.add_argument("--add", type=Path, help="transfer: the new torso's recordings")
    parser.add_argument(
        "--base-users",
        type=int,
        default=10,
        help="transfer: random original users to keep (the paper: 10)",
    )


def _progress(desc: str, total: int) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit="step",
        file=sys.stderr,
        leave=False,
        disable=not sys.stderr.isatty(),
    )


def _load(path: Path) -> tuple[list[Recording], str]:
    recs = read_recordings(path)
    return list(recs.recordings), recs.sha256


def _versions() -> dict[str, str]:
    import onnx
    import skl2onnx
    import sklearn

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scikit-learn": sklearn.__version__,
        "skl2onnx": skl2onnx.__version__,
        "onnx": onnx.__version__,
    }


def fit_and_save(
    cache: FeatureCache,
    config: Config,
    trees: int,
    seed: int,
    path: Path,
    data_sha: str,
    protocol: str,
    notes: str,
) -> int:
    from skl2onnx import to_onnx

    data = cache.labelled(config)
    forest = make_forest(trees, seed)
    forest.fit(data.X, data.y)  # type: ignore[attr-defined]
    classes = tuple(str(c) for c in forest.classes_)  # type: ignore[attr-defined]
    onx = to_onnx(
        forest,
        data.X[:1].astype(np.float32),
        options={id(forest): {"zipmap": False}},
        target_opset={"": 17, "ai.onnx.ml": 3},
    )
    meta = ModelMeta(
        window=config.window,
        overlap=config.overlap,
        threshold=config.threshold,
        features=FEATURE_NAMES,
        classes=classes,
        training_data_sha256=data_sha,
        versions=_versions(),
        protocol=protocol,
        created=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        notes=notes,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    save(path, onx, meta)
    return len(data.y)


def _transfer_selection(
    base: list[Recording], add: list[Recording], users: int, rng: np.random.Generator
) -> tuple[list[Recording], list[Recording]]:
    """80 % of the hugs of ``users`` random original users, plus every new-torso trial."""
    names = sorted({r.user_id for r in base})
    chosen = set(rng.choice(names, size=min(users, len(names)), replace=False).tolist())
    keep, held = [], []
    for name in sorted(chosen):
        hugs = [r for r in base if r.user_id == name]
        order = rng.permutation(len(hugs))
        cut = round(0.8 * len(hugs))
        keep += [hugs[i] for i in order[:cut]]
        held += [hugs[i] for i in order[cut:]]
    return keep + add, held


def run(args: argparse.Namespace, source: Source) -> int:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        if args.base or args.add:
            return _run_transfer(args)
        if args.corpus is None:
            print("huggiebot train: give a CORPUS directory (or --base and --add)", file=sys.stderr)
            return 2
        return _run_full(args)
    except RecordingError as exc:
        print(f"huggiebot train: {exc}", file=sys.stderr)
        return 2


def _spans(recs: list[Recording]) -> list[Any]:
    bar = _progress("finding hugs", len(recs))
    spans = []
    for rec in recs:
        spans.append(find_hug(rec))
        bar.update(1)
    bar.close()
    missing = sum(s is None for s in spans)
    if missing:
        log.warning(
            "%d of %d recordings hold no hug (no pressure rise): skipped", missing, len(recs)
        )
    return spans


def _run_full(args: argparse.Namespace) -> int:
    started = time.monotonic()
    recs, sha = _load(args.corpus)
    log.info(
        "corpus %s: %d hugs of %d users", args.corpus, len(recs), len({r.user_id for r in recs})
    )
    cache = FeatureCache(recs, _spans(recs))
    configs = [Config(*PAPER_CHOICE)] if args.quick else grid()
    choose = choose_paper if args.select == "paper" else choose_best
    bar = _progress("grid", 2 * (len(configs) + 1))
    results: list[ProtocolResult] = []
    for name in ("paper", "users"):
        results.append(
            run_protocol(
                name,
                cache,
                configs,
                choose,
                args.grid_trees,
                args.seed,
                tick=lambda _m: bar.update(1),
            )
        )
        bar.update(1)
    bar.close()
    grid_s = time.monotonic() - started
    chosen = results[0].chosen
    rows = fit_and_save(
        cache,
        chosen,
        args.trees,
        args.seed,
        args.model,
        sha,
        protocol="all segments",
        notes=f"grid selection: {args.select}",
    )
    paths = write_report(
        args.out,
        results,
        chosen,
        corpus=str(args.corpus),
        data_sha=sha,
        model=str(args.model),
        seconds=grid_s,
        classes=CLASSES,
    )
    paper, users = results
    print(f"paper protocol (random split of segments): test accuracy {paper.test_accuracy:.1%}")
    print(f"user-independent protocol (split by person): test accuracy {users.test_accuracy:.1%}")
    print("the paper reports 88 % with its protocol")
    print(
        f"chosen W={chosen.window} O={chosen.overlap} T={chosen.threshold}; model trained on "
        f"all {rows} segments → {args.model}"
    )
    print(f"report: {paths['markdown']} (grid of {len(configs)} in {grid_s:.0f} s)")
    return 0


def _run_transfer(args: argparse.Namespace) -> int:
    if not (args.base and args.add):
        print("huggiebot train: --base and --add go together", file=sys.stderr)
        return 2
    base, base_sha = _load(args.base)
    add, add_sha = _load(args.add)
    rng = np.random.default_rng(args.seed)
    train, held = _transfer_selection(base, add, args.base_users, rng)
    config = Config(*PAPER_CHOICE)
    cache = FeatureCache(train, _spans(train))
    sha = f"{base_sha}+{add_sha}"
    rows = fit_and_save(
        cache,
        config,
        args.trees,
        args.seed,
        args.model,
        sha,
        protocol="transfer",
        notes=f"80% of {args.base_users} original users + all new-torso trials",
    )
    summary: dict[str, Any] = {
        "base": str(args.base),
        "add": str(args.add),
        "train_recordings": len(train),
        "held_out": len(held),
        "segments": rows,
        "config": asdict(config),
    }
    if held:
        held_cache = FeatureCache(held, _spans(held))
        data = held_cache.labelled(config)
        clf = load_classifier(str(args.model))
        pred = np.array(clf.model.classes)[clf.model.predict_proba(data.X).argmax(axis=1)]
        summary["held_out_accuracy"] = float((pred == data.y).mean())
        print(f"held-out original hugs: accuracy {summary['held_out_accuracy']:.1%}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "transfer.json").write_text(json.dumps(summary, indent=1))
    print(f"transfer model on {len(train)} recordings ({rows} segments) → {args.model}")
    return 0
