"""Fake chest board → real `huggiebot sensor` → real `huggiebot perception`, on a real bus."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from common.keys import Keys
from common.messages import ContactEvent, GestureEstimate
from services.perception.classify import load_classifier
from services.perception.evaluate import detect
from sim.chestboard import FakeChestBoard
from sim.touch.labels import Action, Label
from sim.touch.model import HugTrace
from tests.helpers.bus_probe import Probe
from tests.helpers.gesture_truth import Timeline, as_recording, check_strict, score, scripted_hugs
from tests.helpers.procs import Procs, wait_until

pytestmark = pytest.mark.service
KEYS = Keys("huggie")
SPEEDUP = 1.0  # real time: windows and baselines are spans of the samples' own time


@dataclass
class Marks:
    """Each sample handed to the board: the wall time (the clock the sensor stamps it with),
    its truth label, and which hug and which of its samples it is (-1: nobody's)."""

    times: list[float] = field(default_factory=list)
    labels: list[int] = field(default_factory=list)
    origin: list[tuple[int, int]] = field(default_factory=list)

    def note(self, label: int, hug: int = -1, k: int = -1) -> None:
        self.times.append(time.time())
        self.labels.append(label)
        self.origin.append((hug, k))

    def last_touch(self) -> float:
        """When the last sample with hands on it was handed over (safe while the board runs:
        a sample's time is noted before its label)."""
        n = len(self.labels)
        return max(self.times[i] for i in range(n) if self.labels[i] != Label.NONE)


def board_source(
    traces: list[HugTrace], go: threading.Event, done: threading.Event, marks: Marks
) -> Iterator[tuple[float, int]]:
    """Nobody touches the chamber until ``go``; then the hugs, two seconds apart; ``done``."""
    rest = float(traces[0].pressure_pa[0])
    while not go.is_set():
        marks.note(Label.NONE)
        yield rest, 3
    for _ in range(int(1.5 * 45)):
        marks.note(Label.NONE)
        yield rest, 3
    for i, trace in enumerate(traces):
        for k, (p, m) in enumerate(zip(trace.pressure_pa, trace.mic, strict=True)):
            marks.note(int(trace.label[k]), i, k)
            yield float(p), int(m)
        for _ in range(2 * 45):
            marks.note(Label.NONE)
            yield float(trace.pressure_pa[-1]), 3
    done.set()
    while True:
        marks.note(Label.NONE)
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
    traces = scripted_hugs(actions, seed=2024)
    clf = load_classifier(str(gesture_model))
    offline = [
        detect(as_recording(tr, f"H{i}", a), clf)
        for i, (tr, a) in enumerate(zip(traces, actions, strict=True))
    ]
    go, done = threading.Event(), threading.Event()
    marks = Marks()
    board = FakeChestBoard(
        board_source(traces, go, done, marks), tmp_path / "chest", rate_hz=45.0 * SPEEDUP
    )
    with (
        board,
        Probe(bus_port, KEYS.perception_gesture, GestureEstimate) as gestures,
        Probe(bus_port, KEYS.perception_contact, ContactEvent) as contacts,
    ):
        sensor = procs.huggiebot("sensor", "--port", str(board.link), name="sensor")
        perception = procs.huggiebot("perception", "--model", str(gesture_model), name="perception")
        sensor.wait_for_output("chest board connected", timeout=20)
        # the handshake: perception has the resting chamber's samples before anyone touches it
        perception.wait_for_output("following the chest stream of robot huggie", timeout=20)
        go.set()
        total = sum(len(t.t) for t in traces) + 45 * 6
        assert done.wait(timeout=total / (45 * SPEEDUP) + 20)
        # the last hug has ended on the bus once a contact-off after its last touch arrives
        last_touch = marks.last_touch()
        wait_until(lambda: [c for c in contacts.snapshot() if not c.on and c.t > last_touch], 10)
        got, events = gestures.snapshot(), contacts.snapshot()
    hugs = contact_spans(events)
    assert len(hugs) == len(actions), hugs
    n = len(marks.origin)  # the board has stopped: at most its last note is incomplete
    timeline = Timeline(marks.times[:n], marks.labels[:n])
    check_strict(score((timeline.window_class(g.t, clf.window), g.label) for g in got))
    # Live as offline, window by window: each live estimate against the offline one whose
    # window ends nearest the same sample of the same hug (a line the sensor refused shifts
    # the live windows by a sample, never by a window).
    ends = [
        np.searchsorted(tr.t, [d.t for d in dets]) for tr, dets in zip(traces, offline, strict=True)
    ]
    pairs: dict[int, list[tuple[str, str]]] = {i: [] for i in range(len(actions))}
    for g in got:
        hug, k = marks.origin[timeline.nearest(g.t)]
        assert hug >= 0, f"an estimate outside every hug: {g}"
        j = int(np.abs(ends[hug] - k).argmin())
        if abs(int(ends[hug][j]) - k) <= 5:
            pairs[hug].append((g.label, offline[hug][j].label))
    for i in range(len(actions)):
        assert len(pairs[i]) >= 0.8 * len(offline[i]), (i, len(pairs[i]), len(offline[i]))
        same = sum(a == b for a, b in pairs[i])
        assert same / len(pairs[i]) >= 0.9, (i, pairs[i])
    assert not any(g.gap for g in got)
