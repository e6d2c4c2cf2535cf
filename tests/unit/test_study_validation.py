"""The validation study's figures and report (sim/study/validation.py, metrics.py, report.py).

One simulated user, one natural and one instructed hug, played twice with the same seed
(about 30 s on this machine): the same numbers twice, a report with the paper's beside ours.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from services.perception.classify import load_classifier
from services.perception.scoring import scores
from sim.study.cli import paragraph
from sim.study.metrics import Answer, HugFacts
from sim.study.people import HugPlan
from sim.study.report import FIGURES, write_report
from sim.study.validation import accuracy, onsets, run_validation, summarize

# a trained model and minutes of simulated hugs
pytestmark = [pytest.mark.robot, pytest.mark.timeout(300)]


def _two(plans: list[HugPlan]) -> list[HugPlan]:
    natural = next(p for p in plans if p.phase == 1)
    squeeze = next(p for p in plans if p.instructed == "squeeze")
    return [natural, squeeze]


@pytest.fixture(scope="module")
def summaries(gesture_model: Path) -> list[dict[str, Any]]:
    classifier = load_classifier(str(gesture_model))
    runs = [run_validation(1, 3, classifier, "test.onnx", select=_two) for _ in range(2)]
    return [summarize(r) for r in runs]


def test_same_seed_same_numbers(summaries: list[dict[str, Any]]) -> None:
    first, second = summaries
    assert json.dumps(first, sort_keys=True) == json.dumps(second, sort_keys=True)
    assert first["hugs"] == 2
    assert first["phases"]["1"]["hugs"] == 1 and first["phases"]["2"]["hugs"] == 1


def test_the_summary_measures_the_hugs(summaries: list[dict[str, Any]]) -> None:
    s = summaries[0]
    (user,) = s["accuracy"]["per_user"]
    assert user["detections"] > 20
    assert 0.0 < user["lenient_pct"] <= 100.0
    assert 0.0 <= user["strict_balanced_pct"] <= 100.0
    assert s["accuracy"]["lenient_always_hold_pct"] == 100.0
    assert sum(s["releases"]["reasons"].values()) == 2
    assert s["releases"]["outcomes"] == {"done": 2}
    for row in s["responses"]["full_row"].values():
        assert sum(row["counts"].values()) == row["n"]
        assert abs(sum(row["eq3"].values()) - 1.0) < 1e-9
    assert s["phases"]["2"]["duration_s"]["n"] == 1
    assert s["paper"]["accuracy_mean_pct"] == 85.9


def test_the_report_is_written(summaries: list[dict[str, Any]], tmp_path: Path) -> None:
    paths = write_report(summaries[0], tmp_path)
    assert {p.name for p in paths} == {"report.md", "report.json", *FIGURES.values()}
    assert all(p.stat().st_size > 0 for p in paths)
    text = (tmp_path / "report.md").read_text()
    assert "85.9 ± 12.5 %" in text and "22.7 ± 12.6" in text
    for figure in FIGURES.values():
        assert f"({figure})" in text
    assert json.loads((tmp_path / "report.json").read_text()) == json.loads(
        json.dumps(summaries[0])
    )
    assert "Validation study, 1 simulated users" in paragraph(summaries[0], 10.0)


def _facts(user: str, detections: tuple[str, ...], instructed: str = "rub") -> HugFacts:
    return HugFacts(
        user_id=user,
        number=1,
        phase=2,
        instructed=instructed,
        leans_back=False,
        outcome="done",
        start=0.0,
        end=10.0,
        closed_at=0.0,
        released_at=10.0,
        detections=detections,
        strict=scores([("rub", "rub")] * 8 + [("hold", "rub")] * 8),
        true_bouts=1,
        detected_bouts=1,
        decisions=(),
        answers=(
            Answer("rub", 1.0, 1.5, "pat", 1.6),
            Answer("rub", 5.0, 5.4, "hold", None),
            Answer("rub", 8.0, None, None, None),
        ),
        release="hands off",
        wish_to_free_s=1.0,
    )


def test_lenient_counts_the_instructed_gesture_or_hold_and_strict_does_not() -> None:
    a = accuracy([_facts("P01", ("hold", "rub", "pat", "squeeze")), _facts("P02", ("rub",) * 4)])
    lenient = {r["user_id"]: r["lenient_pct"] for r in a["per_user"]}
    assert lenient == {"P01": 50.0, "P02": 100.0}
    strict = {r["user_id"]: r["strict_balanced_pct"] for r in a["per_user"]}
    assert strict == {"P01": 50.0, "P02": 50.0}  # rub recall 1, hold recall 0
    assert a["lenient"]["mean"] == 75.0
    assert a["lenient_users_above_86"] == 1


def test_onset_to_answer_counts_motion_holds_and_misses() -> None:
    rub = onsets([_facts("P01", ())])["rub"]
    assert (rub["bouts"], rub["drawn"], rub["answered_by_motion"]) == (3, 2, 1)
    assert (rub["answered_hold"], rub["no_draw"]) == (1, 1)
    assert rub["onset_to_arms_s"]["median"] == pytest.approx(0.6)
