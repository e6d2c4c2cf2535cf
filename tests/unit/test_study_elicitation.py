"""The Wizard-of-Oz elicitation study written as a corpus (sim/study/elicitation.py).

One simulated user, two of their sixteen hugs (about 20 s on this machine): the corpus must
read back with ``read_corpus`` and the trainer's reader, its labels must line up with the
truth, and the scripted operator's responses must have reached the arms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.perception.classify import load_classifier
from services.perception.recordings import read_recordings
from sim.study.elicitation import run_elicitation
from sim.study.people import HugPlan
from sim.touch import Label, read_corpus, study_plan
from sim.touch.labels import Action

# a trained model and minutes of simulated hugs
pytestmark = [pytest.mark.robot, pytest.mark.timeout(300)]

CHOSEN = (5, 12)
"""Hugs 6 and 13 of P01: a rub answered by a pat and a pat answered by a squeeze."""


def _two(plans: list[HugPlan]) -> list[HugPlan]:
    return [plans[k] for k in CHOSEN]


@pytest.fixture(scope="module")
def corpus(gesture_model: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("elicitation") / "corpus"
    classifier = load_classifier(str(gesture_model))
    users = run_elicitation(1, 0, classifier, out, select=_two)
    assert [(u.user_id, u.hugs, u.written) for u in users] == [("P01", 2, 2)]
    assert users[0].answers.get("carried out", 0) >= 2
    return out


def test_the_plan_is_the_studys() -> None:
    plan = study_plan(0)
    assert [plan[k] for k in CHOSEN] == [(Action.RUB, "pat"), (Action.PAT, "squeeze")]


def test_read_corpus_reads_it_with_the_plan(corpus: Path) -> None:
    c = read_corpus(corpus)
    assert [h.hug_id for h in c.hugs] == ["P01-H06", "P01-H13"]
    plan = study_plan(0)
    for hug in c.hugs:
        assert (hug.instructed, hug.response) == plan[hug.index - 1]
        assert hug.annotations[0].label == "hug"
        gestures = {a.label for a in hug.annotations[1:]}
        family = {hug.instructed.value, f"squeeze-{hug.instructed.value}"}
        assert gestures and gestures <= family
    assert c.user("P01").person.person_id == "P01"
    assert c.seed == 0


def test_labels_line_up_with_the_truth(corpus: Path) -> None:
    for hug in read_corpus(corpus).hugs:
        names = [Label(int(code)).text for code in hug.label]
        for seg in hug.truth:
            inside = (hug.t >= seg.start_s + 1e-6) & (hug.t < seg.end_s - 1e-6)
            expected = seg.action.label.text
            got = {names[i] for i in np.flatnonzero(inside)}
            assert got <= {expected}, (hug.hug_id, seg, got)
            assert bool(hug.contact[inside].all()) == seg.action.has_contact or not inside.any()
        instructed = Label[hug.instructed.name].text
        assert names.count(instructed) > 45  # more than a second of the instructed gesture
        for mark in hug.annotations[1:]:
            inside = (hug.t >= mark.start_s) & (hug.t < mark.end_s)
            assert {names[i] for i in np.flatnonzero(inside)} <= {
                instructed,
                f"squeeze-{instructed}",
            }


def test_the_trainer_reads_it(corpus: Path) -> None:
    found = read_recordings(corpus)
    assert [r.hug_id for r in found.recordings] == ["P01-H06", "P01-H13"]
    assert all(r.intervals and r.sample_truth is not None for r in found.recordings)
    assert found.seed == 0
