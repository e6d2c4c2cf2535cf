"""The training report: JSON for machines, Markdown and PNG figures for people."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from services.perception.training import PAPER_TEST_ACCURACY, Config, ProtocolResult

GAP_NOTE = (
    "The paper's protocol splits segments at random, so overlapping windows cut from the same "
    "hug land in both the training and the test part: the forest is tested on near-copies of "
    "rows it has seen, and on people it has already met. The user-independent protocol keeps "
    "each person on one side, which is what a robot meeting someone new faces; the gap between "
    "the two figures is the optimism of the random split."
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


def _grid_table(results: list[ProtocolResult]) -> str:
    lines = [
        "| W | O | T | segments | val. accuracy, paper split | val. accuracy, by user |",
        "|---|---|---|---|---|---|",
    ]
    for a, b in zip(results[0].rows, results[1].rows, strict=True):
        c = a.config
        lines.append(
            f"| {c.window} | {c.overlap} | {c.threshold} | {a.segments} | "
            f"{a.val_accuracy:.1%} | {b.val_accuracy:.1%} |"
        )
    return "\n".join(lines)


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
            f"{res.name} protocol, test accuracy {res.test_accuracy:.1%}",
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
        "protocols": [
            {
                "name": r.name,
                "test_accuracy": r.test_accuracy,
                "test_segments": r.test_segments,
                "confusion": r.test_confusion,
                "per_user": r.per_user,
                "grid": [
                    {**asdict(g.config), "segments": g.segments, "val_accuracy": g.val_accuracy}
                    for g in r.rows
                ],
            }
            for r in results
        ],
    }
    paths["json"].write_text(json.dumps(doc, indent=1))
    paper, users = results
    md = [
        "# Gesture classifier: training report",
        "",
        f"Corpus `{corpus}` (sha256 `{data_sha[:16]}…`), model `{model}`.",
        "",
        "| protocol | test accuracy | test segments |",
        "|---|---|---|",
        f"| paper: random 70/20/10 split of segments | {paper.test_accuracy:.1%} | "
        f"{paper.test_segments} |",
        f"| user-independent: 70/20/10 split of users | {users.test_accuracy:.1%} | "
        f"{users.test_segments} |",
        "| the paper (HuggieBot 3.0, real users) | 88 % | – |",
        "",
        GAP_NOTE,
        "",
        f"Chosen configuration: W = {chosen.window}, O = {chosen.overlap}, "
        f"T = {chosen.threshold}. Grid of {len(paper.rows)} in {seconds:.0f} s.",
        "",
        _grid_table(results),
        "",
        "![paper protocol](confusion_paper.png) ![by user](confusion_users.png)",
        "",
        "![per user](per_user.png)",
        "",
        "Per-user test accuracy, user-independent protocol:",
        "",
        "| user | accuracy |",
        "|---|---|",
        *[f"| {u} | {a:.1%} |" for u, a in users.per_user.items()],
    ]
    paths["markdown"].write_text("\n".join(md) + "\n")
    return paths
