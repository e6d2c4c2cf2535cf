"""Measurable statistics of traces: what the tests assert and the docs tabulate.

Baselines follow the paper: the median of the first 150 pressure and microphone samples
after hug start (the first sample with hands on), subtracted from each segment.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.touch.labels import Label

BASELINE_SAMPLES = 150
MIN_RUN_SAMPLES = 20


@dataclass(frozen=True)
class RunStats:
    """One contiguous run of a truth label, baseline-subtracted."""

    label: Label
    start: int
    end: int
    pressure_mean: float
    pressure_std: float
    pressure_peak: float
    mic_mean: float
    mic_p95: float


def baseline(
    pressure_pa: NDArray[np.float64], mic: NDArray[np.int16], contact: NDArray[np.bool_]
) -> tuple[float, float]:
    """Median pressure and mic of the first 150 samples after hug start."""
    on = np.flatnonzero(contact)
    start = int(on[0]) if len(on) else 0
    stop = start + BASELINE_SAMPLES
    return float(np.median(pressure_pa[start:stop])), float(np.median(mic[start:stop]))


def label_runs(label: NDArray[np.int8]) -> list[tuple[Label, int, int]]:
    """(label, first index, end index) of each maximal run of one label."""
    if len(label) == 0:
        return []
    cuts = np.flatnonzero(np.diff(label)) + 1
    starts = np.concatenate(([0], cuts))
    ends = np.concatenate((cuts, [len(label)]))
    return [(Label(int(label[a])), int(a), int(b)) for a, b in zip(starts, ends, strict=True)]


def run_stats(
    pressure_pa: NDArray[np.float64],
    mic: NDArray[np.int16],
    label: NDArray[np.int8],
    contact: NDArray[np.bool_],
) -> list[RunStats]:
    """Statistics of every run of at least 20 samples inside the hug."""
    p0, m0 = baseline(pressure_pa, mic, contact)
    out: list[RunStats] = []
    for lab, a, b in label_runs(label):
        if lab is Label.NONE or b - a < MIN_RUN_SAMPLES:
            continue
        p = pressure_pa[a:b] - p0
        m = mic[a:b].astype(np.float64) - m0
        out.append(
            RunStats(
                label=lab,
                start=a,
                end=b,
                pressure_mean=float(p.mean()),
                pressure_std=float(p.std()),
                pressure_peak=float(p.max()),
                mic_mean=float(m.mean()),
                mic_p95=float(np.percentile(m, 95)),
            )
        )
    return out


def mean_by_label(runs: Iterable[RunStats], field: str) -> dict[Label, float]:
    """Mean of one `RunStats` field per label, weighted by run length."""
    sums: dict[Label, float] = {}
    weights: dict[Label, float] = {}
    for r in runs:
        w = r.end - r.start
        sums[r.label] = sums.get(r.label, 0.0) + w * float(getattr(r, field))
        weights[r.label] = weights.get(r.label, 0.0) + w
    return {lab: sums[lab] / weights[lab] for lab in sums}


SPREAD_COLUMNS: tuple[tuple[str, Label, str], ...] = (
    ("hold mic", Label.HOLD, "mic_mean"),
    ("rub dp", Label.RUB, "pressure_mean"),
    ("rub sd p", Label.RUB, "pressure_std"),
    ("rub mic", Label.RUB, "mic_mean"),
    ("pat sd p", Label.PAT, "pressure_std"),
    ("pat mic", Label.PAT, "mic_mean"),
    ("pat mic p95", Label.PAT, "mic_p95"),
    ("squeeze dp", Label.SQUEEZE, "pressure_mean"),
    ("squeeze mic", Label.SQUEEZE, "mic_mean"),
)


def spread_table(per_user: Sequence[tuple[str, str, list[RunStats]]]) -> str:
    """Markdown table, one row per (user, style), of the statistics that tell gestures apart."""
    head = "| user | style | " + " | ".join(c[0] for c in SPREAD_COLUMNS) + " |"
    rule = "|---|---|" + "---:|" * len(SPREAD_COLUMNS)
    rows = [head, rule]
    for user, style, runs in per_user:
        cells = []
        for _, lab, field in SPREAD_COLUMNS:
            value = mean_by_label(runs, field).get(lab)
            cells.append("-" if value is None else f"{value:.0f}")
        rows.append(f"| {user} | {style} | " + " | ".join(cells) + " |")
    return "\n".join(rows)
