"""The 80 statistical features of a chest window, vectorised over many windows at once.

One implementation serves training and the live service. A window is W samples of
baseline-subtracted pressure (Pa) and microphone level (ADC counts) at the board's 45 Hz.

60 features are the paper's ten statistics (sum, min, max, mean, median, std, variance,
number of peaks, interquartile range, area under the curve) of pressure and mic and of their
first and second time derivatives. Derivatives are central differences (one-sided at the two
ends, ``numpy.gradient``'s rule), so all six series have W samples and are reduced together:
that keeps one window's features at a few dozen array operations, which is what makes the
live classifier fast. The paper does not list the other 20; ours, and why:

- per signal (pressure, mic), 9 each:
  ``rms`` (energy regardless of sign: a pat's mic bursts), ``skew`` (a squeeze rises slowly and
  drops fast; pat blips are one-sided), ``kurtosis`` (impulsive pats vs smooth rubs),
  ``crossings`` (sign changes of the detrended signal per second: rub and pat tempo),
  ``slope`` (linear trend in units per second: a squeeze onset or release),
  ``band_low`` / ``band_mid`` / ``band_high`` (share of spectral energy in 0.5-2 Hz, 2-5 Hz and
  5-22.5 Hz: rub strokes are slow, pats are quick, taps and friction are broadband),
  ``centroid`` (the spectral centre of mass in Hz);
- two joint features: ``corr`` (pressure-mic correlation: a squeeze raises pressure with
  little sound, a pat moves both together) and ``corr_dp_mic`` (correlation of the pressure
  change magnitude with the mic level: pat impacts).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

RATE_HZ: Final = 45.0
# Bumped whenever any feature's definition changes: a model trained on other features is refused.
FEATURE_VERSION: Final = "2"
SIGNALS: Final = ("pressure", "mic")
ORDERS: Final = ("x", "d1", "d2")
STATS: Final = ("sum", "min", "max", "mean", "median", "std", "var", "peaks", "iqr", "auc")
EXTRA_PER_SIGNAL: Final = (
    "rms",
    "skew",
    "kurtosis",
    "crossings",
    "slope",
    "band_low",
    "band_mid",
    "band_high",
    "centroid",
)
JOINT: Final = ("corr", "corr_dp_mic")
BANDS_HZ: Final = ((0.5, 2.0), (2.0, 5.0), (5.0, RATE_HZ / 2 + 0.01))
PEAK_SIGMA: Final = 0.5  # a peak is a local maximum above mean + 0.5 std (noise is not a peak)

FEATURE_NAMES: Final[tuple[str, ...]] = (
    *(f"{sig}_{order}_{stat}" for order in ORDERS for sig in SIGNALS for stat in STATS),
    *(f"{sig}_{extra}" for sig in SIGNALS for extra in EXTRA_PER_SIGNAL),
    *(f"pressure_mic_{j}" for j in JOINT),
)
N_FEATURES: Final = len(FEATURE_NAMES)

FloatArray = NDArray[np.float64]
_EPS = 1e-12


def _ten_stats(x: FloatArray, dt: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The paper's ten statistics along the last axis of ``x`` (..., L) → (..., 10).

    One sort gives min, max and the quartiles (numpy's linear interpolation rule). Also
    returns each series' variance and mean square, which the added statistics reuse.
    """
    length = x.shape[-1]
    srt = np.sort(x, axis=-1)
    total = srt.sum(axis=-1)
    mean = total / length
    mean_sq = (x * x).sum(axis=-1) / length
    var = np.maximum(mean_sq - mean * mean, 0.0)
    std = np.sqrt(var)
    lo, hi, frac = _quartile_plan(length)
    q = srt[..., lo] * (1.0 - frac) + srt[..., hi] * frac  # 25th, 50th, 75th percentiles
    q25, median, q75 = q[..., 0], q[..., 1], q[..., 2]
    mid = x[..., 1:-1]
    is_peak = (
        (mid > x[..., :-2]) & (mid >= x[..., 2:]) & (mid > (mean + PEAK_SIGMA * std)[..., None])
    )
    auc = (total - 0.5 * (x[..., 0] + x[..., -1])) * dt
    stats = np.stack(
        [
            total,
            srt[..., 0],
            srt[..., -1],
            mean,
            median,
            std,
            var,
            is_peak.sum(axis=-1),
            q75 - q25,
            auc,
        ],
        axis=-1,
    )
    return stats, var, mean_sq


@functools.cache
def _quartile_plan(length: int) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
    """Where the quartiles fall in a sorted series of ``length``: numpy's linear rule."""
    pos = np.array([0.25, 0.5, 0.75]) * (length - 1)
    lo = np.floor(pos).astype(np.intp)
    return lo, np.minimum(lo + 1, length - 1), pos - lo


def _gradient(x: FloatArray, rate_hz: float) -> FloatArray:
    """Time derivative along the last axis: central inside, one-sided at the ends."""
    g = np.empty_like(x)
    g[..., 1:-1] = (x[..., 2:] - x[..., :-2]) * (rate_hz / 2.0)
    g[..., 0] = (x[..., 1] - x[..., 0]) * rate_hz
    g[..., -1] = (x[..., -1] - x[..., -2]) * rate_hz
    return g


@dataclass(frozen=True)
class _Plan:
    """Everything about a window length that is the same for every window: the linear maps."""

    mean_slope: FloatArray  # (L, 2): x @ it = [mean, slope]
    detrend: FloatArray  # (L, L): x @ it = x minus its least-squares line
    dft: FloatArray  # (L, 2K): detrended @ it = real and imaginary parts, DC left out
    spectral: FloatArray  # (2K, 5): power @ it = three bands, frequency-weighted, total


@functools.cache
def _plan(length: int) -> _Plan:
    tt = np.arange(length, dtype=np.float64) / RATE_HZ
    tc = tt - tt.mean()
    ones = np.full(length, 1.0 / length)
    mean_slope = np.stack([ones, tc / (tc * tc).sum()], axis=1)
    detrend = np.eye(length) - np.full((length, length), 1.0 / length)
    detrend -= np.outer(tc, tc) / (tc * tc).sum()
    freqs = np.fft.rfftfreq(length, d=1.0 / RATE_HZ)[1:]  # the mean (DC) carries no tempo
    angle = 2.0 * np.pi * np.outer(np.arange(length), np.arange(1, len(freqs) + 1)) / length
    dft = np.concatenate([np.cos(angle), -np.sin(angle)], axis=1)
    bands = [((freqs >= lo) & (freqs < hi)).astype(np.float64) for lo, hi in BANDS_HZ]
    weights = np.stack([*bands, freqs, np.ones_like(freqs)], axis=1)
    return _Plan(mean_slope, detrend, dft, np.concatenate([weights, weights], axis=0))


def _extras(x: FloatArray, var: FloatArray, mean_sq: FloatArray) -> FloatArray:
    """The nine added statistics of each signal: x (n, 2, W) → (n, 2, 9).

    ``var`` and ``mean_sq`` (the variance and mean square of each signal) come from the
    paper's statistics, already computed; detrending and the spectrum are matrix products.
    """
    length = x.shape[-1]
    plan = _plan(length)
    mean_slope = x @ plan.mean_slope
    centred = x - mean_slope[..., :1]
    c2 = centred * centred
    moments = np.stack([c2 * centred, c2 * c2], axis=-2).sum(axis=-1) / length  # m3, m4
    live = var > _EPS
    inv_var = 1.0 / np.where(live, var, 1.0)
    skew = moments[..., 0] * inv_var**1.5
    kurt = moments[..., 1] * inv_var * inv_var - 3.0 * live
    detrended = x @ plan.detrend
    signs = np.signbit(detrended)
    crossings = (signs[..., 1:] != signs[..., :-1]).sum(axis=-1) * (RATE_HZ / (length - 1))
    spectrum = detrended @ plan.dft
    sums = (spectrum * spectrum) @ plan.spectral  # (..., 5)
    shares = sums[..., :4] / (sums[..., 4:5] + _EPS)  # three band shares and the centroid
    first = np.stack([np.sqrt(mean_sq), skew, kurt, crossings, mean_slope[..., 1]], axis=-1)
    return np.concatenate([first, shares], axis=-1)


def _joint(
    series: FloatArray, mean: FloatArray, var: FloatArray, mean_sq: FloatArray
) -> FloatArray:
    """corr(pressure, mic) and corr(|d pressure/dt|, mic) from moments already known; 0 if flat."""
    pressure, mic, dp = series[:, 0], series[:, 1], np.abs(series[:, 2])
    mean_abs_dp = dp.mean(axis=-1)
    cross = np.stack([pressure, dp], axis=1) * mic[:, None]
    cov = cross.mean(axis=-1) - np.stack([mean[:, 0], mean_abs_dp], axis=1) * mean[:, 1:2]
    spread = np.stack([var[:, 0], np.maximum(mean_sq[:, 2] - mean_abs_dp**2, 0.0)], axis=1)
    denom = np.sqrt(spread * var[:, 1:2])
    flat = denom <= _EPS
    out: FloatArray = np.where(flat, 0.0, cov / np.where(flat, 1.0, denom))
    return out


def extract(windows: NDArray[np.floating], rate_hz: float = RATE_HZ) -> FloatArray:
    """Features of ``windows`` (n, W, 2) [pressure, mic] → (n, 80), in FEATURE_NAMES order."""
    if windows.ndim != 3 or windows.shape[2] != 2 or windows.shape[1] < 8:
        raise ValueError(f"windows must be (n, W>=8, 2), got {windows.shape}")
    if rate_hz != RATE_HZ:
        raise ValueError(f"features are defined at {RATE_HZ} Hz, not {rate_hz}")
    dt = 1.0 / rate_hz
    n = windows.shape[0]
    series = np.empty((n, 6, windows.shape[1]), dtype=np.float64)
    series[:, 0:2] = np.moveaxis(windows, 2, 1)
    series[:, 2:4] = _gradient(series[:, 0:2], rate_hz)
    series[:, 4:6] = _gradient(series[:, 2:4], rate_hz)
    x = series[:, 0:2]
    stats, var, mean_sq = _ten_stats(series, dt)
    paper = stats.reshape(n, -1)
    extras = _extras(x, var[:, 0:2], mean_sq[:, 0:2]).reshape(n, -1)
    joint = _joint(series, stats[..., 3], var, mean_sq)
    return np.concatenate([paper, extras, joint], axis=1)
