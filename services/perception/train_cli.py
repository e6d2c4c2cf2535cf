"""``huggiebot train``: the gesture classifier from a corpus, with an honest report.

huggiebot train CORPUS [--out runs/train] [--model models/gesture.onnx]
huggiebot train --base CORPUS --add NEW_TORSO_CORPUS   (the paper's transfer recipe)
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from common.config import Source
from services.perception.classify import load_classifier
from services.perception.dataset import CLASSES, find_hug, fitted
from services.perception.model_build import fit_and_save
from services.perception.pipeline import PIPELINES, pipeline_named
from services.perception.recordings import Recording, RecordingError, read_recordings
from services.perception.report import write_report
from services.perception.scoring import Scores, scores_of
from services.perception.training import (
    PAPER_CHOICE,
    Config,
    FeatureCache,
    ProtocolResult,
    choose_best,
    choose_paper,
    fold_count,
    grid,
    run_grouped_folds,
    run_protocol,
)

log = logging.getLogger("huggiebot.train")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Train the hold/rub/pat/squeeze random forest. Runs the paper's protocol (random "
        "70/20/10 split of segments, the 27-point W/O/T grid on validation, test on the rest) "
        "and a user-independent protocol (grouped folds: every user tested once by a forest "
        "that never saw them, the grid chosen on other users) side by side, scored by "
        "accuracy, balanced accuracy and macro-F1 next to an always-hold baseline; writes a "
        "report (grid table, confusion matrices as PNG and JSON, per-fold and per-user "
        "figures) and the model file (ONNX, with W, O, T, the feature list, the classes and "
        "a hash of the data)."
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
        "--pipeline",
        choices=sorted(PIPELINES),
        default="paper",
        help="paper: the paper's W/O/T pipeline and its grid; robust: ours (a 0.8 s window "
        "every 0.11 s, the microphone above the room's tracked floor, pressure relative to the "
        "person's contact; docs/perception.md)",
    )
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
    parser.add_argument(
        "--folds",
        type=int,
        default=None,
        help="user-independent protocol: grouped folds over the users (default: min(8, users))",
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


def _people(recs: list[Recording]) -> tuple[str, ...]:
    """Who trained the model, as ``huggiebot evaluate`` will recognise them again."""
    return tuple(sorted({r.person or r.user_id for r in recs}))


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
    n_users = len({r.user_id for r in recs})
    log.info("corpus %s: %d hugs of %d users", args.corpus, len(recs), n_users)
    folds = fold_count(n_users, args.folds)
    if not 2 <= folds <= n_users:
        print(
            f"huggiebot train: --folds {folds}: needs 2 to {n_users} (the corpus's users)",
            file=sys.stderr,
        )
        return 2
    pipe = fitted(pipeline_named(args.pipeline), recs)
    cache = FeatureCache(recs, _spans(recs), base=pipe)
    if pipe.name == "paper":
        configs = [Config(*PAPER_CHOICE)] if args.quick else grid()
    else:  # ours was chosen on validation people (docs/perception.md): no grid to run
        configs = [Config(pipe.window, pipe.overlap, pipe.threshold)]
    choose = choose_paper if args.select == "paper" else choose_best
    grids = 1 if args.select == "paper" else folds  # the paper's choice: one fold's grid
    fold_steps = folds + grids * (len(configs) if len(configs) > 1 else 0)
    bar = _progress("grid", len(configs) + 1 + fold_steps)
    paper = run_protocol(
        "paper", cache, configs, choose, args.grid_trees, args.seed, tick=lambda _m: bar.update(1)
    )
    bar.update(1)
    users = run_grouped_folds(
        cache, configs, choose, args.grid_trees, args.seed, folds, tick=lambda _m: bar.update(1)
    )
    bar.close()
    results: list[ProtocolResult] = [paper, users]
    grid_s = time.monotonic() - started
    chosen = paper.chosen
    rows = fit_and_save(
        cache,
        chosen,
        args.trees,
        args.seed,
        args.model,
        sha,
        protocol="all segments",
        notes=f"grid selection: {args.select}",
        pipeline=replace(
            pipe, window=chosen.window, overlap=chosen.overlap, threshold=chosen.threshold
        ).to_dict(),
        context=pipe.context,
        training_users=_people(recs),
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
    _print_figures(paper, users)
    print(
        f"chosen W={chosen.window} O={chosen.overlap} T={chosen.threshold}; model trained on "
        f"all {rows} segments → {args.model}"
    )
    print(f"report: {paths['markdown']} (grid of {len(configs)} in {grid_s:.0f} s)")
    return 0


def _strict(s: Scores) -> str:
    hold = s.always_hold()
    return (
        f"accuracy {s.accuracy:.1%}, balanced accuracy {s.balanced_accuracy:.1%}, "
        f"macro-F1 {s.macro_f1:.2f} (always hold: {hold.accuracy:.1%}, "
        f"{hold.balanced_accuracy:.1%}, {hold.macro_f1:.2f})"
    )


def _print_figures(paper: ProtocolResult, users: ProtocolResult) -> None:
    print(f"paper protocol (random split of segments), test part: {_strict(paper.test_scores)}")
    acc = users.over_folds(lambda s: s.accuracy)
    bal = users.over_folds(lambda s: s.balanced_accuracy)
    if acc is not None and bal is not None:
        print(
            f"user-independent ({acc.n} grouped folds, every user tested once): accuracy "
            f"{acc.mean:.1%} ± {acc.sd:.1%} (95 % CI {acc.lo:.1%}–{acc.hi:.1%}), balanced "
            f"accuracy {bal.mean:.1%} ± {bal.sd:.1%} (95 % CI {bal.lo:.1%}–{bal.hi:.1%}); "
            "mean ± SD over folds, t-interval over folds"
        )
    print(f"user-independent, all folds pooled: {_strict(users.test_scores)}")
    print("the paper reports 88 % accuracy with its protocol")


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
        training_users=_people(train),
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
        pred = np.array(clf.model.classes)[clf.model.predict_proba(data.rows).argmax(axis=1)]
        held_scores = scores_of(data.y, pred)
        summary["held_out_accuracy"] = float((pred == data.y).mean())
        summary["held_out_scores"] = held_scores.summary()
        summary["held_out_always_hold"] = held_scores.always_hold().summary()
        print(f"held-out original hugs: {_strict(held_scores)}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "transfer.json").write_text(json.dumps(summary, indent=1))
    print(f"transfer model on {len(train)} recordings ({rows} segments) → {args.model}")
    return 0
