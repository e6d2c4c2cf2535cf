"""The live stream logic and the offline segmentation, on hand-made signals."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from services.perception.dataset import find_hug, label_segments, segment
from services.perception.recordings import Interval, Recording
from services.perception.stream import ChestStream, Contact, Window

pytestmark = pytest.mark.unit


def hug_signal(n: int = 600, on: int = 100, off: int = 500, rise: float = 60.0) -> np.ndarray:
    rng = np.random.default_rng(0)
    p = 101_000 + rng.normal(0, 1.0, n)
    p[on:off] += rise
    return p


def feed_all(stream: ChestStream, p: np.ndarray, mic: float = 5.0) -> list[tuple[int, object]]:
    out = []
    for i, v in enumerate(p):
        for o in stream.feed(i + 1, i / 45, float(v), mic):
            out.append((i, o))
    return out


def test_contact_on_baseline_windows_then_off() -> None:
    outs = feed_all(ChestStream(), hug_signal())
    contacts = [(i, o) for i, o in outs if isinstance(o, Contact)]
    assert [(o.on, o.baseline_pa is not None) for _, o in contacts] == [
        (True, False),
        (True, True),
        (False, False),
    ]
    assert 100 <= contacts[0][0] <= 104
    assert contacts[1][0] == contacts[0][0] + 150
    assert 500 <= contacts[2][0] <= 510
    baseline = contacts[1][1].baseline_pa  # type: ignore[attr-defined]
    assert abs(baseline - 101_060) < 2
    windows = [o for _, o in outs if isinstance(o, Window)]
    assert windows and all(w.samples.shape == (50, 2) for w in windows)
    ends = [w.end_seq for w in windows]
    assert all(b - a == 10 for a, b in itertools.pairwise(ends))
    assert abs(windows[0].samples[:, 0].mean()) < 2  # baseline subtracted


def test_noise_and_a_small_blip_do_not_toggle_contact() -> None:
    p = hug_signal(rise=0.0)
    p[300:302] += 40  # two samples: shorter than the on hysteresis
    outs = feed_all(ChestStream(), p)
    assert not [o for _, o in outs if isinstance(o, Contact)]


def test_a_sequence_gap_is_marked_on_the_windows_that_hold_it() -> None:
    stream = ChestStream()
    p = hug_signal()
    outs = []
    for i, v in enumerate(p):
        seq = i + 1 + (3 if i >= 350 else 0)  # three samples lost at 350
        outs += stream.feed(seq, i / 45, float(v), 5.0)
    windows = [o for o in outs if isinstance(o, Window)]
    assert any(w.gap for w in windows)
    assert not any(w.gap for w in windows if w.end_seq < 350)
    assert stream.gaps == 1


def rec(p: np.ndarray, intervals: tuple[Interval, ...]) -> Recording:
    t = np.arange(len(p)) / 45
    return Recording("H1", "P1", "rub", t, p, np.full(len(p), 5.0), intervals, ())


def test_offline_hug_matches_the_live_rule() -> None:
    span = find_hug(rec(hug_signal(), ()))
    assert span is not None
    assert 100 <= span.start <= 102 and 500 <= span.end <= 503
    assert abs(span.baseline_pa - 101_060) < 2


def test_segment_labels_follow_the_overlap_threshold() -> None:
    r = rec(hug_signal(), (Interval(7.0, 9.0, "rub"), Interval(9.0, 10.0, "squeeze-pat")))
    spans = [find_hug(r)]
    seg = segment([r], spans, 50, 37)
    assert seg.t1[0] >= 250 / 45  # the first window once the baseline is taken, as live
    assert np.allclose(np.diff(seg.t1), 13 / 45)
    labels = label_segments(seg, [r], 0.75)
    inside = (seg.t0 >= 7.0) & (seg.t1 <= 9.0)
    assert set(labels[inside]) == {"rub"}
    assert set(labels[seg.t1 < 7.0]) == {"hold"}
    assert "squeeze" in set(labels)  # the combined gesture counts as a squeeze
    half = label_segments(seg, [r], 0.25)
    assert (half != "hold").sum() > (labels != "hold").sum()


def test_a_regrip_keeps_the_hug_and_the_estimates_resume_at_once() -> None:
    """Hands off for 0.4 s and back: the same hug, its baseline kept, a window within a few
    samples (a new 150-sample baseline would leave the robot 3.3 s without a word, which its
    staleness rule releases on)."""
    p = hug_signal(n=900, on=100, off=800)
    p[400:418] -= 60  # 18 samples = 0.4 s with the hands off
    stream = ChestStream()
    outs = feed_all(stream, p)
    contacts = [(i, o) for i, o in outs if isinstance(o, Contact)]
    assert [(o.on, o.baseline_pa is not None) for _, o in contacts] == [
        (True, False),
        (True, True),
        (False, False),
        (True, True),  # back, with the first baseline: no new one is taken
        (False, False),
    ]
    assert contacts[3][1].baseline_pa == contacts[1][1].baseline_pa  # type: ignore[attr-defined]
    back = contacts[3][0]
    first_after = min(i for i, o in outs if isinstance(o, Window) and i >= back)
    assert first_after - back <= 1
    assert stream.rejoined == 1


def test_hands_back_after_longer_than_rejoin_start_a_new_hug() -> None:
    p = hug_signal(n=1200, on=100, off=1100)
    p[400:490] -= 60  # 2 s off: a new hug, a new baseline
    outs = feed_all(ChestStream(), p)
    contacts = [(o.on, o.baseline_pa is not None) for _, o in outs if isinstance(o, Contact)]
    assert contacts[3:5] == [(True, False), (True, True)]
