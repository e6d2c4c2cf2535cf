"""Sample-by-sample views for the fake serial board and the live simulator.

`iter_samples` walks one generated recording. `endless_session` never ends: the chamber
sits idle with nobody touching it, somebody hugs it, it is idle again, and so on. The chamber
and room stay the same across hugs (one robot, one airtight HuggieBot 3.0 chamber, so no
leak), the people change.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from sim.touch.labels import Label
from sim.touch.model import HugTrace, simulate_hug
from sim.touch.person import Variability, sample_chamber, sample_person, with_chamber
from sim.touch.script import idle_script, natural_hug_script
from sim.touch.sensors import SensorSpec


class Sample(NamedTuple):
    t: float
    pressure_pa: float
    mic: int
    label: Label
    contact: bool


def iter_samples(trace: HugTrace) -> Iterator[Sample]:
    """The recording one sample at a time, in board order."""
    for i in range(len(trace)):
        yield Sample(
            float(trace.t[i]),
            float(trace.pressure_pa[i]),
            int(trace.mic[i]),
            Label(int(trace.label[i])),
            bool(trace.contact[i]),
        )


def endless_session(
    rng: np.random.Generator,
    variability: Variability | None = None,
    sensor: SensorSpec | None = None,
    idle_s: tuple[float, float] = (5.0, 20.0),
) -> Iterator[Sample]:
    """Idle, hug, idle, hug... forever, on one continuous board clock starting at 0."""
    v = variability if variability is not None else Variability()
    spec = sensor if sensor is not None else SensorSpec()
    chamber = replace(sample_chamber(rng, v), leak_pa_per_s=0.0)
    nobody = with_chamber(sample_person(rng, v, person_id="nobody"), chamber)
    now = 0.0
    visitor = 0
    while True:
        idle = simulate_hug(nobody, idle_script(float(rng.uniform(*idle_s))), rng, spec, now)
        yield from iter_samples(idle)
        now = float(idle.t[-1]) + 1.0 / spec.rate_hz
        visitor += 1
        person = with_chamber(sample_person(rng, v, person_id=f"V{visitor:04d}"), chamber)
        hug = simulate_hug(person, natural_hug_script(person, rng), rng, spec, now)
        yield from iter_samples(hug)
        now = float(hug.t[-1]) + 1.0 / spec.rate_hz
