"""The studies' participants and hug plans (sim/study/people.py): pure, no robot."""

from __future__ import annotations

import numpy as np
import pytest

from sim.study.people import (
    OPERATOR_REACTION_S,
    elicitation_people,
    elicitation_plans,
    operator_times,
    validation_people,
    validation_plans,
)
from sim.touch.corpus import study_plan
from sim.touch.labels import Action

pytestmark = pytest.mark.unit


def test_validation_plans_have_the_three_phases_in_latin_square_order() -> None:
    people = validation_people(4, seed=0)
    orders = []
    for u, person in enumerate(people):
        plans = validation_plans(person, 0, u)
        phases = [p.phase for p in plans]
        assert [p.number for p in plans] == list(range(1, len(plans) + 1))
        assert phases == sorted(phases)
        assert phases.count(1) >= 2 and phases.count(3) == 2 and phases.count(2) == 4
        instructed = [p.instructed for p in plans if p.phase == 2]
        assert sorted(instructed) == ["hold", "pat", "rub", "squeeze"]
        assert all(p.instructed == "natural" for p in plans if p.phase != 2)
        assert all(p.script.robot == () for p in plans)
        orders.append(tuple(instructed))
    # every gesture in every position once over four participants
    for position in range(4):
        assert sorted(order[position] for order in orders) == ["hold", "pat", "rub", "squeeze"]


def test_people_are_seeded() -> None:
    a, b = validation_people(3, seed=5), validation_people(3, seed=5)
    assert [p.height_m for p in a] == [p.height_m for p in b]
    assert [p.height_m for p in a] != [p.height_m for p in validation_people(3, seed=6)]
    assert all(1.45 <= p.height_m <= 1.95 for p in validation_people(40, seed=1))


def test_elicitation_people_follow_the_study_plan() -> None:
    for u, (person, plan) in enumerate(elicitation_people(5, seed=0)):
        assert [(a, r) for a, r in plan] == study_plan(u)
        plans = elicitation_plans(person, plan, 0, u)
        assert [(p.instructed, p.response) for p in plans] == [(a.value, r) for a, r in plan]
        assert [p.number for p in plans] == list(range(1, 17))
        for p in plans:
            assert (p.operator_at == ()) == (p.response == "hold")


def test_operator_reacts_after_each_bout_of_the_instructed_gesture() -> None:
    person, plan = elicitation_people(1, seed=0)[0]
    plans = elicitation_plans(person, plan, 0, 0)
    rub = next(p for p in plans if p.instructed == "rub" and p.response != "hold")
    starts = []
    inside = False
    for seg in rub.script.timeline():
        member = seg.action in (Action.RUB, Action.SQUEEZE_RUB)
        if member and not inside:
            starts.append(seg.start_s)
        inside = member
    assert len(rub.operator_at) == len(starts) >= 1
    lo, hi = OPERATOR_REACTION_S
    for start, at in zip(starts, rub.operator_at, strict=True):
        assert lo <= at - start <= hi


def test_operator_reacts_to_a_hold_during_the_hold_after_the_baseline() -> None:
    person, _ = elicitation_people(1, seed=0)[0]
    plans = elicitation_plans(person, [(Action.HOLD, "rub")] * 3, 0, 0)
    for p in plans:
        touched = [s for s in p.script.timeline() if s.action.has_contact]
        times = operator_times(p.script, Action.HOLD, np.random.default_rng(1))
        assert 1 <= len(times) <= 2
        assert all(touched[0].start_s + 4.0 <= t <= touched[-1].end_s - 3.0 for t in times)
