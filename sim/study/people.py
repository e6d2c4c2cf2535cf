"""Who takes part in a study and what each of their hugs is: participants and hug plans.

A participant is a touch-model ``Person`` (how their hands press, rub, pat and squeeze the
chest) with a body (height for the camera and the arms, girth for the torso the arms close
on). A hug plan is one hug's script (sim/touch/script.py, without scripted robot motion: the
lockstep robot's own arms move) with what the study asked for, whether the person ends it by
leaning back, and, in Wizard-of-Oz hugs, when the operator reacts.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sim.touch.corpus import balanced_latin_square, corpus_users
from sim.touch.labels import INSTRUCTED_ACTIONS, Action
from sim.touch.person import Person, Variability, sample_person
from sim.touch.script import HugScript, instructed_hug_script, natural_hug_script

HEIGHT_M = (1.69, 0.10)
"""The validation study's participants (paper §5); used for the elicitation's too (its
heights are not published)."""
HEIGHT_RANGE_M = (1.45, 1.95)
LEAN_BACK_SHARE = 0.35
"""About one person in three ends a hug by leaning back (as in ``huggiebot sim``)."""
LEAN_AT = 0.6
"""A lean-back starts this far into the hug's script."""
OPERATOR_REACTION_S = (0.6, 1.4)
"""The operator's reaction after an instructed gesture starts (a human's)."""
NATURAL_HUGS = {1: (2, 3), 3: (2, 2)}
"""Validation phases 1 and 3: how many natural hugs (the paper: at least two in phase 1)."""


@dataclass(frozen=True)
class Participant:
    user_id: str
    person: Person
    height_m: float
    girth_m: float


@dataclass(frozen=True)
class HugPlan:
    phase: int
    """Validation phase 1, 2 or 3; 0 in the elicitation study."""
    instructed: str
    """The instructed action (hold, rub, pat, squeeze) or "natural"."""
    response: str
    """The operator's assigned response (elicitation), "" when the robot chooses."""
    script: HugScript
    leans_back: bool
    operator_at: tuple[float, ...] = ()
    """Script times at which the operator sends the response."""
    number: int = 0
    """The hug's place in the participant's plan, from 1."""


def _body(rng: np.random.Generator) -> tuple[float, float]:
    height = float(np.clip(rng.normal(*HEIGHT_M), *HEIGHT_RANGE_M))
    build = float(rng.uniform(0.85, 1.2))
    return height, float(np.clip(0.95 * build, 0.75, 1.25))


def validation_people(users: int, seed: int) -> list[Participant]:
    out = []
    for u in range(users):
        rng = np.random.default_rng([seed, 21, u])
        user_id = f"P{u + 1:02d}"
        person = sample_person(rng, person_id=user_id)
        out.append(Participant(user_id, person, *_body(rng)))
    return out


def elicitation_people(users: int, seed: int) -> list[tuple[Participant, list[tuple[Action, str]]]]:
    """The elicitation corpus's own people and plans (``sim.touch.corpus.corpus_users``: the
    paper's named styles, accidental combiners, Latin squares), each with a body."""
    out = []
    for u, record in enumerate(corpus_users(users, 16, seed, Variability())):
        height, girth = _body(np.random.default_rng([seed, 22, u]))
        out.append((Participant(record.user_id, record.person, height, girth), list(record.plan)))
    return out


def _lean(rng: np.random.Generator) -> bool:
    return bool(rng.random() < LEAN_BACK_SHARE)


def _without_robot(script: HugScript) -> HugScript:
    return HugScript(script.segments)


def operator_times(script: HugScript, action: Action, rng: np.random.Generator) -> list[float]:
    """When a scripted operator reacts: shortly after each bout of the instructed gesture
    starts (a combined squeeze inside a bout is the same bout); for hold, once or twice during
    the hold after the baseline."""
    timeline = script.timeline()
    if action is Action.HOLD:
        touched = [s for s in timeline if s.action.has_contact]
        if not touched:
            return []
        lo, hi = touched[0].start_s + 4.0, touched[-1].end_s - 3.0
        if hi <= lo:
            return []
        count = int(rng.integers(1, 3))
        return sorted(float(x) for x in rng.uniform(lo, hi, count))
    family = {action, {Action.RUB: Action.SQUEEZE_RUB, Action.PAT: Action.SQUEEZE_PAT}.get(action)}
    starts, inside = [], False
    for seg in timeline:
        member = seg.action in family
        if member and not inside:
            starts.append(seg.start_s)
        inside = member
    return [s + float(rng.uniform(*OPERATOR_REACTION_S)) for s in starts]


def elicitation_plans(
    participant: Participant, plan: list[tuple[Action, str]], seed: int, index: int
) -> list[HugPlan]:
    """The 16 instructed hugs of one elicitation participant, operator times included."""
    out = []
    for k, (action, response) in enumerate(plan):
        rng = np.random.default_rng([seed, 23, index, k])
        script = _without_robot(instructed_hug_script(participant.person, action, rng, "hold"))
        times = tuple(operator_times(script, action, rng)) if response != "hold" else ()
        out.append(HugPlan(0, action.value, response, script, _lean(rng), times, k + 1))
    return out


def validation_plans(participant: Participant, seed: int, index: int) -> list[HugPlan]:
    """Phase 1 natural hugs, phase 2 the four instructed gestures in Latin-square order,
    phase 3 natural hugs."""
    rng = np.random.default_rng([seed, 24, index])
    out = []
    lo, hi = NATURAL_HUGS[1]
    for _ in range(int(rng.integers(lo, hi + 1))):
        out.append(_natural(participant, rng, 1))
    for a in balanced_latin_square(4)[index % 4]:
        action = INSTRUCTED_ACTIONS[a]
        script = _without_robot(instructed_hug_script(participant.person, action, rng, "hold"))
        out.append(HugPlan(2, action.value, "", script, _lean(rng)))
    lo, hi = NATURAL_HUGS[3]
    for _ in range(int(rng.integers(lo, hi + 1))):
        out.append(_natural(participant, rng, 3))
    return [replace(p, number=k + 1) for k, p in enumerate(out)]


def _natural(participant: Participant, rng: np.random.Generator, phase: int) -> HugPlan:
    script = natural_hug_script(participant.person, rng)
    return HugPlan(phase, "natural", "", script, _lean(rng))
