"""One simulated hug on the back chamber: `simulate_hug(person, script, rng) -> HugTrace`.

Pure and deterministic: the same person, script and generator state give the same arrays.
The true chamber pressure is the room's barometric pressure, plus the chamber's inflation
(slowly leaking), plus what the hands, the body and the robot's arms add; the sensors in
`sensors.py` then turn it and the sound into what the Arduino would send.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.touch import gestures
from sim.touch.ambient import barometric_wander, room_sound_rms
from sim.touch.labels import Action, Label
from sim.touch.person import Person
from sim.touch.script import HugScript, RobotMove, TimedSegment
from sim.touch.sensors import SensorSpec, read_mic, read_pressure, timestamps
from sim.touch.signals import FloatArray, colored_noise, lognormal

TREMOR = 0.01
"""Muscle tremor: relative pressure jitter while pushing (grows with the force)."""


@dataclass(frozen=True, eq=False)
class HugTrace:
    """What the chest board sends during one recording, with the ground truth beside it."""

    t: FloatArray
    """Board time of each sample in seconds (whole milliseconds)."""
    pressure_pa: FloatArray
    """BME680 reading, absolute pascal."""
    mic: NDArray[np.int16]
    """MAX4466 peak-to-peak over the sample interval, ADC counts 0..1023."""
    label: NDArray[np.int8]
    """`Label` code of what the person was doing at each sample."""
    contact: NDArray[np.bool_]
    """Hands on the back chamber."""
    segments: tuple[TimedSegment, ...]
    """The script's segments on the board clock."""
    robot: tuple[RobotMove, ...]
    person_id: str
    rest_pa: float
    """True pressure of the untouched chamber at the first sample (before sensor noise)."""

    def __len__(self) -> int:
        return len(self.t)


def _runs(
    timeline: tuple[TimedSegment, ...], member: Callable[[Action], bool]
) -> list[tuple[float, float, list[Action]]]:
    """Maximal stretches of consecutive segments whose action satisfies `member`."""
    runs: list[tuple[float, float, list[Action]]] = []
    for seg in timeline:
        if not member(seg.action):
            continue
        if runs and abs(runs[-1][1] - seg.start_s) < 1e-9:
            start, _, actions = runs[-1]
            runs[-1] = (start, seg.end_s, [*actions, seg.action])
        else:
            runs.append((seg.start_s, seg.end_s, [seg.action]))
    return runs


def _contact_switches(timeline: tuple[TimedSegment, ...]) -> list[tuple[float, bool]]:
    switches: list[tuple[float, bool]] = []
    on = False
    for seg in timeline:
        if seg.action.has_contact != on:
            on = seg.action.has_contact
            switches.append((seg.start_s, on))
    return switches


def simulate_hug(
    person: Person,
    script: HugScript,
    rng: np.random.Generator,
    sensor: SensorSpec | None = None,
    t0: float = 0.0,
) -> HugTrace:
    """Generate one recording of `script` performed by `person`, starting at board time `t0`."""
    spec = sensor if sensor is not None else SensorSpec()
    timeline = script.timeline()
    n = max(1, round(script.duration_s * spec.rate_hz))
    c = gestures.Canvas.empty(n, 1.0 / spec.rate_hz)
    contact_pa = person.contact_pa * lognormal(rng, 0.1)

    switches = _contact_switches(timeline)
    hands_on = gestures.hands(c, switches, person, rng)
    c.pressure += hands_on * (contact_pa + gestures.body(c, person, hands_on, rng))
    who = gestures.Toucher(person, contact_pa, rng)
    for start, end, _ in _runs(timeline, lambda a: a.rubs):
        gestures.rub(c, who, start, end)
    for start, end, _ in _runs(timeline, lambda a: a.pats):
        gestures.pat(c, who, start, end)
    for start, end, actions in _runs(timeline, lambda a: a.squeezes):
        deliberate = Action.SQUEEZE in actions
        size = 1.0 if deliberate else person.combine_strength
        amplitude = person.squeeze_pa * size * lognormal(rng, 0.15 + 0.25 * person.irregularity)
        gestures.squeeze(c, who, start, end, amplitude, deliberate)
    for start, end, _ in _runs(timeline, lambda a: a is Action.SHIFT):
        gestures.shift(c, who, start, end)
    for move in script.robot:
        gestures.robot(c, who, move, hands_on)

    c.pressure += TREMOR * np.abs(c.pressure) * colored_noise(rng, n, c.dt, 9.0)
    landing = next((at for at, on in switches if on), None)
    c.sound_power += room_sound_rms(rng, c.t, person.chamber, landing) ** 2
    chamber = person.chamber
    rest = chamber.ambient_pa + chamber.inflation_pa - chamber.leak_pa_per_s * c.t
    rest = rest + barometric_wander(rng, c.t)
    pressure = read_pressure(rest + c.pressure, spec, rng)
    mic = read_mic(np.sqrt(c.sound_power), c.impulse, chamber.mic_gain, spec, rng)

    ends = np.array([seg.end_s for seg in timeline])
    which = np.minimum(np.searchsorted(ends, c.t, side="right"), len(timeline) - 1)
    codes = np.array([int(seg.action.label) for seg in timeline], dtype=np.int8)
    touching = np.array([seg.action.has_contact for seg in timeline], dtype=np.bool_)
    return HugTrace(
        t=timestamps(n, spec, rng, t0),
        pressure_pa=pressure,
        mic=mic,
        label=codes[which],
        contact=touching[which],
        segments=tuple(
            TimedSegment(g.action, round(g.start_s + t0, 3), round(g.end_s + t0, 3))
            for g in timeline
        ),
        robot=tuple(RobotMove(m.motion, m.start_s + t0, m.duration_s) for m in script.robot),
        person_id=person.person_id,
        rest_pa=float(rest[0]),
    )


def label_names(trace: HugTrace) -> list[str]:
    """The per-sample truth as text."""
    return [Label(int(code)).text for code in trace.label]
