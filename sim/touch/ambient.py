"""What the chamber picks up that nobody is doing on purpose: room sound and barometric wander."""

from __future__ import annotations

import numpy as np

from sim.touch.person import Chamber, NoiseTiming, Room
from sim.touch.signals import FloatArray, colored_noise, lognormal

CONSTRUCTION_RMS = 13.0
"""Construction noise at the microphone, RMS counts at unit gain: loud enough to read as a
continuous rub, which is what the paper's pilot saw."""
BASELINE_WINDOW_S = 150 / 45.0
"""The perception's baseline: the median of the first 150 samples after the hug starts."""
BASELINE_LAG_S = 0.6
"""How much later than the hands landing the detected hug start can be (the contact ramp)."""


def _random_bursts(rng: np.random.Generator, now: float, end: float) -> list[tuple[float, float]]:
    """Bursts of 2-8 s with 1-6 s between them, the first one starting at `now`."""
    bursts = []
    while now < end:
        burst = float(rng.uniform(2.0, 8.0))
        bursts.append((now, now + burst))
        now += burst + float(rng.uniform(1.0, 6.0))
    return bursts


def construction_bursts(
    rng: np.random.Generator, start: float, end: float, timing: NoiseTiming, contact_s: float | None
) -> list[tuple[float, float]]:
    """When construction is heard in [start, end]; `contact_s` is when the hands land.

    "baseline" opens with one burst that covers the baseline window (plus the lag of the
    detected start); "gestures" keeps that window clear and begins after it. Without contact
    (an idle recording) both fall back to "any".
    """
    if timing is NoiseTiming.ANY or contact_s is None:
        return _random_bursts(rng, start - float(rng.uniform(0.0, 6.0)), end)
    clear = contact_s + BASELINE_WINDOW_S + BASELINE_LAG_S
    if timing is NoiseTiming.GESTURES:
        return _random_bursts(rng, clear + float(rng.uniform(0.0, 1.0)), end)
    first = (contact_s - float(rng.uniform(0.0, 2.0)), clear + float(rng.uniform(0.0, 2.5)))
    return [first, *_random_bursts(rng, first[1] + float(rng.uniform(1.0, 6.0)), end)]


def room_sound_rms(
    rng: np.random.Generator, t: FloatArray, chamber: Chamber, contact_s: float | None = None
) -> FloatArray:
    """RMS of room sound at the microphone (unit gain), sample by sample.

    Construction is sound only: it never moves the pressure.
    """
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    quiet = chamber.room_noise_rms * np.exp(0.25 * colored_noise(rng, len(t), dt, 0.5))
    if chamber.room is Room.QUIET:
        return quiet
    end = float(t[-1]) if len(t) else 0.0
    on = np.zeros(len(t))
    for begin, stop in construction_bursts(rng, float(t[0]), end, chamber.noise_timing, contact_s):
        on += (t >= begin) & (t < stop)
    level = CONSTRUCTION_RMS * (chamber.room_noise_rms / 0.8) * lognormal(rng, 0.3)
    chatter = 0.6 + 0.4 * np.abs(colored_noise(rng, len(t), dt, 2.0))
    return np.sqrt(quiet**2 + (level * chatter * np.clip(on, 0.0, 1.0)) ** 2)


def barometric_wander(rng: np.random.Generator, t: FloatArray) -> FloatArray:
    """Weather drift (about 0.01 Pa/s) and ventilation flutter (about 0.5 Pa) of the room."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    slope = rng.normal(0.0, 0.01)
    return slope * t + 0.5 * colored_noise(rng, len(t), dt, 0.3)
