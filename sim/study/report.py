"""The validation study's report: ``report.md``, ``report.json`` and the figures (PNG).

Everything is drawn from ``validation.summarize``'s numbers, so the Markdown, the JSON and
the figures say the same thing. matplotlib is imported inside the figure functions (Agg).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from services.behavior import eq3

FIGURES = {
    "accuracy": "accuracy_per_user.png",
    "phases": "phases.png",
    "responses": "responses.png",
    "releases": "releases.png",
    "onsets": "onset_to_answer.png",
}


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{x:.1f} %"


def _num(x: float | None, unit: str = "", digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}{unit}"


def _ms(stats: dict[str, Any]) -> str:
    """mean ± SD (n)"""
    if not stats["n"]:
        return "–"
    return f"{stats['mean']:.2f} ± {stats['sd']:.2f} (n = {stats['n']})"


def write_report(summary: dict[str, Any], out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    json_path = out / "report.json"
    json_path.write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    figures = draw_figures(summary, out)
    md_path = out / "report.md"
    md_path.write_text(markdown(summary))
    return [md_path, json_path, *figures]


# --------------------------------------------------------------------------------- markdown
def markdown(s: dict[str, Any]) -> str:
    lines = [
        "# Validation study in simulation",
        "",
        f"`huggiebot study validation --users {s['users']} --seed {s['seed']}`: "
        f"{s['users']} simulated participants, {s['hugs']} hugs, the autonomous robot in "
        f"lockstep (the services' cores on one simulated clock, docs/study.md), gesture model "
        f"`{s['model']}` (pipeline {s['pipeline']}). {s['simulated_s']:.0f} s of message time. "
        "The paper's figures are from real people and a real robot; ours are from the touch "
        "model's simulated people: they say what the software does with them, nothing about "
        "people.",
        "",
        *_accuracy_md(s),
        *_phases_md(s),
        *_responses_md(s),
        *_releases_md(s),
        *_onsets_md(s),
    ]
    return "\n".join(lines) + "\n"


def _accuracy_md(s: dict[str, Any]) -> list[str]:
    a = s["accuracy"]
    paper = s["paper"]
    lenient, strict = a["lenient"], a["strict"]
    lines = [
        "## Detection accuracy (phase 2)",
        "",
        f"![per-user accuracy]({FIGURES['accuracy']})",
        "",
        "**Lenient** is the paper's measure: per user, the detections of the instructed "
        "gesture or of hold over all detections between hug start and end. A classifier that "
        f"always says hold scores {a['lenient_always_hold_pct']:.0f} % on it. **Strict** is "
        "the per-window balanced accuracy against the true per-sample labels "
        "(services/perception/scoring.py: a window counts for the class covering ≥ 75 % of "
        "it, recall averaged over the classes with ≥ 8 windows); always-hold scores 1/k on it.",
        "",
        "| | ours | paper |",
        "|---|---|---|",
        f"| lenient, mean ± SD over users | {_num(lenient['mean'], ' %', 1)} ± "
        f"{_num(lenient['sd'], ' %', 1)} | {paper['accuracy_mean_pct']} ± "
        f"{paper['accuracy_sd_pct']} % |",
        f"| users above 86 % (lenient) | {a['lenient_users_above_86']} of {lenient['n']} | "
        f"{paper['users_above_86_pct']} of 16 |",
        f"| strict balanced accuracy, mean ± SD over users | {_num(strict['mean'], ' %', 1)} ± "
        f"{_num(strict['sd'], ' %', 1)} | not published |",
        f"| strict, all phase-2 windows pooled | "
        f"{_pct(100 * a['strict_phase2_windows']['balanced_accuracy'])} (always hold: "
        f"{_pct(100 * a['strict_phase2_always_hold']['balanced_accuracy'])}) | – |",
        f"| strict, every phase pooled | "
        f"{_pct(100 * a['strict_all_phases_windows']['balanced_accuracy'])} | – |",
        "",
        "| user | detections | lenient | strict (balanced) | strict, always hold "
        "| classes scored |",
        "|---|---|---|---|---|---|",
    ]
    for r in a["per_user"]:
        lines.append(
            f"| {r['user_id']} | {r['detections']} | {_pct(r['lenient_pct'])} | "
            f"{_pct(r['strict_balanced_pct'])} | {_pct(r['strict_always_hold_pct'])} | "
            f"{', '.join(r['strict_classes'])} |"
        )
    recall = a["strict_phase2_windows"]["recall"]
    lines += [
        "",
        "Phase-2 per-class recall (pooled windows): "
        + ", ".join(f"{c} {100 * v:.1f} %" for c, v in recall.items())
        + ".",
        "",
    ]
    return lines


def _phases_md(s: dict[str, Any]) -> list[str]:
    p, paper = s["phases"], s["paper"]
    lines = [
        "## Hugs per phase",
        "",
        f"![hug lengths and gestures]({FIGURES['phases']})",
        "",
        "Hug length is perception's: pressure rising from its resting value to falling back. "
        "Active gestures per hug: the true bouts of rub, pat or squeeze (≥ 0.3 s), and the "
        "runs of one non-hold label in the detections.",
        "",
        "| phase | hugs | length, s (ours) | length, s (paper) | true gestures / hug | "
        "detected gestures / hug | paper gestures / hug |",
        "|---|---|---|---|---|---|---|",
    ]
    for phase in ("1", "2", "3"):
        row = p[phase]
        length = paper["hug_length_s"].get(phase)
        gestures = paper["gestures_per_hug"].get(phase)
        lines.append(
            f"| {phase} | {row['hugs']} | {_ms(row['duration_s'])} | "
            f"{f'{length[0]} ± {length[1]}' if length else '–'} | "
            f"{_ms(row['true_gestures_per_hug'])} | {_ms(row['detected_gestures_per_hug'])} | "
            f"{f'{gestures[0]} ± {gestures[1]}' if gestures else '–'} |"
        )
    return [*lines, ""]


def _responses_md(s: dict[str, Any]) -> list[str]:
    r = s["responses"]
    lines = [
        "## The robot's responses against Eq. 3",
        "",
        f"![responses]({FIGURES['responses']})",
        "",
        "Every draw of the behavior (services/behavior/eq3.py), by the detected action that "
        "triggered it: the share of each answer (count) beside Eq. 3's probability. Full-row "
        "draws are the discrete (rub, pat), modal (squeeze) and proactive (hold) ones; "
        "layered draws (a rub or pat while squeezing) exclude squeeze. Modes: "
        + ", ".join(f"{k} {v}" for k, v in sorted(r["modes"].items()))
        + ".",
        "",
    ]
    for group, title in (("full_row", "Full-row draws"), ("layered", "Layered draws")):
        rows = r[group]
        if not rows:
            continue
        lines += [
            f"**{title}**",
            "",
            "| detected | n | " + " | ".join(eq3.GESTURES) + " |",
            "|---|---|" + "---|" * len(eq3.GESTURES),
        ]
        for action, row in rows.items():
            cells = [
                f"{100 * row['share'][g]:.0f} % ({row['counts'][g]}) vs {100 * row['eq3'][g]:.0f} %"
                for g in eq3.GESTURES
            ]
            lines.append(f"| {action} | {row['n']} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def _releases_md(s: dict[str, Any]) -> list[str]:
    r = s["releases"]
    lines = [
        "## Releases",
        "",
        f"![releases]({FIGURES['releases']})",
        "",
        "Why the robot let go (the behavior's reason), and the time from the participant's "
        "wish to be let go (hands off the back, or the start of a lean-back, whichever first) "
        "to the moment no arm touched them (the arm simulator's contacts).",
        "",
        "| reason | hugs | wish → free, median | p90 | max |",
        "|---|---|---|---|---|",
    ]
    for reason, n in sorted(r["reasons"].items(), key=lambda kv: -kv[1]):
        t = r["wish_to_free_s"][reason]
        lines.append(
            f"| {reason} | {n} | {_num(t['median'], ' s')} | {_num(t['p90'], ' s')} | "
            f"{_num(t['max'], ' s')} |"
        )
    every = r["all_wish_to_free_s"]
    lines += [
        "",
        f"All hugs: wish → free median {_num(every['median'], ' s')}, p90 "
        f"{_num(every['p90'], ' s')}, max {_num(every['max'], ' s')}; held more than 1 s "
        f"after the wish: {r['held_over_1s_after_wish']}; no wish → free time (the robot let "
        f"go before the wish, or never freed them): {r['no_wish_to_free']}. By what the "
        "participant meant to do: who lean back: "
        + ", ".join(f"{k} {v}" for k, v in sorted(r["by_intent"]["leans_back"].items()))
        + "; who let go: "
        + ", ".join(f"{k} {v}" for k, v in sorted(r["by_intent"]["lets_go"].items()))
        + ". Hug outcomes: "
        + ", ".join(f"{k} {v}" for k, v in sorted(r["outcomes"].items()))
        + ".",
        "",
    ]
    return lines


def _onsets_md(s: dict[str, Any]) -> list[str]:
    lines = [
        "## Gesture onset → the arms start the answer",
        "",
        f"![onset to answer]({FIGURES['onsets']})",
        "",
        "From a true gesture bout's first sample to the arm controller's `gesture_started` of "
        "the answer the behavior drew for a detection of that gesture (message time: the "
        "lockstep has no bus latency). A bout gets no draw when its detection fell in the "
        "2.5 s ignore window of an earlier answer, came while squeezing, or was missed.",
        "",
        "| gesture | bouts | drawn | answered by motion | drawn hold | no draw | "
        "onset → arms, median | p90 | onset → draw, median |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for gesture, o in s["onsets"].items():
        arms, draw = o["onset_to_arms_s"], o["onset_to_draw_s"]
        lines.append(
            f"| {gesture} | {o['bouts']} | {o['drawn']} | {o['answered_by_motion']} | "
            f"{o['answered_hold']} | {o['no_draw']} | {_num(arms['median'], ' s')} | "
            f"{_num(arms['p90'], ' s')} | {_num(draw['median'], ' s')} |"
        )
    return [*lines, ""]


# --------------------------------------------------------------------------------- figures
def draw_figures(s: dict[str, Any], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = [
        _accuracy_fig(plt, s, out / FIGURES["accuracy"]),
        _phases_fig(plt, s, out / FIGURES["phases"]),
        _responses_fig(plt, s, out / FIGURES["responses"]),
        _releases_fig(plt, s, out / FIGURES["releases"]),
        _onsets_fig(plt, s, out / FIGURES["onsets"]),
    ]
    return paths


def _save(plt: Any, fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)
    return path


def _accuracy_fig(plt: Any, s: dict[str, Any], path: Path) -> Path:
    rows = s["accuracy"]["per_user"]
    users = [r["user_id"] for r in rows]
    lenient = [r["lenient_pct"] or 0.0 for r in rows]
    strict = [r["strict_balanced_pct"] or 0.0 for r in rows]
    x = list(range(len(users)))
    fig, ax = plt.subplots(figsize=(10, 4))
    ax.bar([i - 0.2 for i in x], lenient, 0.4, label="lenient (paper's measure)")
    ax.bar([i + 0.2 for i in x], strict, 0.4, label="strict (balanced, per window)")
    paper = s["paper"]["accuracy_mean_pct"]
    ax.axhline(paper, color="k", linestyle="--", linewidth=1, label=f"paper mean {paper} %")
    ax.axhline(100.0, color="grey", linestyle=":", linewidth=1, label="always hold, lenient")
    ax.set_xticks(x, users, rotation=45)
    ax.set_ylim(0, 105)
    ax.set_ylabel("phase-2 detection accuracy, %")
    ax.set_title("Per-user detection accuracy, validation study (simulated)")
    ax.legend(loc="lower left", fontsize=8)
    return _save(plt, fig, path)


def _phases_fig(plt: Any, s: dict[str, Any], path: Path) -> Path:
    p, paper = s["phases"], s["paper"]
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    phases = ["1", "2", "3"]
    x = range(len(phases))
    ours = [p[k]["duration_s"]["mean"] or 0.0 for k in phases]
    ours_sd = [p[k]["duration_s"]["sd"] or 0.0 for k in phases]
    theirs = [paper["hug_length_s"].get(k, (0.0, 0.0)) for k in phases]
    left.bar([i - 0.2 for i in x], ours, 0.4, yerr=ours_sd, capsize=3, label="ours")
    left.bar(
        [i + 0.2 for i in x],
        [t[0] for t in theirs],
        0.4,
        yerr=[t[1] for t in theirs],
        capsize=3,
        label="paper",
    )
    left.set_xticks(list(x), [f"phase {k}" for k in phases])
    left.set_ylabel("hug length, s (mean ± SD)")
    left.legend(fontsize=8)
    true = [p[k]["true_gestures_per_hug"]["mean"] or 0.0 for k in phases]
    detected = [p[k]["detected_gestures_per_hug"]["mean"] or 0.0 for k in phases]
    theirs_g = [paper["gestures_per_hug"].get(k, (0.0, 0.0))[0] for k in phases]
    right.bar([i - 0.27 for i in x], true, 0.27, label="ours, true bouts")
    right.bar(list(x), detected, 0.27, label="ours, detected")
    right.bar([i + 0.27 for i in x], theirs_g, 0.27, label="paper")
    right.set_xticks(list(x), [f"phase {k}" for k in phases])
    right.set_ylabel("active gestures per hug (mean)")
    right.legend(fontsize=8)
    return _save(plt, fig, path)


def _responses_fig(plt: Any, s: dict[str, Any], path: Path) -> Path:
    rows = s["responses"]["full_row"]
    fig, axes = plt.subplots(1, 4, figsize=(12, 3.4), sharey=True)
    for ax, action in zip(axes, eq3.GESTURES, strict=True):
        row = rows.get(action)
        x = range(len(eq3.GESTURES))
        if row is not None:
            ax.bar([i - 0.2 for i in x], [row["share"][g] for g in eq3.GESTURES], 0.4)
            ax.bar([i + 0.2 for i in x], [row["eq3"][g] for g in eq3.GESTURES], 0.4)
        ax.set_xticks(list(x), list(eq3.GESTURES), rotation=30)
        n = row["n"] if row else 0
        ax.set_title(f"detected {action} (n = {n})", fontsize=9)
    axes[0].set_ylabel("share of answers")
    axes[0].legend(["drawn (ours)", "Eq. 3"], fontsize=8)
    return _save(plt, fig, path)


def _releases_fig(plt: Any, s: dict[str, Any], path: Path) -> Path:
    r = s["releases"]
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.6))
    reasons = sorted(r["reasons"], key=lambda k: -r["reasons"][k])
    left.bar(reasons, [r["reasons"][k] for k in reasons])
    left.set_ylabel("hugs")
    left.set_title("release reason", fontsize=9)
    left.tick_params(axis="x", rotation=20)
    medians = [r["wish_to_free_s"][k]["median"] or 0.0 for k in reasons]
    p90 = [r["wish_to_free_s"][k]["p90"] or 0.0 for k in reasons]
    x = range(len(reasons))
    right.bar([i - 0.2 for i in x], medians, 0.4, label="median")
    right.bar([i + 0.2 for i in x], p90, 0.4, label="p90")
    right.set_xticks(list(x), reasons, rotation=20)
    right.set_ylabel("wish → no arm touches, s")
    right.legend(fontsize=8)
    return _save(plt, fig, path)


def _onsets_fig(plt: Any, s: dict[str, Any], path: Path) -> Path:
    o = s["onsets"]
    gestures = list(o)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    x = range(len(gestures))
    med = [o[g]["onset_to_arms_s"]["median"] or 0.0 for g in gestures]
    p90 = [o[g]["onset_to_arms_s"]["p90"] or 0.0 for g in gestures]
    ax.bar([i - 0.2 for i in x], med, 0.4, label="median")
    ax.bar([i + 0.2 for i in x], p90, 0.4, label="p90")
    ax.set_xticks(list(x), [f"{g} (n = {o[g]['answered_by_motion']})" for g in gestures])
    ax.set_ylabel("true onset → arms start the answer, s")
    ax.legend(fontsize=8)
    return _save(plt, fig, path)
