"""The 80 features against plain reference computations, one window at a time."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from services.perception.features import FEATURE_NAMES, N_FEATURES, RATE_HZ, extract

pytestmark = pytest.mark.unit


def reference(window: np.ndarray) -> dict[str, float]:
    """Each feature computed the obvious way (slow, one window)."""
    dt = 1.0 / RATE_HZ
    out: dict[str, float] = {}
    series = {}
    for j, sig in enumerate(("pressure", "mic")):
        x = window[:, j]
        d1 = np.gradient(x, dt)
        series[(sig, "x")], series[(sig, "d1")], series[(sig, "d2")] = x, d1, np.gradient(d1, dt)
    for (sig, order), v in series.items():
        mean, std = v.mean(), v.std()
        peaks = sum(
            1
            for i in range(1, len(v) - 1)
            if v[i] > v[i - 1] and v[i] >= v[i + 1] and v[i] > mean + 0.5 * std
        )
        q25, q75 = np.percentile(v, [25, 75])
        out.update(
            {
                f"{sig}_{order}_sum": v.sum(),
                f"{sig}_{order}_min": v.min(),
                f"{sig}_{order}_max": v.max(),
                f"{sig}_{order}_mean": mean,
                f"{sig}_{order}_median": np.median(v),
                f"{sig}_{order}_std": std,
                f"{sig}_{order}_var": v.var(),
                f"{sig}_{order}_peaks": peaks,
                f"{sig}_{order}_iqr": q75 - q25,
                f"{sig}_{order}_auc": np.trapezoid(v, dx=dt),
            }
        )
    t = np.arange(len(window)) / RATE_HZ
    for sig in ("pressure", "mic"):
        x = series[(sig, "x")]
        slope = np.polyfit(t, x, 1)[0]
        det = x - x.mean() - slope * (t - t.mean())
        power = np.abs(np.fft.rfft(det)) ** 2
        freqs = np.fft.rfftfreq(len(x), dt)
        total = power[1:].sum()
        out.update(
            {
                f"{sig}_rms": np.sqrt(np.mean(x**2)),
                f"{sig}_skew": stats.skew(x),
                f"{sig}_kurtosis": stats.kurtosis(x),
                f"{sig}_crossings": np.count_nonzero(np.diff(np.signbit(det)))
                * RATE_HZ
                / (len(x) - 1),
                f"{sig}_slope": slope,
                f"{sig}_band_low": power[(freqs >= 0.5) & (freqs < 2)].sum() / total,
                f"{sig}_band_mid": power[(freqs >= 2) & (freqs < 5)].sum() / total,
                f"{sig}_band_high": power[(freqs >= 5)].sum() / total,
                f"{sig}_centroid": (power[1:] * freqs[1:]).sum() / total,
            }
        )
    p, m = series[("pressure", "x")], series[("mic", "x")]
    out["pressure_mic_corr"] = np.corrcoef(p, m)[0, 1]
    out["pressure_mic_corr_dp_mic"] = np.corrcoef(np.abs(series[("pressure", "d1")]), m)[0, 1]
    return out


def test_eighty_named_features() -> None:
    assert N_FEATURES == 80 == len(set(FEATURE_NAMES))


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("length", [50, 75, 100])
def test_features_match_the_reference(seed: int, length: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.arange(length) / RATE_HZ
    window = np.stack(
        [
            200 * np.sin(2 * np.pi * 1.3 * t) + rng.normal(0, 5, length) + 40 * t,
            rng.gamma(2.0, 20.0, length),
        ],
        axis=1,
    )
    got = extract(window[None])[0]
    ref = reference(window)
    for name, value in zip(FEATURE_NAMES, got, strict=True):
        assert value == pytest.approx(ref[name], rel=1e-7, abs=1e-7), name


def test_many_windows_at_once_equal_one_at_a_time() -> None:
    windows = np.random.default_rng(3).normal(size=(7, 50, 2)) * [100.0, 30.0]
    together = extract(windows)
    for i in range(7):
        assert np.allclose(together[i], extract(windows[i : i + 1])[0])


def test_flat_signals_give_finite_features() -> None:
    assert np.isfinite(extract(np.zeros((2, 50, 2)))).all()


def test_bad_shapes_are_refused() -> None:
    with pytest.raises(ValueError, match="windows must be"):
        extract(np.zeros((50, 2)))
    with pytest.raises(ValueError, match="45"):
        extract(np.zeros((1, 50, 2)), rate_hz=100.0)
