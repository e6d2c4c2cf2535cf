"""Every shipped scenario (scenarios/*.toml) in lockstep: the world's own story against the
services' cores on one simulated clock, vision's whole core on rendered depth frames, and the
live run's checks (sim/study/scenarios.py). One ``play`` of the whole folder, as
``huggiebot sim --scenario scenarios/`` plays it in one robot start, is shared by the cases;
each case fails with its checks (expected, got), the figures and the story's log.

That the verdicts can fail: with v3.0's rules (``paper_mode`` in vision and behavior) a
visitor 30° off the camera's axis stands outside the 1 m wide region v3.0 attends to, is
never invited and so never hugged (docs/vision.md's consent sweep: 0 of 15 at 30°).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from common.cli import main
from services.perception.classify import Classifier, load_classifier
from sim.scenario import load, load_all
from sim.scenario.outcome import Verdict
from sim.study.scenarios import ScenariosRun, play

FOLDER = Path(__file__).parents[2] / "scenarios"
SPECS = load_all(FOLDER)
OFF_AXIS = FOLDER / "08_off_axis_30deg.toml"
pytestmark = [pytest.mark.robot, pytest.mark.timeout(1800)]


@pytest.fixture(scope="module")
def classifier(gesture_model: Path) -> Classifier:
    return load_classifier(str(gesture_model))


@pytest.fixture(scope="module")
def run(classifier: Classifier) -> ScenariosRun:
    return play(SPECS, classifier, seed=0)


def told(verdict: Verdict, run: ScenariosRun) -> str:
    """The verdict's checks and figures, and the story's log of that scenario."""
    log = list(run.story_log)
    begun = [i for i, line in enumerate(log) if f"scenario {verdict.name!r} begins" in line]
    story = log[begun[0] : begun[0] + 40] if begun else log[-40:]
    return "\n".join([*verdict.lines(), f"figures: {verdict.figures}", "story:", *story])


def test_every_scenario_gets_a_verdict_in_file_order(run: ScenariosRun) -> None:
    assert [v.name for v in run.verdicts] == [s.name for s in SPECS]
    assert run.simulated_s > 0


@pytest.mark.parametrize("name", [s.name for s in SPECS])
def test_scenario_meets_its_expectation_in_lockstep(run: ScenariosRun, name: str) -> None:
    (verdict,) = [v for v in run.verdicts if v.name == name]
    assert verdict.passed, told(verdict, run)


def test_with_v3_rules_the_off_axis_visitor_is_never_hugged(classifier: Classifier) -> None:
    done = play((load(OFF_AXIS),), classifier, seed=0, paper_mode=True)
    (verdict,) = done.verdicts
    failed = {c.what for c in verdict.checks if not c.ok}
    assert "hugged" in failed, told(verdict, done)
    assert not verdict.passed


def test_the_command_tells_each_verdict_and_exits_as_the_live_run(
    gesture_model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    summary = tmp_path / "summary.json"
    walks_away = FOLDER / "04_walks_away.toml"
    argv = ["study", "scenarios", str(walks_away), "--model", str(gesture_model)]
    assert main([*argv, "--summary", str(summary)]) == 0
    out = capsys.readouterr().out
    assert "scenario walks away: PASS (" in out
    assert "== scenarios: 1 of 1 as expected; in lockstep" in out
    assert json.loads(summary.read_text())["scenarios"][0]["passed"] is True
    assert main([*argv, "--paper-mode"]) == 1  # v3.0 embraces someone turning away
    assert "FAIL embraced: expected no embrace, got 1 embrace(s)" in capsys.readouterr().out
    assert main(["study", "scenarios", str(tmp_path), "--model", str(gesture_model)]) == 2
