"""The simulated back chamber keeps the paper's facts, the parts' limits and its determinism.

Statistics are measured the way the paper's pipeline sees the data: baseline = median of the
first 150 samples after hug start, subtracted from each contiguous run of one truth label.
"""

from __future__ import annotations

import itertools
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np
import pytest

from sim.touch import (
    INSTRUCTED_ACTIONS,
    Action,
    Chamber,
    HugScript,
    HugTrace,
    Label,
    Person,
    Segment,
    SensorSpec,
    Style,
    Variability,
    endless_session,
    instructed_hug_script,
    iter_samples,
    sample_person,
    simulate_hug,
)
from sim.touch.ambient import room_sound_rms
from sim.touch.person import NoiseTiming, Room
from sim.touch.stats import BASELINE_SAMPLES, RunStats, mean_by_label, run_stats, spread_table
from tests.helpers.fingerprint import fingerprint, golden

pytestmark = pytest.mark.unit

USERS = 40


@dataclass
class Subject:
    person: Person
    traces: list[HugTrace]
    runs: list[RunStats]

    def mean(self, label: Label, field: str) -> float:
        return mean_by_label(self.runs, field)[label]


def _population(variability: Variability, seed: int, users: int = USERS) -> list[Subject]:
    """Each user does one hug per instructed action (robot responding with a squeeze)."""
    out = []
    for u in range(users):
        person = sample_person(
            np.random.default_rng([seed, u]), variability, Style.TYPICAL, person_id=f"U{u}"
        )
        traces = []
        for k, action in enumerate(INSTRUCTED_ACTIONS):
            rng = np.random.default_rng([seed, u, k])
            traces.append(simulate_hug(person, instructed_hug_script(person, action, rng), rng))
        runs = [r for t in traces for r in run_stats(t.pressure_pa, t.mic, t.label, t.contact)]
        out.append(Subject(person, traces, runs))
    return out


@pytest.fixture(scope="module")
def population() -> list[Subject]:
    return _population(Variability(), seed=7)


def _pooled(subjects: list[Subject], field: str) -> dict[Label, float]:
    return mean_by_label((r for s in subjects for r in s.runs), field)


def test_sample_rate_is_45_hz_on_whole_milliseconds(population: list[Subject]) -> None:
    for trace in population[0].traces:
        steps = np.diff(trace.t)
        assert np.all(steps > 0)
        assert abs(np.median(steps) - 1 / 45) < 0.0015
        assert abs((len(trace) - 1) / (trace.t[-1] - trace.t[0]) - 45.0) < 0.2
        assert np.allclose(trace.t * 1000, np.round(trace.t * 1000))


def test_values_stay_within_the_parts_ranges(population: list[Subject]) -> None:
    for trace in (t for s in population for t in s.traces):
        assert trace.mic.dtype.kind == "i"
        assert trace.mic.min() >= 0
        assert trace.mic.max() <= 1023
        assert trace.pressure_pa.min() > 95_000
        assert trace.pressure_pa.max() < 110_000
        assert len(trace.label) == len(trace.contact) == len(trace.t) == len(trace.mic)


def test_pressure_is_quantised_like_a_bme680_at_1x_oversampling(
    population: list[Subject],
) -> None:
    spec = SensorSpec()
    assert spec.pressure_step_pa == pytest.approx(2.88)
    assert SensorSpec(pressure_oversampling=16).pressure_step_pa == pytest.approx(0.18)
    assert spec.pressure_noise_pa > SensorSpec(pressure_oversampling=16).pressure_noise_pa
    trace = population[0].traces[0]
    levels = np.unique(trace.pressure_pa)
    assert np.all(levels == np.floor(levels))  # Adafruit's uint32 pascals
    k = np.round(levels / 2.88)
    on_grid = [np.floor((k + d) * 2.88) == levels for d in (-1, 0, 1)]
    assert np.all(np.logical_or.reduce(on_grid))
    assert np.diff(levels).min() >= 2.0


def test_same_seed_same_hug_other_seed_other_hug() -> None:
    person = sample_person(np.random.default_rng(3))
    script = instructed_hug_script(person, Action.PAT, np.random.default_rng(4))
    a = simulate_hug(person, script, np.random.default_rng(5))
    b = simulate_hug(person, script, np.random.default_rng(5))
    c = simulate_hug(person, script, np.random.default_rng(6))
    for name in ("t", "pressure_pa", "mic", "label", "contact"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.pressure_pa, c.pressure_pa)
    assert sample_person(np.random.default_rng(3)) == person


def test_hands_landing_and_leaving_move_the_pressure(population: list[Subject]) -> None:
    """Contact onset is a clear pressure rise; after release the pressure is back down."""
    for subject in population:
        for trace in subject.traces:
            on = np.flatnonzero(trace.contact)
            first, last = int(on[0]), int(on[-1])
            rest = np.median(trace.pressure_pa[:first])
            held = np.median(trace.pressure_pa[first + 25 : first + 70])
            after = np.median(trace.pressure_pa[last + 25 :])
            assert held - rest > 3 * SensorSpec().pressure_noise_pa
            assert after < rest + 0.25 * (held - rest)


def test_instructed_hugs_hold_still_for_the_baseline() -> None:
    person = sample_person(np.random.default_rng(11))
    for seed, action in itertools.product(range(10), INSTRUCTED_ACTIONS):
        rng = np.random.default_rng(seed)
        trace = simulate_hug(person, instructed_hug_script(person, action, rng), rng)
        start = int(np.flatnonzero(trace.contact)[0])
        assert np.all(trace.label[start : start + BASELINE_SAMPLES] == Label.HOLD)
        touching = trace.contact.sum() / 45.0
        assert 14.0 < touching < 32.0


def test_squeeze_raises_pressure_far_more_than_rub(population: list[Subject]) -> None:
    squeeze = np.array([s.mean(Label.SQUEEZE, "pressure_mean") for s in population])
    rub = np.array([s.mean(Label.RUB, "pressure_mean") for s in population])
    assert np.median(squeeze / np.maximum(rub, 1.0)) > 5.0
    assert np.mean(squeeze > 3 * rub) > 0.85
    pooled = _pooled(population, "pressure_mean")
    assert pooled[Label.SQUEEZE] > 8 * abs(pooled[Label.RUB])


def test_pat_sounds_far_louder_than_rub(population: list[Subject]) -> None:
    peak = _pooled(population, "mic_p95")
    mean = _pooled(population, "mic_mean")
    assert peak[Label.PAT] > 3.5 * peak[Label.RUB]
    assert mean[Label.PAT] > 1.3 * mean[Label.RUB]
    per_user = [
        s.mean(Label.PAT, "mic_p95") > 1.5 * s.mean(Label.RUB, "mic_p95") for s in population
    ]
    assert np.mean(per_user) > 0.85


def test_rub_and_pat_pressure_look_alike(population: list[Subject]) -> None:
    std = _pooled(population, "pressure_std")
    mean = _pooled(population, "pressure_mean")
    assert 0.6 < std[Label.PAT] / std[Label.RUB] < 1.6
    assert abs(mean[Label.PAT] - mean[Label.RUB]) < 0.15 * mean[Label.SQUEEZE]


def test_squeeze_and_rub_sound_alike(population: list[Subject]) -> None:
    mic = _pooled(population, "mic_mean")
    assert 0.6 < mic[Label.SQUEEZE] / mic[Label.RUB] < 1.6
    assert mic[Label.RUB] > mic[Label.HOLD] + 10


def test_users_differ_a_lot(population: list[Subject]) -> None:
    """Between-user spread of squeeze amplitude dominates the within-user spread."""
    per_run = [[r.pressure_mean for r in s.runs if r.label is Label.SQUEEZE] for s in population]
    user_means = np.array([np.mean(runs) for runs in per_run])
    within = np.mean([np.var(runs) for runs in per_run])
    between = np.var(user_means)
    assert user_means.std() / user_means.mean() > 0.4
    assert between / (between + within) > 0.5
    assert user_means.max() > 4 * user_means.min()
    print()
    print(spread_table([(s.person.person_id, s.person.style.value, s.runs) for s in population]))


def _one_user(style: Style, seed: int = 21) -> Subject:
    person = sample_person(np.random.default_rng(seed), Variability(), style)
    traces = []
    for k, action in enumerate(INSTRUCTED_ACTIONS * 2):
        rng = np.random.default_rng([seed, k])
        traces.append(simulate_hug(person, instructed_hug_script(person, action, rng), rng))
    runs = [r for t in traces for r in run_stats(t.pressure_pa, t.mic, t.label, t.contact)]
    return Subject(person, traces, runs)


def test_named_styles_behave_as_the_paper_describes(population: list[Subject]) -> None:
    typical_squeeze = np.median([s.mean(Label.SQUEEZE, "pressure_mean") for s in population])
    typical_pat = np.median([s.mean(Label.PAT, "mic_p95") for s in population])
    light = _one_user(Style.LIGHT_PRESSER)
    assert light.mean(Label.SQUEEZE, "pressure_mean") < 0.3 * typical_squeeze
    reapply = _one_user(Style.REAPPLY_SQUEEZER)
    assert reapply.mean(Label.SQUEEZE, "pressure_mean") < 0.5 * typical_squeeze
    patter = _one_user(Style.STRONG_PATTER)
    assert patter.mean(Label.PAT, "mic_p95") > 1.5 * typical_pat
    for trace in patter.traces:
        squeezes = [s for s in trace.segments if s.action is Action.SQUEEZE]
        assert len(squeezes) <= 1


def test_combiners_squeeze_during_rubs_and_pats() -> None:
    v = Variability()
    combiner = sample_person(np.random.default_rng(5), v, Style.TYPICAL, combines=True)
    other = replace(combiner, combine_prob=0.0)
    seen: dict[str, set[Action]] = {"combiner": set(), "other": set()}
    for name, person in (("combiner", combiner), ("other", other)):
        for seed, action in itertools.product(range(6), (Action.RUB, Action.PAT)):
            script = instructed_hug_script(person, action, np.random.default_rng(seed))
            seen[name] |= {s.action for s in script.segments}
    assert {Action.SQUEEZE_RUB, Action.SQUEEZE_PAT} <= seen["combiner"]
    assert not {Action.SQUEEZE_RUB, Action.SQUEEZE_PAT} & seen["other"]


def test_regrip_takes_the_hands_off_briefly() -> None:
    person = sample_person(np.random.default_rng(8), Variability(), Style.TYPICAL)
    script = HugScript(
        (
            Segment(Action.IDLE, 1.0),
            Segment(Action.HOLD, 4.0),
            Segment(Action.REGRIP, 0.8),
            Segment(Action.SQUEEZE, 4.0),
            Segment(Action.HOLD, 2.0),
            Segment(Action.IDLE, 1.0),
        )
    )
    trace = simulate_hug(person, script, np.random.default_rng(9))
    off = (trace.t > 5.3) & (trace.t < 5.75)
    assert not trace.contact[off].any()
    assert np.all(trace.label[off] == Label.HOLD)
    rest = np.median(trace.pressure_pa[trace.t < 0.9])
    held = np.median(trace.pressure_pa[(trace.t > 3.0) & (trace.t < 4.8)])
    assert np.median(trace.pressure_pa[off]) - rest < 0.35 * (held - rest)


def test_a_body_shift_sounds_like_a_rub_but_is_a_hold() -> None:
    person = sample_person(np.random.default_rng(12), Variability(), Style.TYPICAL)
    segments = (Action.IDLE, Action.HOLD, Action.SHIFT, Action.HOLD, Action.IDLE)
    script = HugScript(tuple(Segment(a, d) for a, d in zip(segments, (1, 5, 2, 3, 1), strict=True)))
    trace = simulate_hug(person, script, np.random.default_rng(13))
    shifting = (trace.t > 6.5) & (trace.t < 7.5)
    holding = (trace.t > 3.5) & (trace.t < 5.5)
    assert np.all(trace.label[shifting] == Label.HOLD)
    assert trace.mic[shifting].mean() > trace.mic[holding].mean() + 5


def test_construction_noise_is_loud_and_broadband_on_the_mic() -> None:
    quiet = _population(Variability(), seed=3, users=6)
    loud = _population(Variability(construction=1.0), seed=3, users=6)
    quiet_hold = _pooled(quiet, "mic_p95")[Label.HOLD]
    loud_hold = _pooled(loud, "mic_p95")[Label.HOLD]
    assert loud_hold > 3 * quiet_hold
    assert all(s.person.chamber.room.value == "construction" for s in loud)


def test_overlap_knob_blurs_the_classes_smoothly() -> None:
    ratios = []
    for overlap in (0.0, 0.5, 1.0):
        pop = _population(Variability(overlap=overlap), seed=17, users=16)
        p = _pooled(pop, "pressure_mean")
        m = _pooled(pop, "mic_p95")
        ratios.append((p[Label.SQUEEZE] / p[Label.RUB], m[Label.PAT] / m[Label.RUB]))
    squeeze_rub = [r[0] for r in ratios]
    pat_rub = [r[1] for r in ratios]
    assert squeeze_rub[0] > squeeze_rub[1] > squeeze_rub[2]
    assert pat_rub[0] > pat_rub[1] > pat_rub[2]
    with pytest.raises(ValueError, match="overlap"):
        Variability(overlap=1.5)


def test_iter_samples_walks_the_arrays(population: list[Subject]) -> None:
    trace = population[0].traces[1]
    samples = list(iter_samples(trace))
    assert len(samples) == len(trace)
    assert samples[10].pressure_pa == trace.pressure_pa[10]
    assert samples[10].mic == trace.mic[10]
    assert samples[10].label is Label(int(trace.label[10]))


def test_endless_session_alternates_idle_and_hugs_on_one_clock() -> None:
    stream = endless_session(np.random.default_rng(2), idle_s=(2.0, 4.0))
    samples = list(itertools.islice(stream, 45 * 90))
    t = np.array([s.t for s in samples])
    contact = np.array([s.contact for s in samples])
    assert np.all(np.diff(t) > 0)
    assert abs(np.median(np.diff(t)) - 1 / 45) < 0.0015
    switches = np.count_nonzero(np.diff(contact.astype(int)))
    assert switches >= 2
    idle = np.array([s.pressure_pa for s in samples])[~contact]
    assert np.ptp(idle) < 200


def test_default_knobs_draw_the_same_people_and_session_as_before() -> None:
    """Fingerprints taken before the force, share and noise-timing knobs existed
    (tests/golden/touch_fingerprints.json)."""
    before = golden("touch_fingerprints.json")
    items: list[tuple[str, object]] = []
    for seed in range(300):
        values = sample_person(np.random.default_rng(seed)).to_dict()
        values["chamber"].pop("noise_timing")  # the field that came later
        items.append(("person", values))
    people = fingerprint(items)
    assert people.matches(before["people"]["exact"], before["people"]["sums"]), people
    stream = endless_session(
        np.random.default_rng(4), Variability(construction=0.5), idle_s=(2.0, 3.0)
    )
    session = fingerprint(("sample", s) for s in itertools.islice(stream, 45 * 120))
    assert session.matches(before["session"]["exact"], before["session"]["sums"]), session


def _held_above_rest(trace: HugTrace) -> float:
    """Median pressure of the baseline hold above the untouched chamber."""
    first = int(np.flatnonzero(trace.contact)[0])
    rest = np.median(trace.pressure_pa[:first])
    return float(np.median(trace.pressure_pa[first + 27 : first + BASELINE_SAMPLES]) - rest)


def test_force_scales_the_populations_contact_pressure() -> None:
    held: dict[float, list[float]] = {1.0: [], 0.5: []}
    for force, u in itertools.product(held, range(24)):
        person = sample_person(np.random.default_rng([31, u]), Variability(force=force))
        rng = np.random.default_rng([32, u])
        trace = simulate_hug(person, instructed_hug_script(person, Action.HOLD, rng), rng)
        held[force].append(_held_above_rest(trace))
    assert 0.4 < np.median(held[0.5]) / np.median(held[1.0]) < 0.6
    for style in (Style.TYPICAL, Style.REAPPLY_SQUEEZER):
        weak, full = (
            sample_person(np.random.default_rng(33), Variability(force=f), style)
            for f in (0.5, 1.0)
        )
        assert weak.strength == pytest.approx(0.5 * full.strength)
        assert weak.contact_pa == pytest.approx(0.5 * full.contact_pa)
        assert weak.rub_friction_rms < full.rub_friction_rms
        assert weak.pat_impact_p2p < full.pat_impact_p2p
    light = sample_person(np.random.default_rng(33), Variability(force=0.5), Style.LIGHT_PRESSER)
    assert light.strength < 0.45  # P13's own level, whatever the population's force
    with pytest.raises(ValueError, match="force"):
        Variability(force=0.0)


def test_style_shares_set_the_styles_drawn() -> None:
    v = Variability(light_share=0.3, reapply_share=0.2, strong_patter_share=0.1)
    drawn = Counter(sample_person(np.random.default_rng([41, s]), v).style for s in range(600))
    expected = {
        Style.TYPICAL: 0.4,
        Style.LIGHT_PRESSER: 0.3,
        Style.REAPPLY_SQUEEZER: 0.2,
        Style.STRONG_PATTER: 0.1,
    }
    for style, share in expected.items():
        assert abs(drawn[style] / 600 - share) < 0.06, style  # about 3 binomial SDs
    none = Variability(light_share=0.0, reapply_share=0.0, strong_patter_share=0.0)
    assert {sample_person(np.random.default_rng(s), none).style for s in range(100)} == {
        Style.TYPICAL
    }
    with pytest.raises(ValueError, match="at most 1"):
        Variability(light_share=0.6, reapply_share=0.5)
    with pytest.raises(ValueError, match="light_share"):
        Variability(light_share=-0.1)


def _noisy_room(timing: NoiseTiming, seed: int) -> Chamber:
    person = sample_person(np.random.default_rng(seed), Variability(construction=1.0))
    return replace(person.chamber, noise_timing=timing)


@pytest.mark.parametrize("seed", range(40))
def test_noise_timing_places_the_bursts_around_the_baseline(seed: int) -> None:
    t = np.arange(0, 30.0, 1 / 45)
    landing = float(np.random.default_rng(seed).uniform(0.5, 2.0))
    window = (t >= landing) & (t < landing + BASELINE_SAMPLES / 45)
    later = (t >= landing + 5.0) & (t < landing + 14.0)
    levels = {}
    for timing in NoiseTiming:
        chamber = _noisy_room(timing, seed)
        rms = room_sound_rms(np.random.default_rng(seed), t, chamber, landing)
        quiet = 3 * chamber.room_noise_rms
        levels[timing] = (np.mean(rms[window] > quiet), np.mean(rms[later] > quiet))
    assert levels[NoiseTiming.BASELINE][0] == 1.0  # the whole baseline window
    assert levels[NoiseTiming.GESTURES][0] == 0.0  # none of it
    assert levels[NoiseTiming.BASELINE][1] > 0.1
    assert levels[NoiseTiming.GESTURES][1] > 0.1


def test_construction_is_heard_not_felt() -> None:
    person = sample_person(np.random.default_rng(51), Variability(), Style.TYPICAL)
    script = instructed_hug_script(person, Action.RUB, np.random.default_rng(52))
    quiet = simulate_hug(person, script, np.random.default_rng(53))
    loud = simulate_hug(
        replace(
            person,
            chamber=replace(
                person.chamber, room=Room.CONSTRUCTION, noise_timing=NoiseTiming.BASELINE
            ),
        ),
        script,
        np.random.default_rng(53),
    )
    start = int(np.flatnonzero(quiet.contact)[0])
    baseline = slice(start, start + BASELINE_SAMPLES)
    assert np.median(loud.mic[baseline]) > np.median(quiet.mic[baseline]) + 20
    assert (
        np.median(np.abs(loud.pressure_pa - quiet.pressure_pa)) < 3 * SensorSpec().pressure_noise_pa
    )
