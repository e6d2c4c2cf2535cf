"""Calibrating the simulated corpus to the paper's published accuracy, in the open.

The touch model's ``overlap`` knob sets how much the gestures' signatures overlap between
classes and people. This sweep generates the 32 x 16 corpus at several settings and runs the
paper's pipeline on each (random 70/20/10 split of segments, random forest, W = 50, O = 37,
T = 0.75), next to the user-independent split. Choosing the setting whose paper-protocol test
accuracy is nearest the paper's 88 % calibrates a simulator to one published figure: it says
nothing about how real people touch.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from services.perception.dataset import find_hug
from services.perception.recordings import read_recordings
from services.perception.training import (
    PAPER_CHOICE,
    Config,
    FeatureCache,
    choose_paper,
    run_protocol,
)
from sim.touch.corpus import write_corpus
from sim.touch.person import Variability


@dataclass(frozen=True)
class CalibrationPoint:
    overlap: float
    paper_accuracy: float
    user_accuracy: float


def sweep(
    overlaps: Sequence[float], users: int = 32, hugs: int = 16, seed: int = 0, trees: int = 50
) -> list[CalibrationPoint]:
    points = []
    for overlap in overlaps:
        variability = dataclasses.replace(Variability(), overlap=overlap)
        with tempfile.TemporaryDirectory() as tmp:
            root = write_corpus(
                Path(tmp) / "c", users=users, hugs=hugs, seed=seed, variability=variability
            )
            recs = list(read_recordings(root).recordings)
        cache = FeatureCache(recs, [find_hug(r) for r in recs])
        config = [Config(*PAPER_CHOICE)]
        paper = run_protocol("paper", cache, config, choose_paper, trees, seed)
        by_user = run_protocol("users", cache, config, choose_paper, trees, seed)
        points.append(CalibrationPoint(overlap, paper.test_accuracy, by_user.test_accuracy))
    return points


def nearest(points: Sequence[CalibrationPoint], target: float = 0.88) -> CalibrationPoint:
    return min(points, key=lambda p: abs(p.paper_accuracy - target))


def table(points: Sequence[CalibrationPoint]) -> str:
    rows = ["| overlap | paper protocol | user-independent |", "|---|---|---|"]
    rows += [
        f"| {p.overlap:.2f} | {p.paper_accuracy:.1%} | {p.user_accuracy:.1%} |" for p in points
    ]
    return "\n".join(rows)


def run_sweep(overlaps: Sequence[float], seed: int) -> int:
    points = sweep(overlaps, seed=seed)
    print(table(points))
    best = nearest(points)
    print(
        f"nearest the paper's 88 %: overlap = {best.overlap:.2f} "
        f"({best.paper_accuracy:.1%} paper protocol, {best.user_accuracy:.1%} by user)"
    )
    return 0


DEFAULT_OVERLAPS = tuple(float(x) for x in np.round(np.arange(0.2, 0.81, 0.1), 2))
