"""Calibrating the simulated corpus to the paper's published accuracy, in the open.

Three knobs set how hard the corpus is: ``overlap`` (how much the gestures' signatures overlap
between classes and people), and the annotator's ``label_noise`` and ``annotation_jitter_s``.
This sweep generates the 32 x 16 corpus at several settings and runs the paper's pipeline on
each (random 70/20/10 split of segments, random forest, W = 50, O = 37, T = 0.75), next to the
user-independent split (70/20/10 of the users).

The setting is chosen on validation data only: the one whose paper-protocol accuracy on the
validation part (the 20 % of the random split the grid is chosen on) is nearest the paper's
88 %. The test parts are never looked at to choose; their figures are printed beside, for
reading, so the chosen point's test accuracy is a figure the choice did not tune. This
calibrates a simulator to one published figure: it says nothing about how real people touch.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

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
class Knobs:
    overlap: float
    label_noise: float
    annotation_jitter_s: float

    @classmethod
    def parse(cls, text: str) -> Knobs:
        """``overlap:label_noise:jitter``, e.g. ``0.3:0.10:0.35``."""
        try:
            o, n, j = (float(part) for part in text.split(":"))
        except ValueError:
            raise ValueError(f"{text!r} is not overlap:label_noise:jitter") from None
        return cls(o, n, j)


@dataclass(frozen=True)
class CalibrationPoint:
    knobs: Knobs
    paper_val_accuracy: float  # what the choice is made on
    user_val_accuracy: float  # validation users of the user split
    paper_accuracy: float  # test parts: printed, never used to choose
    user_accuracy: float


def sweep(
    points: Sequence[Knobs], users: int = 32, hugs: int = 16, seed: int = 0, trees: int = 50
) -> list[CalibrationPoint]:
    out = []
    for knobs in points:
        variability = dataclasses.replace(Variability(), **dataclasses.asdict(knobs))
        with tempfile.TemporaryDirectory() as tmp:
            root = write_corpus(
                Path(tmp) / "c", users=users, hugs=hugs, seed=seed, variability=variability
            )
            recs = list(read_recordings(root).recordings)
        cache = FeatureCache(recs, [find_hug(r) for r in recs])
        config = [Config(*PAPER_CHOICE)]
        paper = run_protocol("paper", cache, config, choose_paper, trees, seed)
        by_user = run_protocol("users", cache, config, choose_paper, trees, seed)
        out.append(
            CalibrationPoint(
                knobs,
                paper.rows[0].val_accuracy,
                by_user.rows[0].val_accuracy,
                paper.test_accuracy,
                by_user.test_accuracy,
            )
        )
    return out


def nearest(points: Sequence[CalibrationPoint], target: float = 0.88) -> CalibrationPoint:
    """The point whose paper-protocol validation accuracy is nearest ``target``."""
    return min(points, key=lambda p: abs(p.paper_val_accuracy - target))


def _knobs(k: Knobs) -> str:
    return f"{k.overlap:.2f} | {k.label_noise:.2f} | {k.annotation_jitter_s:.2f}"


def table(points: Sequence[CalibrationPoint]) -> str:
    rows = [
        "| overlap | label_noise | jitter (s) | paper protocol, validation (chosen on) | "
        "by user, validation | paper protocol, test | by user, test |",
        "|---|---|---|---|---|---|---|",
    ]
    rows += [
        f"| {_knobs(p.knobs)} | {p.paper_val_accuracy:.1%} | {p.user_val_accuracy:.1%} | "
        f"{p.paper_accuracy:.1%} | {p.user_accuracy:.1%} |"
        for p in points
    ]
    return "\n".join(rows)


def run_sweep(points: Sequence[Knobs], seed: int) -> int:
    results = sweep(points, seed=seed)
    print(table(results))
    best = nearest(results)
    print(
        f"nearest the paper's 88 % on validation: overlap | label_noise | jitter = "
        f"{_knobs(best.knobs)} ({best.paper_val_accuracy:.1%} paper protocol, validation); "
        f"its test parts, not used to choose: {best.paper_accuracy:.1%} paper protocol, "
        f"{best.user_accuracy:.1%} by user"
    )
    return 0


# the points of the calibration table in docs/perception.md
DEFAULT_POINTS = tuple(
    Knobs(*p)
    for p in (
        (0.3, 0.03, 0.15),
        (0.3, 0.08, 0.30),
        (0.3, 0.10, 0.35),
        (0.3, 0.15, 0.50),
        (0.6, 0.08, 0.30),
        (0.9, 0.03, 0.15),
    )
)
