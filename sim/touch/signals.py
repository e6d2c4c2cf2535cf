"""Small vectorised building blocks for the chamber signals (numpy only)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def smoothstep(x: FloatArray) -> FloatArray:
    """0 below 0, 1 above 1, a C1-smooth cubic between: how a force builds up and fades."""
    c = np.clip(x, 0.0, 1.0)
    return c * c * (3.0 - 2.0 * c)


def ramp(t: FloatArray, start: float, duration: float) -> FloatArray:
    """Smooth step from 0 to 1 starting at `start` and taking `duration` seconds."""
    return smoothstep((t - start) / max(duration, 1e-6))


def window(t: FloatArray, start: float, end: float, rise: float, fall: float) -> FloatArray:
    """1 between the ramps, 0 outside [start, end]: the envelope of one gesture bout."""
    rise = min(rise, 0.5 * (end - start))
    fall = min(fall, 0.5 * (end - start))
    return ramp(t, start, rise) - ramp(t, end - fall, fall)


def colored_noise(rng: np.random.Generator, n: int, dt: float, corner_hz: float) -> FloatArray:
    """Unit-variance Gaussian noise low-passed at `corner_hz` (first-order magnitude shape).

    Shaped in the frequency domain so it needs no per-sample loop; used for sway, slow
    amplitude drift and tempo wander.
    """
    if n < 2:
        return np.zeros(n)
    spectrum = np.fft.rfft(rng.standard_normal(n))
    freqs = np.fft.rfftfreq(n, dt)
    spectrum *= 1.0 / np.sqrt(1.0 + (freqs / corner_hz) ** 2)
    spectrum[0] = 0.0
    out = np.fft.irfft(spectrum, n)
    std = float(out.std())
    return out / std if std > 0 else out


def jittered_phase(
    rng: np.random.Generator, n: int, dt: float, freq_hz: float, jitter: float
) -> FloatArray:
    """Phase (rad) of a quasi-periodic motion whose frequency wanders by `jitter` (log units)."""
    inst = freq_hz * np.exp(jitter * colored_noise(rng, n, dt, 0.4))
    return 2.0 * np.pi * np.cumsum(inst) * dt + rng.uniform(0.0, 2.0 * np.pi)


def renewal_times(
    rng: np.random.Generator, start: float, end: float, rate_hz: float, jitter: float
) -> FloatArray:
    """Event times in [start, end) with mean rate `rate_hz` and log-normal interval jitter."""
    if end <= start or rate_hz <= 0:
        return np.zeros(0)
    count = int(np.ceil((end - start) * rate_hz * 2.0)) + 4
    intervals = np.exp(jitter * rng.standard_normal(count) - 0.5 * jitter**2) / rate_hz
    first = start + rng.uniform(0.0, 0.5) / rate_hz
    times = first + np.concatenate(([0.0], np.cumsum(intervals[:-1])))
    return times[times < end]


def lognormal(rng: np.random.Generator, sigma: float) -> float:
    """A positive factor with median 1 and log-spread `sigma`."""
    return float(np.exp(sigma * rng.standard_normal()))
