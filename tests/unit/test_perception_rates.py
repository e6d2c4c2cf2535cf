"""A board at 45 or 90 Hz gives the same gesture labels: windows are spans of time.

The same simulated hugs are made at 90 Hz and reduced to 45 Hz the way a slower board would
read them (every other pressure sample; the microphone's peak-to-peak over the longer
interval is the larger of the two). Both go through the live stream and the classifier; each
45 Hz estimate is compared with the 90 Hz estimate nearest in time. The stated tolerance
(docs/perception.md): at least 90 % of the labels agree, and the windows cover the same
spans of time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.perception.classify import Classifier, load_classifier
from services.perception.dataset import stream_windows
from services.perception.pipeline import pipeline_of
from services.perception.recordings import Recording
from services.perception.resample import Resampler
from services.perception.stream import ChestStream, Window
from sim.touch.labels import Action
from sim.touch.model import simulate_hug
from sim.touch.person import sample_person
from sim.touch.script import instructed_hug_script
from sim.touch.sensors import SensorSpec

pytestmark = pytest.mark.unit

AGREEMENT = 0.90
ACTIONS = (Action.RUB, Action.PAT, Action.SQUEEZE)


def fast_hugs(seed: int) -> list[Recording]:
    rng = np.random.default_rng(seed)
    person = sample_person(rng, person_id="fresh")
    spec = SensorSpec(rate_hz=90.0)
    out = []
    for a in ACTIONS:
        trace = simulate_hug(person, instructed_hug_script(person, a, rng), rng, spec)
        mic = trace.mic.astype(np.float64)
        out.append(Recording(a.value, "fresh", a.value, trace.t, trace.pressure_pa, mic, (), ()))
    return out


def halved(rec: Recording) -> Recording:
    """What a 45 Hz board reads of the same hug."""
    n = len(rec.t) // 2 * 2
    mic = np.maximum(rec.mic[0:n:2], rec.mic[1:n:2])
    return Recording(
        rec.hug_id, rec.user_id, rec.instructed, rec.t[1:n:2], rec.pressure_pa[1:n:2], mic, (), ()
    )


def labelled(rec: Recording, clf: Classifier) -> tuple[list[Window], list[str]]:
    windows = stream_windows(rec, pipeline_of(clf.model.meta).stream())
    estimates = clf.classify(np.stack([w.samples for w in windows]))
    return windows, [e.label for e in estimates]


@pytest.fixture(scope="module")
def clf(gesture_model: Path) -> Classifier:
    return load_classifier(str(gesture_model))


def test_45_and_90_hz_boards_give_the_same_labels(clf: Classifier) -> None:
    agree = total = 0
    gestures = 0
    for rec in fast_hugs(seed=45):
        w90, l90 = labelled(rec, clf)
        w45, l45 = labelled(halved(rec), clf)
        t90 = np.array([w.t for w in w90])
        span90 = len(w90[0].samples) / 45.0
        assert len(w45[0].samples) / 45.0 == span90  # the same span of time at either rate
        assert abs(len(w45) - len(w90)) <= 2
        for w, label in zip(w45, l45, strict=True):
            j = int(np.argmin(np.abs(t90 - w.t)))
            assert abs(t90[j] - w.t) <= 2.5 / 45  # contact found a grid sample apart at most
            agree += label == l90[j]
            total += 1
        gestures += sum(label != "hold" for label in l45)
    assert gestures > 10, "the hugs must hold gestures for the comparison to mean anything"
    assert agree / total >= AGREEMENT, f"{agree}/{total} labels agree"


def test_without_the_time_grid_a_90_hz_board_reads_differently(clf: Classifier) -> None:
    """The check above has teeth: windows counted in samples span half the time at 90 Hz."""
    rec = fast_hugs(seed=45)[0]
    w90, _ = labelled(rec, clf)
    raw = [rec.t[i] - rec.t[i - len(w90[0].samples) + 1] for i in range(100, 110)]
    assert max(raw) < 0.6 * len(w90[0].samples) / 45.0


def test_a_board_far_from_the_models_rate_is_refused() -> None:
    stream = ChestStream()
    outs = []
    for i in range(400):  # 20 Hz, with a hug from sample 50
        outs += stream.feed(i, i / 20.0, 101_000.0 + (90.0 if i > 50 else 0.0), 5.0)
    assert stream.rate_problem() is not None and "20.0 Hz" in str(stream.rate_problem())
    assert not [o for o in outs if isinstance(o, Window)]
    assert stream.refused > 0


def test_a_board_at_the_models_rate_is_not_resampled() -> None:
    grid = Resampler()
    for i in range(60):
        grid.feed(i / 45.0 + 0.0008 * (i % 3), 0.0, 1.0)
    assert not grid.resampling() and grid.rate_problem() is None
