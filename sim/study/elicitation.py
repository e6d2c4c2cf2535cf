"""The v2.0 action-response elicitation study, Wizard-of-Oz (paper §5), recorded as a corpus.

Each participant (the simulated corpus's own people: ``sim.touch.corpus.corpus_users``) does
16 hugs, 4 instructed actions × 4 robot responses in the balanced Latin-square order of
``study_plan``, with the behavior in Wizard-of-Oz mode and a scripted operator who sends the
hug's assigned response shortly after each instructed gesture starts. The chest stream of
each session is cut into hugs the way a lab's recording is exported (common/corpus_export.py:
perception's contact events, the touch truth's gestures; common/export_files.py writes the
files), and the manifest is the simulated corpus's (docs/corpus-format.md), so
``read_corpus`` and ``huggiebot train`` read it like any corpus.
"""

from __future__ import annotations

import json
import platform
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from common import corpus_export, export_files
from services.perception.classify import Classifier
from sim.study.lockstep import LockstepRobot
from sim.study.people import HugPlan, Participant, elicitation_people, elicitation_plans
from sim.study.session import HugOutcome, Session, SessionRun
from sim.touch.corpus import FORMAT, FORMAT_VERSION, MODEL_VERSION
from sim.touch.labels import Label
from sim.touch.person import Variability
from sim.touch.sensors import SensorSpec

T0 = 1000.0
HUGS = 16


@dataclass(frozen=True)
class UserSummary:
    user_id: str
    hugs: int
    written: int
    answers: dict[str, int]
    """The operator's requests: carried out, refused."""
    sim_s: float
    notes: tuple[str, ...]


def run_elicitation(
    users: int,
    seed: int,
    classifier: Classifier,
    out: Path,
    on_hug: Callable[[HugOutcome], None] | None = None,
    select: Callable[[list[HugPlan]], list[HugPlan]] = list,
) -> list[UserSummary]:
    """Play the study and write the corpus under ``out`` (manifest.json inside);
    ``select``: which of each participant's 16 hugs to play (all of them)."""
    out.mkdir(parents=True, exist_ok=True)
    entries: list[dict[str, Any]] = []
    participants = []
    summaries = []
    for u, (person, plan) in enumerate(elicitation_people(users, seed)):
        robot = LockstepRobot(classifier, seed=seed * 1000 + u, wizard=True, t0=T0)
        plans = select(elicitation_plans(person, plan, seed, u))
        session = SessionRun(person, plans, robot, seed, u, on_hug=on_hug).run()
        written, notes = write_session(out, session)
        entries += written
        participants.append(_participant(person, plan))
        answers = Counter("carried out" if a.accepted else "refused" for a in robot.journal.answers)
        summaries.append(
            UserSummary(
                person.user_id,
                len(session.outcomes),
                len(written),
                dict(answers),
                robot.now - T0,
                tuple(notes),
            )
        )
    (out / "manifest.json").write_text(
        json.dumps(_manifest(users, seed, participants, entries), indent=1) + "\n"
    )
    return summaries


def _participant(person: Participant, plan: list[Any]) -> dict[str, Any]:
    p = person.person
    return {
        "user_id": person.user_id,
        "style": p.style.value,
        "combines": p.combine_prob > 0,
        "room": p.chamber.room.value,
        "plan": [[a.value, response] for a, response in plan],
        "person": p.to_dict(),
        "height_m": round(person.height_m, 3),
        "girth_m": round(person.girth_m, 3),
    }


def _manifest(
    users: int, seed: int, participants: list[dict[str, Any]], hugs: list[dict[str, Any]]
) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "generator": {
            "package": "sim.study",
            "model_version": MODEL_VERSION,
            "python": platform.python_version(),
            "numpy": np.__version__,
        },
        "study": "elicitation (Wizard-of-Oz, lockstep robot)",
        "seed": seed,
        "users": users,
        "hugs_per_user": HUGS,
        "sample_rate_hz": 45.0,
        "labels": [lab.text for lab in Label],
        "population": None,
        "variability": Variability().to_dict(),
        "sensor": asdict(SensorSpec()),
        "participants": participants,
        "hugs": hugs,
    }


def _truth_hug(session: Session, hug: corpus_export.Hug) -> int:
    """The session's hug number most of an exported hug's samples belong to (0: none)."""
    numbers = Counter(n for n in session.chest.hug[hug.first : hug.stop] if n)
    return numbers.most_common(1)[0][0] if numbers else 0


def write_session(out: Path, session: Session) -> tuple[list[dict[str, Any]], list[str]]:
    """One participant's hugs as corpus files; returns the manifest entries and notes."""
    chest, user = session.chest, session.participant.user_id
    rows = [
        (t, seq, p, m)
        for seq, (t, p, m) in enumerate(zip(chest.t, chest.pressure_pa, chest.mic, strict=True))
    ]
    samples = corpus_export.Samples.of(rows)
    edges = [(t, on) for t, on, _ in session.robot.journal.contacts]
    plan = corpus_export.plan(
        corpus_export.Inputs(samples, edges=edges, touches=session.touches), user=user
    )
    line = corpus_export.timeline(session.touches)
    notes = list(plan.notes)
    entries: list[dict[str, Any]] = []
    taken: set[int] = set()
    for cut in plan.hugs:
        number = _truth_hug(session, cut)
        if number == 0 or number in taken:
            notes.append(f"{cut.hug_id}: contact without a hug of the plan, not written")
            continue
        taken.add(number)
        outcome = session.outcomes[number - 1]
        index = outcome.plan.number or number
        hug = replace(cut, hug_id=f"{user}-H{index:02d}", index=index)
        (out / user).mkdir(parents=True, exist_ok=True)
        stem = out / hug.stem
        Path(f"{stem}.samples.csv").write_text(export_files.samples_csv(hug, samples, line))
        Path(f"{stem}.annotations.csv").write_text(export_files.annotations_csv(hug, samples))
        Path(f"{stem}.truth.csv").write_text(export_files.truth_csv(hug, samples, line))
        t0, t1 = float(samples.t[hug.first]), float(samples.t[hug.stop - 1])
        entries.append(
            {
                "hug_id": hug.hug_id,
                "user_id": user,
                "index": index,
                "instructed_action": outcome.plan.instructed,
                "robot_response": outcome.plan.response,
                "room": session.participant.person.chamber.room.value,
                "n_samples": hug.stop - hug.first,
                "duration_s": round(t1 - t0, 3),
                "outcome": outcome.outcome,
                "samples": f"{hug.stem}.samples.csv",
                "annotations": f"{hug.stem}.annotations.csv",
                "truth": f"{hug.stem}.truth.csv",
            }
        )
    missing = sorted(set(range(1, len(session.outcomes) + 1)) - taken)
    if missing:
        notes.append(f"{user}: hugs {missing} felt no contact, not written")
    entries.sort(key=lambda e: int(e["index"]))
    return entries, notes
