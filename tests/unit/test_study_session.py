"""The lockstep robot and one participant's session (sim/study/lockstep.py, session.py).

Real cores, real MuJoCo arms, a small trained model: two or three hugs of simulated time,
about ten seconds each on this machine.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from services.behavior import core
from services.perception.classify import Classifier, load_classifier
from sim.study.lockstep import LockstepRobot
from sim.study.metrics import session_facts
from sim.study.people import HugPlan, validation_people, validation_plans
from sim.study.session import RESTING_PA, Session, SessionRun

# a trained model and minutes of simulated hugs
pytestmark = [pytest.mark.robot, pytest.mark.timeout(300)]


@pytest.fixture(scope="module")
def classifier(gesture_model: Path) -> Classifier:
    return load_classifier(str(gesture_model))


def _session(classifier: Classifier, plans: list[HugPlan], seed: int = 0) -> Session:
    person = validation_people(1, seed)[0]
    robot = LockstepRobot(classifier, seed=seed, t0=1000.0)
    return SessionRun(person, plans, robot, seed, 0).run()


@pytest.fixture(scope="module")
def two_hugs(classifier: Classifier) -> Session:
    """A natural hug let go of, then an instructed rub ended by leaning back."""
    person = validation_people(1, 0)[0]
    plans = validation_plans(person, 0, 0)
    natural = replace(plans[0], leans_back=False)
    rub = replace(next(p for p in plans if p.instructed == "rub"), leans_back=True)
    return _session(classifier, [natural, rub])


def test_each_hug_is_invited_closed_and_released_by_its_way_out(two_hugs: Session) -> None:
    first, second = two_hugs.outcomes
    assert [h.outcome for h in (first, second)] == ["done", "done"]
    for hug in (first, second):
        assert hug.invited_at is not None and hug.closed_at is not None
        assert hug.invited_at < hug.closed_at < (hug.released_at or 0.0)
        assert hug.wish_at is not None and hug.free_at is not None
        assert 0.0 <= hug.free_at - hug.wish_at < 5.0
    facts = session_facts(two_hugs, two_hugs.robot.pipeline.span_s)
    assert [f.release for f in facts] == ["hands off", "lean back"]
    assert second.lean_at is not None and second.released_at is not None
    assert second.released_at < (second.hands_off_at or 0.0)  # let go before the hands left
    kinds = [r.kind for r in two_hugs.robot.journal.arms]
    assert kinds.count("closed") == 2
    torque = [r for r in two_hugs.robot.journal.arms if r.detail.get("reason") == "torque"]
    assert len(torque) == 1 and torque[0].t >= second.lean_at


def test_the_robot_feels_and_answers_the_hug(two_hugs: Session) -> None:
    j = two_hugs.robot.journal
    phases = [s.state for s in j.states]
    assert core.Phase.HUGGING in phases
    assert [on for _, on, taken in j.contacts if not taken] == [True, False, True, False]
    assert j.windows and j.decisions
    facts = session_facts(two_hugs, two_hugs.robot.pipeline.span_s)
    rub = facts[1]
    assert rub.instructed == "rub" and rub.detections
    assert "rub" in rub.detections
    assert rub.strict.total > 0 and rub.true_bouts >= 1
    answered = [a for a in rub.answers if a.started is not None]
    assert answered and all(a.delay_s is not None and a.delay_s > 0 for a in answered)
    assert {d.mode for d in rub.decisions} <= {"discrete", "modal", "layered", "proactive"}


def test_the_chest_log_carries_the_truth_on_the_resting_chamber(two_hugs: Session) -> None:
    chest = two_hugs.chest
    assert len(chest.t) == len(chest.truth) == len(chest.pressure_pa) == len(chest.hug)
    idle = [p for p, truth in zip(chest.pressure_pa, chest.truth, strict=True) if truth == "none"]
    assert abs(sorted(idle)[len(idle) // 2] - RESTING_PA) < 3.0
    assert {"hold", "rub"} <= set(chest.truth)
    assert set(chest.hug) == {0, 1, 2}
    steps = [b - a for a, b in zip(chest.t, chest.t[1:], strict=False)]
    assert min(steps) > 0.02 and max(steps) < 0.0235  # the board's 45 Hz


def test_same_seed_same_session(classifier: Classifier, two_hugs: Session) -> None:
    person = validation_people(1, 0)[0]
    natural = replace(validation_plans(person, 0, 0)[0], leans_back=False)
    again = _session(classifier, [natural])
    first = two_hugs.robot.journal
    mine = again.robot.journal
    end = again.outcomes[0].left_at or 0.0
    assert [(d.t, d.chosen) for d in mine.decisions] == [
        (d.t, d.chosen) for d in first.decisions if d.t <= end
    ]
    assert again.chest.pressure_pa == two_hugs.chest.pressure_pa[: len(again.chest.pressure_pa)]
