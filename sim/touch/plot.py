"""Figures like the paper's P8 and P13 figures: pressure and microphone for the four gestures.

matplotlib is imported inside the functions (Agg backend), so the rest of the package never
needs it. ``python -m sim.touch.plot OUT_DIR`` regenerates docs/figures from seed 0.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sim.touch.annotate import HUG
from sim.touch.corpus import Corpus, HugRecord, generate_corpus, read_corpus
from sim.touch.labels import INSTRUCTED_ACTIONS, Action

COLORS: dict[str, str] = {
    "hold": "#9e9e9e",
    "rub": "#1f77b4",
    "pat": "#ff7f0e",
    "squeeze": "#2ca02c",
    "squeeze-rub": "#9467bd",
    "squeeze-pat": "#d62728",
    "shift": "#8c564b",
    "regrip": "#000000",
    "idle": "#ffffff",
}
DEFAULT_USERS = ("P08", "P13")


def _first_of_each(hugs: Sequence[HugRecord]) -> list[HugRecord]:
    chosen = []
    for action in INSTRUCTED_ACTIONS:
        match = [h for h in hugs if h.instructed is action]
        if match:
            chosen.append(match[0])
    return chosen


def plot_user(hugs: Sequence[HugRecord], out_path: Path | str, title: str = "") -> Path:
    """One column per instructed gesture: pressure, microphone, and the truth strip below.

    Pressure axes share one span (each starts at its own hug's minimum, since inflation
    differs between hugs) and microphone axes one scale, so gestures compare at a glance.
    Coloured points are the annotator's intervals, dashed lines the annotated hug start and
    end; the strip below shows the truth, including shifts and re-grips.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch
    from matplotlib.ticker import ScalarFormatter

    chosen = _first_of_each(hugs)
    if not chosen:
        raise ValueError("no hugs to plot")
    fig, axes = plt.subplots(
        3,
        len(chosen),
        figsize=(4.2 * len(chosen), 6.4),
        gridspec_kw={"height_ratios": [3, 3, 0.45]},
        squeeze=False,
    )
    span_pa = max(float(np.ptp(h.pressure_pa)) for h in chosen)
    mic_top = max(float(h.mic.max()) for h in chosen)
    for col, hug in enumerate(chosen):
        ax_p, ax_m, ax_truth = axes[0][col], axes[1][col], axes[2][col]
        for ax, values in ((ax_p, hug.pressure_pa), (ax_m, hug.mic)):
            ax.plot(hug.t, values, color="#404040", lw=0.6)
            for mark in hug.annotations:
                if mark.label == HUG:
                    ax.axvline(mark.start_s, color="k", ls="--", lw=0.7)
                    ax.axvline(mark.end_s, color="k", ls="--", lw=0.7)
                    continue
                inside = (hug.t >= mark.start_s) & (hug.t <= mark.end_s)
                ax.scatter(
                    hug.t[inside],
                    np.asarray(values)[inside],
                    s=3,
                    color=COLORS[mark.label],
                    zorder=3,
                )
            ax.set_xlim(hug.t[0], hug.t[-1])
            ax.tick_params(labelsize=7)
        fmt = ScalarFormatter(useOffset=False)
        fmt.set_scientific(False)
        ax_p.yaxis.set_major_formatter(fmt)
        low = float(hug.pressure_pa.min()) - 0.03 * span_pa
        ax_p.set_ylim(low, low + 1.06 * span_pa)
        ax_m.set_ylim(0, 1.06 * mic_top)
        ax_p.set_title(f"{hug.instructed.value} ({hug.hug_id}, robot: {hug.response})", fontsize=9)
        for seg in hug.truth:
            ax_truth.axvspan(seg.start_s, seg.end_s, color=COLORS[seg.action.value], lw=0)
        ax_truth.set_xlim(hug.t[0], hug.t[-1])
        ax_truth.set_yticks([])
        ax_truth.set_xlabel("time (s)", fontsize=8)
        ax_truth.tick_params(labelsize=7)
        if col == 0:
            ax_p.set_ylabel("pressure (Pa)", fontsize=8)
            ax_m.set_ylabel("mic peak-to-peak (counts)", fontsize=8)
            ax_truth.set_ylabel("truth", fontsize=8, rotation=0, ha="right", va="center")
    legend = [Patch(color=COLORS[k], label=k) for k in COLORS if k != "idle"]
    fig.legend(handles=legend, loc="lower center", ncol=len(legend), fontsize=8, frameon=False)
    fig.suptitle(title or chosen[0].user_id, fontsize=11)
    fig.tight_layout(rect=(0, 0.04, 1, 0.97))
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_corpus_figures(
    source: Corpus | Path | str | None,
    out_dir: Path | str,
    user_ids: Sequence[str] = DEFAULT_USERS,
) -> list[Path]:
    """Draw one figure per user from a corpus (in memory, on disk, or seed 0 if None)."""
    if source is None:
        needed = max(int(u[1:]) for u in user_ids)
        corpus = generate_corpus(users=needed, hugs=16, seed=0)
    elif isinstance(source, Corpus):
        corpus = source
    else:
        corpus = read_corpus(source)
    out = []
    for uid in user_ids:
        user = corpus.user(uid)
        style = user.person.style.value
        title = f"{uid} ({style}, strength {user.person.strength:.2f}): " + ", ".join(
            f"{a.value}" for a in (Action.HOLD, Action.RUB, Action.PAT, Action.SQUEEZE)
        )
        path = Path(out_dir) / f"touch_{uid.lower()}_{style}.png"
        out.append(plot_user(corpus.hugs_of(uid), path, title))
    return out


if __name__ == "__main__":
    for written in plot_corpus_figures(None, sys.argv[1] if len(sys.argv) > 1 else "docs/figures"):
        print(written)
