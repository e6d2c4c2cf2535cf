"""The training report: JSON for machines, Markdown and PNG figures for people."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from services.perception.scoring import Scores
from services.perception.training import (
    PAPER_TEST_ACCURACY,
    Config,
    MeanCI,
    ProtocolResult,
)

GAP_NOTE = (
    "The paper's protocol splits segments at random, so overlapping windows cut from the same "
    "hug land in both the training and the test part: the forest is tested on near-copies of "
    "rows it has seen, and on people it has already met. The user-independent protocol keeps "
    "each person on one side, which is what a robot meeting someone new faces: grouped folds "
    "over all users, each user tested exactly once by a forest that never saw them, the "
    "configuration chosen inside each fold on a validation part made of other users. The gap "
    "between the two figures is the optimism of the random split."
)
SCORE_NOTE = (
    'Accuracy counts every test window alike, so a classifier that answers "hold" for '
    "everything already scores the share of holds; the always-hold column says how much. "
    "Balanced accuracy is the mean recall over the classes (1/4 for always hold), macro-F1 the "
    "mean F1. Over folds: mean ± SD of the per-fold figures and a 95 % t-interval of the mean "
    "(t with folds − 1 degrees of freedom over the per-fold figures)."
)
FIGURES: tuple[tuple[str, str], ...] = (
    ("accuracy", "accuracy"),
    ("balanced_accuracy", "balanced accuracy"),
    ("macro_f1", "macro-F1"),
)


def plot_confusion(
    path: Path, matrix: list[list[int]], classes: tuple[str, ...], title: str
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = np.asarray(matrix, dtype=float)
    rows = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(4.6, 4.0), dpi=120)
    ax.imshow(rows, cmap="Blues", vmin=0, vmax=1)
    for i in range(len(classes)):
        for j in range(len(classes)):
            ax.text(
                j,
                i,
                f"{rows[i, j]:.2f}\n({int(m[i, j])})",
                ha="center",
                va="center",
                fontsize=8,
                color="white" if rows[i, j] > 0.6 else "black",
            )
    ax.set_xticks(range(len(classes)), classes)
    ax.set_yticks(range(len(classes)), classes)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_per_user(path: Path, results: list[ProtocolResult]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.2), dpi=120)
    for ax, res in zip(np.atleast_1d(axes), results, strict=True):
        users = list(res.per_user)
        ax.bar(range(len(users)), [res.per_user[u] * 100 for u in users], color="#4a7ab5")
        ax.axhline(PAPER_TEST_ACCURACY * 100, color="k", ls="--", lw=0.8, label="paper 88 %")
        ax.set_xticks(range(len(users)), users, rotation=90, fontsize=6)
        ax.set_ylim(0, 100)
        ax.set_ylabel("test accuracy (%)")
        ax.set_title(f"{res.name} protocol: per user", fontsize=9)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _pct(x: float) -> str:
    return "–" if np.isnan(x) else f"{x:.1%}"


def _grid_table(results: list[ProtocolResult]) -> str:
    lines = [
        "| W | O | T | segments | val. accuracy, paper split | val. accuracy, by user "
        "(mean over folds) |",
        "|---|---|---|---|---|---|",
    ]
    for a, b in zip(results[0].rows, results[1].rows, strict=True):
        c = a.config
        lines.append(
            f"| {c.window} | {c.overlap} | {c.threshold} | {a.segments} | "
            f"{_pct(a.val_accuracy)} | {_pct(b.val_accuracy)} |"
        )
    return "\n".join(lines)


def _ci(m: MeanCI | None, pct: bool = True) -> str:
    if m is None:
        return "–"
    spec = ".1%" if pct else ".2f"
    return f"{m.mean:{spec}} ± {m.sd:{spec}} [{m.lo:{spec}}, {m.hi:{spec}}]"


def _row(label: str, s: Scores) -> str:
    h = s.always_hold()
    return (
        f"| {label} | {s.accuracy:.1%} | {s.balanced_accuracy:.1%} | {s.macro_f1:.2f} | "
        f"{h.accuracy:.1%} / {h.balanced_accuracy:.1%} / {h.macro_f1:.2f} | {s.total} |"
    )


def _summary_table(paper: ProtocolResult, users: ProtocolResult) -> list[str]:
    k = len(users.folds)
    folds_row = (
        f"| user-independent: {k} grouped folds, mean ± SD [95 % CI] | "
        f"{_ci(users.over_folds(lambda s: s.accuracy))} | "
        f"{_ci(users.over_folds(lambda s: s.balanced_accuracy))} | "
        f"{_ci(users.over_folds(lambda s: s.macro_f1), pct=False)} | – | {users.test_segments} |"
    )
    return [
        "| protocol | accuracy | balanced accuracy | macro-F1 | always hold: accuracy / "
        "balanced / macro-F1 | test windows |",
        "|---|---|---|---|---|---|",
        _row("paper: random 70/20/10 split of segments", paper.test_scores),
        folds_row,
        _row(f"user-independent: the {k} folds pooled", users.test_scores),
        "| the paper (HuggieBot 3.0, real users) | 88 % | – | – | – | – |",
    ]


def _class_table(results: list[ProtocolResult]) -> list[str]:
    lines = [
        "| protocol | class | windows | recall | precision | F1 |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        s = r.test_scores
        for c in s.scored:
            lines.append(
                f"| {r.name} | {c} | {s.windows[c]} | {s.recall[c]:.1%} | "
                f"{s.precision[c]:.1%} | {s.f1[c]:.2f} |"
            )
    return lines


def _fold_table(users: ProtocolResult) -> list[str]:
    lines = [
        "| fold | test users | chosen W/O/T | windows | accuracy | balanced accuracy | "
        "macro-F1 | always hold |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i, f in enumerate(users.folds, start=1):
        c, s = f.chosen, f.scores
        lines.append(
            f"| {i} | {', '.join(f.test_users)} | {c.window}/{c.overlap}/{c.threshold} | "
            f"{s.total} | {s.accuracy:.1%} | {s.balanced_accuracy:.1%} | {s.macro_f1:.2f} | "
            f"{s.always_hold().accuracy:.1%} |"
        )
    return lines


def _figure(key: str) -> Callable[[Scores], float]:
    return lambda s: float(getattr(s, key))


def _protocol_doc(r: ProtocolResult) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "name": r.name,
        "test_accuracy": r.test_accuracy,
        "test_segments": r.test_segments,
        "confusion": r.test_confusion,
        "scores": r.test_scores.summary(),
        "always_hold": r.test_scores.always_hold().summary(),
        "per_user": r.per_user,
        "grid": [
            {**asdict(g.config), "segments": g.segments, "val_accuracy": g.val_accuracy}
            for g in r.rows
        ],
    }
    if r.folds:
        doc["folds"] = [
            {
                "test_users": list(f.test_users),
                "chosen": asdict(f.chosen),
                "scores": f.scores.summary(),
                "always_hold": f.scores.always_hold().summary(),
            }
            for f in r.folds
        ]
        doc["over_folds"] = {
            key: asdict(m) for key, _ in FIGURES if (m := r.over_folds(_figure(key))) is not None
        }
        doc["interval"] = "95 % t-interval over folds"
    return doc


def write_report(
    out: Path,
    results: list[ProtocolResult],
    chosen: Config,
    *,
    corpus: str,
    data_sha: str,
    model: str,
    seconds: float,
    classes: tuple[str, ...],
) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "json": out / "report.json",
        "markdown": out / "report.md",
        "per_user": out / "per_user.png",
    }
    for res in results:
        paths[f"confusion_{res.name}"] = out / f"confusion_{res.name}.png"
        plot_confusion(
            paths[f"confusion_{res.name}"],
            res.test_confusion,
            classes,
            f"{res.name} protocol: accuracy {res.test_accuracy:.1%}, "
            f"balanced {res.test_scores.balanced_accuracy:.1%}",
        )
    plot_per_user(paths["per_user"], results)
    doc: dict[str, Any] = {
        "corpus": corpus,
        "training_data_sha256": data_sha,
        "model": model,
        "grid_seconds": round(seconds, 1),
        "classes": list(classes),
        "chosen": asdict(chosen),
        "paper_test_accuracy": PAPER_TEST_ACCURACY,
        "protocols": [_protocol_doc(r) for r in results],
    }
    paths["json"].write_text(json.dumps(doc, indent=1))
    paper, users = results
    md = [
        "# Gesture classifier: training report",
        "",
        f"Corpus `{corpus}` (sha256 `{data_sha[:16]}…`), model `{model}`.",
        "",
        *_summary_table(paper, users),
        "",
        GAP_NOTE,
        "",
        SCORE_NOTE,
        "",
        *_class_table(results),
        "",
        f"Deployed configuration: W = {chosen.window}, O = {chosen.overlap}, "
        f"T = {chosen.threshold}. Grid of {len(paper.rows)} in {seconds:.0f} s.",
        "",
        _grid_table(results),
        "",
        "![paper protocol](confusion_paper.png) ![by user](confusion_users.png)",
        "",
        "![per user](per_user.png)",
        "",
        "User-independent folds:",
        "",
        *_fold_table(users),
        "",
        "Per-user test accuracy, user-independent protocol (every user tested once):",
        "",
        "| user | accuracy |",
        "|---|---|",
        *[f"| {u} | {a:.1%} |" for u, a in users.per_user.items()],
    ]
    paths["markdown"].write_text("\n".join(md) + "\n")
    return paths
