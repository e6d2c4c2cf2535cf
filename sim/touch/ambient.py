"""What the chamber picks up that nobody is doing on purpose: room sound and barometric wander."""

from __future__ import annotations

import numpy as np

from sim.touch.person import Chamber, Room
from sim.touch.signals import FloatArray, colored_noise, lognormal

CONSTRUCTION_RMS = 13.0
"""Construction noise at the microphone, RMS counts at unit gain: loud enough to read as a
continuous rub, which is what the paper's pilot saw."""


def room_sound_rms(rng: np.random.Generator, t: FloatArray, chamber: Chamber) -> FloatArray:
    """RMS of room sound at the microphone (unit gain), sample by sample."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    quiet = chamber.room_noise_rms * np.exp(0.25 * colored_noise(rng, len(t), dt, 0.5))
    if chamber.room is Room.QUIET:
        return quiet
    on = np.zeros(len(t))
    now = float(t[0]) - float(rng.uniform(0.0, 6.0))
    end = float(t[-1]) if len(t) else 0.0
    while now < end:
        burst = float(rng.uniform(2.0, 8.0))
        on += (t >= now) & (t < now + burst)
        now += burst + float(rng.uniform(1.0, 6.0))
    level = CONSTRUCTION_RMS * (chamber.room_noise_rms / 0.8) * lognormal(rng, 0.3)
    chatter = 0.6 + 0.4 * np.abs(colored_noise(rng, len(t), dt, 2.0))
    return np.sqrt(quiet**2 + (level * chatter * np.clip(on, 0.0, 1.0)) ** 2)


def barometric_wander(rng: np.random.Generator, t: FloatArray) -> FloatArray:
    """Weather drift (about 0.01 Pa/s) and ventilation flutter (about 0.5 Pa) of the room."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    slope = rng.normal(0.0, 0.01)
    return slope * t + 0.5 * colored_noise(rng, len(t), dt, 0.3)
