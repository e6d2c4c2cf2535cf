"""The v3.0 validation study with the autonomous robot (paper §5), and its figures.

16 new participants (heights 1.69 ± 0.10 m), each in a fresh session with the lockstep robot:
phase 1 two or three natural hugs, phase 2 one instructed gesture per hug (hold, rub, pat,
squeeze, in the rows of a balanced Latin square across participants), phase 3 two natural
hugs. ``run_validation`` plays it; ``summarize`` turns the hugs' facts into the report's
numbers (plain data: the JSON report is exactly this).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from services.behavior import eq3
from services.perception.classify import Classifier
from services.perception.scoring import Scores, scores
from sim.study.lockstep import LockstepRobot
from sim.study.metrics import HugFacts, session_facts
from sim.study.people import HugPlan, validation_people, validation_plans
from sim.study.session import HugOutcome, SessionRun

T0 = 1000.0
"""Each session's clock starts here (message time, seconds)."""
PAPER: dict[str, Any] = {
    "accuracy_mean_pct": 85.9,
    "accuracy_sd_pct": 12.5,
    "users_above_86_pct": 11,
    "lowest_user_pct": 53.5,
    "hug_length_s": {"1": (22.7, 12.6), "3": (25.3, 11.0)},
    "gestures_per_hug": {"1": (1.41, 1.84), "3": (4.03, 3.95)},
    "eq3": {
        "hold": {"hold": 0.11, "rub": 0.22, "pat": 0.10, "squeeze": 0.57},
        "rub": {"hold": 0.01, "rub": 0.30, "pat": 0.14, "squeeze": 0.55},
        "pat": {"hold": 0.00, "rub": 0.27, "pat": 0.21, "squeeze": 0.52},
        "squeeze": {"hold": 0.00, "rub": 0.10, "pat": 0.09, "squeeze": 0.81},
    },
}
"""The paper's numbers (PAPER.md §3-§5), printed beside ours."""
FULL_ROW_MODES = ("discrete", "modal", "proactive")
"""Decisions drawn from a whole Eq. 3 row (a layered one excludes squeeze)."""


@dataclass(frozen=True)
class UserTiming:
    user_id: str
    hugs: int
    sim_s: float
    wall_s: float


@dataclass(frozen=True)
class ValidationResult:
    users: int
    seed: int
    model: str
    pipeline: str
    facts: tuple[HugFacts, ...]
    timing: tuple[UserTiming, ...]
    eq3: eq3.ResponseModel


def run_validation(
    users: int,
    seed: int,
    classifier: Classifier,
    model_name: str,
    on_hug: Callable[[HugOutcome], None] | None = None,
    select: Callable[[list[HugPlan]], list[HugPlan]] = list,
) -> ValidationResult:
    """``select``: which of each participant's planned hugs to play (all of them)."""
    facts: list[HugFacts] = []
    timing = []
    model = None
    for u, person in enumerate(validation_people(users, seed)):
        started = time.monotonic()
        robot = LockstepRobot(classifier, seed=seed * 1000 + u, t0=T0)
        model = robot.model
        plans = select(validation_plans(person, seed, u))
        session = SessionRun(person, plans, robot, seed, u, on_hug=on_hug).run()
        assert robot.pipeline is not None  # made with a classifier
        facts += session_facts(session, robot.pipeline.span_s)
        wall = time.monotonic() - started
        timing.append(UserTiming(person.user_id, len(session.outcomes), robot.now - T0, wall))
    pipeline = classifier.model.meta.pipeline.get("name", "paper")
    assert model is not None
    return ValidationResult(
        users, seed, model_name, str(pipeline), tuple(facts), tuple(timing), model
    )


def plan_size(users: int, seed: int) -> int:
    """How many hugs the study will have (for a progress bar)."""
    people = validation_people(users, seed)
    return sum(len(validation_plans(p, seed, u)) for u, p in enumerate(people))


# ----------------------------------------------------------------------------- the figures
def _stats(values: Sequence[float]) -> dict[str, Any]:
    arr = np.asarray([v for v in values if v is not None], dtype=np.float64)
    if not len(arr):
        return {"n": 0, "mean": None, "sd": None, "median": None, "p90": None, "max": None}
    return {
        "n": len(arr),
        "mean": float(arr.mean()),
        "sd": float(arr.std(ddof=1)) if len(arr) > 1 else 0.0,
        "median": float(np.median(arr)),
        "p90": float(np.percentile(arr, 90)),
        "max": float(arr.max()),
    }


def _total(parts: Sequence[Scores]) -> Scores:
    out = scores([])
    for s in parts:
        out = out + s
    return out


def accuracy(facts: Sequence[HugFacts]) -> dict[str, Any]:
    """Phase 2, per user: the paper's lenient share and the strict balanced accuracy."""
    rows: list[dict[str, Any]] = []
    for user in sorted({f.user_id for f in facts}):
        hugs = [f for f in facts if f.user_id == user and f.phase == 2]
        good = sum(f.lenient[0] for f in hugs)
        total = sum(f.lenient[1] for f in hugs)
        strict = _total([f.strict for f in hugs])
        rows.append(
            {
                "user_id": user,
                "detections": total,
                "lenient_pct": 100.0 * good / total if total else None,
                "strict_balanced_pct": 100.0 * strict.balanced_accuracy if strict.total else None,
                "strict_always_hold_pct": 100.0 * strict.always_hold().balanced_accuracy
                if strict.total
                else None,
                "strict_classes": list(strict.scored),
            }
        )
    lenient: list[float] = [r["lenient_pct"] for r in rows if r["lenient_pct"] is not None]
    strict_all: list[float] = [
        r["strict_balanced_pct"] for r in rows if r["strict_balanced_pct"] is not None
    ]
    phase2 = _total([f.strict for f in facts if f.phase == 2])
    every = _total([f.strict for f in facts])
    return {
        "per_user": rows,
        "lenient": _stats(lenient),
        "lenient_users_above_86": sum(v > 86.0 for v in lenient),
        "lenient_always_hold_pct": 100.0,
        "strict": _stats(strict_all),
        "strict_phase2_windows": phase2.summary(),
        "strict_phase2_always_hold": phase2.always_hold().summary(),
        "strict_all_phases_windows": every.summary(),
    }


def per_phase(facts: Sequence[HugFacts]) -> dict[str, Any]:
    out = {}
    for phase in (1, 2, 3):
        hugs = [f for f in facts if f.phase == phase]
        out[str(phase)] = {
            "hugs": len(hugs),
            "duration_s": _stats([f.duration_s for f in hugs if f.duration_s is not None]),
            "true_gestures_per_hug": _stats([f.true_bouts for f in hugs]),
            "detected_gestures_per_hug": _stats([f.detected_bouts for f in hugs]),
        }
    return out


def responses(facts: Sequence[HugFacts], model: eq3.ResponseModel) -> dict[str, Any]:
    """Per detected action: how often each answer was drawn, beside Eq. 3's probability."""
    decisions = [d for f in facts for d in f.decisions]
    out: dict[str, Any] = {}
    for group, modes, exclude in (
        ("full_row", FULL_ROW_MODES, ()),
        ("layered", ("layered",), ("squeeze",)),
    ):
        rows = {}
        for action in eq3.GESTURES:
            drawn = [d.chosen for d in decisions if d.mode in modes and d.trigger_action == action]
            if not drawn:
                continue
            counts = Counter(drawn)
            p = model.probabilities(action, exclude)
            rows[action] = {
                "n": len(drawn),
                "counts": {g: counts.get(g, 0) for g in eq3.GESTURES},
                "share": {g: counts.get(g, 0) / len(drawn) for g in eq3.GESTURES},
                "eq3": {g: float(p[g]) for g in eq3.GESTURES},
            }
        out[group] = rows
    out["modes"] = dict(Counter(d.mode for d in decisions))
    return out


def releases(facts: Sequence[HugFacts]) -> dict[str, Any]:
    reasons = Counter(f.release for f in facts)
    times: dict[str, Any] = {}
    for reason in reasons:
        times[reason] = _stats(
            [
                f.wish_to_free_s
                for f in facts
                if f.release == reason and f.wish_to_free_s is not None
            ]
        )
    held = [f.wish_to_free_s for f in facts if f.wish_to_free_s is not None]
    return {
        "reasons": dict(reasons),
        "wish_to_free_s": times,
        "all_wish_to_free_s": _stats(held),
        "held_over_1s_after_wish": sum(v > 1.0 for v in held),
        # no wish → free time: the robot let go before the participant wished to be let go
        # (a timeout, stale input, a torque release of its own), or never freed them
        "no_wish_to_free": sum(f.wish_to_free_s is None for f in facts),
        "by_intent": {
            "leans_back": dict(Counter(f.release for f in facts if f.leans_back)),
            "lets_go": dict(Counter(f.release for f in facts if not f.leans_back)),
        },
        "outcomes": dict(Counter(f.outcome for f in facts)),
    }


def onsets(facts: Sequence[HugFacts]) -> dict[str, Any]:
    """True gesture onset → the arms start the robot's answer, per gesture."""
    out = {}
    answers = [a for f in facts for a in f.answers]
    for gesture in ("rub", "pat", "squeeze"):
        mine = [a for a in answers if a.gesture == gesture]
        delays = [a.delay_s for a in mine if a.delay_s is not None]
        out[gesture] = {
            "bouts": len(mine),
            "drawn": sum(a.decided is not None for a in mine),
            "answered_by_motion": len(delays),
            "answered_hold": sum(a.chosen == "hold" for a in mine),
            "no_draw": sum(a.decided is None for a in mine),
            "onset_to_arms_s": _stats(delays),
            "onset_to_draw_s": _stats([a.decided - a.onset for a in mine if a.decided is not None]),
        }
    return out


def summarize(result: ValidationResult) -> dict[str, Any]:
    """Every number of the report; the same seed and model give the same numbers (the wall
    time it took is not among them)."""
    facts = result.facts
    sim_s = sum(t.sim_s for t in result.timing)
    summary: dict[str, Any] = _finite(
        {
            "study": "validation",
            "users": result.users,
            "seed": result.seed,
            "model": result.model,
            "pipeline": result.pipeline,
            "hugs": len(facts),
            "accuracy": accuracy(facts),
            "phases": per_phase(facts),
            "responses": responses(facts, result.eq3),
            "releases": releases(facts),
            "onsets": onsets(facts),
            "paper": PAPER,
            "simulated_s": sim_s,
            "simulated_s_per_user": {t.user_id: t.sim_s for t in result.timing},
        }
    )
    return summary


def _finite(value: Any) -> Any:
    """NaN (a score over no windows) as None, so the report is strict JSON."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value
