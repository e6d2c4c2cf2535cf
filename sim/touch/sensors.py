"""The real parts between the chamber and the serial line: BME680, MAX4466 and a 10-bit ADC.

Numbers and where they come from (see docs/touch-model.md for the long version):

* **BME680 resolution.** The datasheet's 0.18 Pa is the resolution of the 20-bit output
  (IIR filter on, or 16x oversampling). With the filter off the output has
  16 + (osrs_p - 1) bits, so at 1x oversampling one step is 16 x 0.18 = 2.88 Pa (the BMP280,
  same Bosch family, lists 2.62 Pa at 1x). Adafruit's library then stores the compensated
  reading as ``uint32_t pressure`` in whole pascals, which truncates.
* **BME680 noise.** Bosch's BMP280 table of use cases gives 26.4 cm RMS altitude noise at 1x
  oversampling, filter off, i.e. about 3.2 Pa (1 m is about 12 Pa near sea level); noise falls
  roughly as the square root of the oversampling ratio.
* **45 Hz.** The paper's Arduino Mega sends about 45 samples a second; the board stamps each
  line with ``millis()``, so times are whole milliseconds with a little loop jitter.
* **Microphone.** The MAX4466 output is biased at mid-supply and swings rail to rail, so the
  peak-to-peak of one sample interval lies in 0..1023 ADC counts and clips at 1023. Noise-like
  sound (friction, room noise) has a peak-to-peak of about five times its RMS over the
  ~100-200 ``analogRead`` calls that fit in 22 ms; the electronics alone give a few counts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

SAMPLE_RATE_HZ = 45.0
BME680_STEP_20BIT_PA = 0.18
BMP_NOISE_1X_PA = 3.2
ADC_MAX = 1023


@dataclass(frozen=True)
class SensorSpec:
    """How the chest board samples and quantises; defaults mirror ARCHITECTURE.md's firmware."""

    rate_hz: float = SAMPLE_RATE_HZ
    timing_jitter_ms: float = 0.8
    pressure_oversampling: int = 1
    pressure_integer_pa: bool = True
    mic_floor_rms: float = 0.7
    mic_crest: float = 5.0

    def __post_init__(self) -> None:
        if self.pressure_oversampling not in (1, 2, 4, 8, 16):
            raise ValueError("BME680 oversampling is one of 1, 2, 4, 8, 16")
        if self.rate_hz <= 0:
            raise ValueError("rate_hz must be positive")

    @property
    def pressure_step_pa(self) -> float:
        """One LSB of the unfiltered pressure output at this oversampling."""
        extra_bits = int(math.log2(self.pressure_oversampling))
        return BME680_STEP_20BIT_PA * 2.0 ** (4 - extra_bits)

    @property
    def pressure_noise_pa(self) -> float:
        """RMS sensor noise at this oversampling (white, sample to sample)."""
        return BMP_NOISE_1X_PA / math.sqrt(self.pressure_oversampling)


def read_pressure(
    absolute_pa: FloatArray, spec: SensorSpec, rng: np.random.Generator
) -> FloatArray:
    """What the BME680 + Adafruit library report for the true chamber pressure."""
    noisy = absolute_pa + spec.pressure_noise_pa * rng.standard_normal(absolute_pa.shape)
    step = spec.pressure_step_pa
    quantised = np.round(noisy / step) * step
    if spec.pressure_integer_pa:
        return np.floor(quantised)
    return np.round(quantised, 3)


def read_mic(
    acoustic_rms: FloatArray,
    impulse_p2p: FloatArray,
    gain: float,
    spec: SensorSpec,
    rng: np.random.Generator,
) -> NDArray[np.int16]:
    """Peak-to-peak ADC counts of one sample interval.

    `acoustic_rms` is the RMS of all noise-like sound at unit gain (sources already summed in
    power), `impulse_p2p` the peak-to-peak of transients (pats, thumps) at unit gain.
    """
    crest = np.clip(
        spec.mic_crest * (1.0 + 0.12 * rng.standard_normal(acoustic_rms.shape)), 2.5, None
    )
    noise_p2p = np.sqrt(spec.mic_floor_rms**2 + (gain * acoustic_rms) ** 2) * crest
    total = np.sqrt(noise_p2p**2 + (gain * impulse_p2p) ** 2)
    return np.clip(np.round(total), 0, ADC_MAX).astype(np.int16)


def timestamps(n: int, spec: SensorSpec, rng: np.random.Generator, t0: float = 0.0) -> FloatArray:
    """Board times in seconds: whole milliseconds, each a little late (loop jitter), increasing."""
    nominal_ms = (t0 + np.arange(n) / spec.rate_hz) * 1000.0
    ms = np.round(nominal_ms + spec.timing_jitter_ms * np.abs(rng.standard_normal(n)))
    index = np.arange(n)
    ms = np.maximum.accumulate(ms - index) + index
    return np.asarray(ms / 1000.0, dtype=np.float64)
