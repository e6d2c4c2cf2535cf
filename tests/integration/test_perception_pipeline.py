"""Fake chest board → real `huggiebot sensor` → real `huggiebot perception`, on a real bus."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from common.keys import Keys
from common.messages import ContactEvent, GestureEstimate
from services.perception.classify import load_classifier
from services.perception.evaluate import detect
from services.perception.recordings import Recording
from sim.chestboard import FakeChestBoard
from sim.touch.labels import Action
from sim.touch.model import simulate_hug
from sim.touch.person import sample_person
from sim.touch.script import instructed_hug_script
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import Procs

pytestmark = pytest.mark.integration
KEYS = Keys("huggie")
SPEEDUP = 3.0  # the board runs 3x faster than real time: the logic counts samples, not seconds
# The accuracy this pipeline must reach on a fresh person (paper's definition), stated from
# the calibration in docs/perception.md with a margin for a single person's variation.
MIN_ACCURACY = 0.7


def scripted_hugs(actions: list[Action], seed: int) -> tuple[list[Recording], list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    person = sample_person(rng, person_id="fresh")
    recs, traces = [], []
    for i, action in enumerate(actions):
        trace = simulate_hug(person, instructed_hug_script(person, action, rng), rng)
        recs.append(
            Recording(
                f"H{i}",
                "fresh",
                action.value,
                trace.t,
                trace.pressure_pa,
                trace.mic.astype(np.float64),
                (),
                (),
            )
        )
        traces.append(np.stack([trace.pressure_pa, trace.mic], axis=1))
    return recs, traces


def board_source(
    traces: list[np.ndarray], go: threading.Event, done: threading.Event
) -> Iterator[tuple[float, int]]:
    """Nobody touches the chamber until ``go``; then the hugs, two seconds apart; ``done``."""
    rest = float(traces[0][0, 0])
    while not go.is_set():
        yield rest, 3
    for _ in range(int(1.5 * 45)):
        yield rest, 3
    for trace in traces:
        for p, m in trace:
            yield float(p), int(m)
        for _ in range(2 * 45):
            yield float(trace[-1, 0]), 3
    done.set()
    while True:
        yield rest, 3


def contact_spans(events: list[ContactEvent], regrip_s: float = 1.0) -> list[tuple[float, float]]:
    """Hugs from contact events; hands off for less than ``regrip_s`` is a re-grip, not an end."""
    spans: list[tuple[float, float]] = []
    start: float | None = None
    for c in events:
        if c.on and c.baseline_pa is None and start is None:
            start = c.t
        elif not c.on and start is not None:
            spans.append((start, c.t))
            start = None
    merged: list[tuple[float, float]] = []
    for span in spans:
        if merged and span[0] - merged[-1][1] < regrip_s:
            merged[-1] = (merged[-1][0], span[1])
        else:
            merged.append(span)
    return merged


def test_scripted_hugs_are_classified_live_as_offline(
    procs: Procs, tmp_path: Path, bus_port: int, gesture_model: Path
) -> None:
    actions = [Action.PAT, Action.SQUEEZE]
    recs, traces = scripted_hugs(actions, seed=2024)
    model = gesture_model
    clf = load_classifier(str(model))
    offline = [[d.label for d in detect(r, clf)] for r in recs]
    go, done = threading.Event(), threading.Event()
    board = FakeChestBoard(
        board_source(traces, go, done), tmp_path / "chest", rate_hz=45.0 * SPEEDUP
    )
    with (
        board,
        Probe(bus_port, KEYS.perception_gesture, GestureEstimate) as gestures,
        Probe(bus_port, KEYS.perception_contact, ContactEvent) as contacts,
    ):
        procs.huggiebot("sensor", "--port", str(board.link), name="sensor")
        perception = procs.huggiebot("perception", "--model", str(model), name="perception")
        perception.wait_for_output("bus open", timeout=20)
        procs.started[0].wait_for_output("chest board connected", timeout=20)
        time.sleep(1.0)  # perception learns the resting pressure
        go.set()
        total = sum(len(t) for t in traces) + 45 * 6
        assert done.wait(timeout=total / (45 * SPEEDUP) + 20)
        time.sleep(1.5)  # the last samples reach perception and its answers reach us
        got, events = gestures.snapshot(), contacts.snapshot()
    hugs = contact_spans(events)
    assert len(hugs) == len(actions), hugs
    for i, action in enumerate(actions):
        live = [g.label for g in got if hugs[i][0] <= g.t <= hugs[i][1]]
        assert live, f"no gesture estimates during hug {i}"
        accuracy = sum(label in (action.value, "hold") for label in live) / len(live)
        assert accuracy >= MIN_ACCURACY, (action, accuracy, live)
        same = sum(a == b for a, b in zip(live, offline[i], strict=False))
        assert same / max(len(live), len(offline[i])) >= 0.9, (i, hugs, live, offline[i])
    assert not any(g.gap for g in got)
