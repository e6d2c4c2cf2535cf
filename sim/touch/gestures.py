"""How each gesture shows up in the chamber: pressure (Pa) and sound (counts at unit gain).

Every function adds one component to a `Canvas` over the samples of one run of segments.
Sound is split in two: noise-like sources (friction, rustle, motors, the room) add in power
and become a peak-to-peak through the window's crest factor; transients (pats, the hands
landing) are peak-to-peak values that ring down over a few 22 ms windows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.touch.labels import RobotMotion
from sim.touch.person import Person
from sim.touch.script import RobotMove
from sim.touch.signals import (
    FloatArray,
    colored_noise,
    jittered_phase,
    lognormal,
    ramp,
    renewal_times,
    window,
)

PAT_BLIP_S = 0.045
"""Time to the peak of one pat's pressure blip (alpha-function shape)."""
RING_S = 0.05
"""Decay of the chamber's and hand's ringing after an impact."""
MOTOR_RMS: dict[RobotMotion, float] = {
    RobotMotion.EMBRACE: 2.0,
    RobotMotion.OPEN: 2.0,
    RobotMotion.RUB: 2.0,
    RobotMotion.PAT: 2.5,
    RobotMotion.SQUEEZE: 2.0,
}
"""JACO actuator hum reaching the microphone through the frame, RMS counts at unit gain."""


@dataclass(frozen=True)
class Toucher:
    """Who is touching during this recording: the person, their resting pressure, their dice."""

    person: Person
    contact_pa: float
    rng: np.random.Generator


@dataclass
class Canvas:
    """Accumulators for one recording on the nominal 45 Hz grid."""

    t: FloatArray
    dt: float
    pressure: FloatArray
    sound_power: FloatArray
    impulse: FloatArray

    @classmethod
    def empty(cls, n: int, dt: float) -> Canvas:
        t = (np.arange(n) * dt).astype(np.float64)
        return cls(t, dt, np.zeros(n), np.zeros(n), np.zeros(n))

    def span(self, start: float, end: float) -> slice:
        lo = int(np.searchsorted(self.t, start))
        hi = int(np.searchsorted(self.t, end))
        return slice(lo, hi)

    def add_sound(self, where: slice, rms: FloatArray) -> None:
        self.sound_power[where] += rms**2

    def add_impulses(self, times: FloatArray, p2p: FloatArray) -> None:
        """Impacts at `times`: full in the window that contains them, then ringing down."""
        first = np.searchsorted(self.t, times)
        n = len(self.t)
        for lag in range(4):
            idx = first + lag
            ok = idx < n
            if lag == 0:
                level = p2p
            else:
                since = self.t[np.minimum(idx, n - 1)] - self.dt - times
                level = p2p * np.exp(-np.clip(since, 0.0, None) / RING_S)
            np.maximum.at(self.impulse, idx[ok], level[ok])


def _wobble_sigma(person: Person) -> float:
    return 0.08 + 0.3 * person.irregularity


def hands(
    c: Canvas, switches: list[tuple[float, bool]], person: Person, rng: np.random.Generator
) -> FloatArray:
    """0..1: how fully the hands rest on the chamber. `switches` are (time, hands_on) changes.

    Landing takes a few hundred ms and gives a small thump; lifting is quicker and rustles.
    """
    level = np.zeros(len(c.t))
    for when, on in switches:
        if on:
            settle = float(rng.uniform(0.25, 0.55))
            level += ramp(c.t, when, settle)
            grab = 0.2 * ramp(c.t, when, settle) * (1.0 - ramp(c.t, when + settle, 0.8))
            level += grab * float(rng.uniform(0.5, 1.0))
            thump = 0.25 * person.pat_impact_p2p * float(rng.uniform(0.4, 1.0))
            c.add_impulses(np.array([when + 0.03]), np.array([thump]))
        else:
            level -= ramp(c.t, when, float(rng.uniform(0.12, 0.3)))
        where = c.span(when - 0.1, when + 0.4)
        burst = window(c.t[where], when - 0.1, when + 0.4, 0.1, 0.2)
        c.add_sound(where, 0.8 * person.rub_friction_rms * burst)
    return np.clip(level, 0.0, None)


def body(c: Canvas, person: Person, hands_on: FloatArray, rng: np.random.Generator) -> FloatArray:
    """Breathing and sway of the hugging person (Pa, to be scaled by contact); adds fidgeting."""
    n = len(c.t)
    breath = person.breath_pa * np.sin(jittered_phase(rng, n, c.dt, person.breath_hz, 0.15))
    sway = person.sway_pa * colored_noise(rng, n, c.dt, 0.15)
    fidget = person.fidget_rms * np.abs(colored_noise(rng, n, c.dt, 0.3))
    c.add_sound(slice(0, n), fidget * hands_on)
    return np.asarray(breath + sway, dtype=np.float64)


def rub(c: Canvas, who: Toucher, start: float, end: float) -> None:
    """Back-and-forth strokes: slow pressure modulation, friction noise peaking mid-stroke."""
    person, contact_pa, rng = who.person, who.contact_pa, who.rng
    where = c.span(start, end)
    tt = c.t[where]
    n = len(tt)
    sigma = _wobble_sigma(person)
    gain = lognormal(rng, sigma)
    cycle_hz = 0.5 * person.rub_rate_hz * lognormal(rng, 0.08)
    phase = jittered_phase(rng, n, c.dt, cycle_hz, sigma)
    amp = gain * np.exp(sigma * colored_noise(rng, n, c.dt, 0.7))
    fade = window(tt, start, end, 0.25, 0.25)
    shape = np.sin(phase) + 0.35 * np.sin(2.0 * phase + rng.uniform(0.0, 2.0 * np.pi))
    c.pressure[where] += fade * (0.15 * contact_pa * gain + person.rub_pa * amp * shape)
    c.add_sound(where, person.rub_friction_rms * amp * (0.3 + np.abs(np.cos(phase))) * fade)


def pat(c: Canvas, who: Toucher, start: float, end: float) -> None:
    """Pats: the hand lifts (pressure dips a little), strikes (short blip, loud impact)."""
    person, contact_pa, rng = who.person, who.contact_pa, who.rng
    sigma = _wobble_sigma(person)
    gain = lognormal(rng, sigma)
    rate = person.pat_rate_hz * lognormal(rng, 0.08)
    times = renewal_times(rng, start, end - 0.1, rate, 0.05 + sigma)
    heights = gain * np.exp(sigma * rng.standard_normal(len(times)))
    where = c.span(start, end + 0.6)
    tt = c.t[where]
    fade = window(tt, start, end, 0.15, 0.15)
    since = tt[None, :] - times[:, None]
    blips = np.where(since > 0, since / PAT_BLIP_S * np.exp(1.0 - since / PAT_BLIP_S), 0.0)
    c.pressure[where] += person.pat_pa * (heights[:, None] * blips).sum(axis=0)
    c.pressure[where] -= 0.3 * contact_pa * fade
    c.add_sound(where, 0.25 * person.rub_friction_rms * fade)
    strikes = person.pat_impact_p2p * heights**1.3 * rng.uniform(0.8, 1.0, len(times))
    c.add_impulses(times, strikes)


def squeeze(
    c: Canvas, who: Toucher, start: float, end: float, amplitude_pa: float, deliberate: bool
) -> None:
    """A squeeze: slow rise, a plateau held as long as the person likes, release.

    A re-applying squeezer (P16) instead lets go and presses again to about the old level
    (their accidental squeezes during rubs and pats are ordinary ones).
    """
    person, contact_pa, rng = who.person, who.contact_pa, who.rng
    where = c.span(start, end)
    tt = c.t[where]
    n = len(tt)
    duration = end - start
    rise = min(person.squeeze_rise_s * lognormal(rng, 0.2), 0.4 * duration)
    fall = min(0.8 * rise * lognormal(rng, 0.2), 0.35 * duration)
    plateau = 1.0 + (0.04 + 0.1 * person.irregularity) * colored_noise(rng, n, c.dt, 0.5)
    if person.reapply_squeeze and deliberate:
        let_go = min(float(rng.uniform(0.6, 1.2)), 0.45 * duration)
        dip = window(tt, start, start + let_go, 0.25, 0.3)
        again = window(tt, start + let_go, end, 0.3, fall)
        c.pressure[where] += contact_pa * (0.5 * again * plateau - 0.8 * dip)
        envelope = dip + again
    else:
        envelope = window(tt, start, end, rise, fall)
        c.pressure[where] += amplitude_pa * envelope * plateau
    ramp_s = np.where(tt < start + 0.5 * duration, rise, fall)
    change = np.abs(np.gradient(envelope, c.dt)) * ramp_s if n > 1 else np.zeros(n)
    c.add_sound(where, person.squeeze_rustle_rms * (0.55 * envelope + 0.35 * change))


def shift(c: Canvas, who: Toucher, start: float, end: float) -> None:
    """The body shifting against the front chamber: a wobble and a rub-like rustle."""
    person, contact_pa, rng = who.person, who.contact_pa, who.rng
    where = c.span(start, end)
    tt = c.t[where]
    duration = end - start
    envelope = window(tt, start, end, 0.4 * duration, 0.4 * duration)
    wobble = np.sin(2.0 * np.pi * rng.uniform(0.6, 1.4) * (tt - start) + rng.uniform(0, np.pi))
    lean = 0.35 * float(rng.choice([-1.0, 1.0]))
    c.pressure[where] += contact_pa * envelope * (lean + 0.15 * wobble)
    c.add_sound(where, 0.6 * person.rub_friction_rms * envelope * (0.4 + 0.6 * np.abs(wobble)))


def robot(c: Canvas, who: Toucher, move: RobotMove, hands_on: FloatArray) -> None:
    """A robot arm motion: motor hum in the microphone, and what the arms do to the chamber."""
    contact_pa, rng = who.contact_pa, who.rng
    where = c.span(move.start_s, move.end_s)
    tt = c.t[where]
    envelope = window(tt, move.start_s, move.end_s, 0.2, 0.2)
    hum = MOTOR_RMS[move.motion] * np.clip(
        1.0 + 0.2 * colored_noise(rng, len(tt), c.dt, 5.0), 0, None
    )
    c.add_sound(where, hum * envelope)
    held = hands_on[where]
    local = tt - move.start_s
    if move.motion is RobotMotion.EMBRACE:
        closing = ramp(c.t, move.start_s + 0.3 * move.duration_s, 0.7 * move.duration_s)
        c.pressure += 0.25 * contact_pa * closing * hands_on
    elif move.motion is RobotMotion.SQUEEZE:
        c.pressure[where] += 0.3 * contact_pa * envelope * held
    elif move.motion is RobotMotion.RUB:
        c.pressure[where] += 0.06 * contact_pa * np.sin(2.0 * np.pi * local) * envelope * held
    elif move.motion is RobotMotion.PAT:
        c.pressure[where] += 0.08 * contact_pa * np.sin(3.0 * np.pi * local) * envelope * held
