"""The elicitation-study corpus: design balance, annotations, files that read back the same."""

from __future__ import annotations

import itertools
import json
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from common.cli import main
from sim.touch import (
    INSTRUCTED_ACTIONS,
    LABEL_NAMES,
    ROBOT_RESPONSES,
    Action,
    Corpus,
    HugRecord,
    Style,
    Variability,
    balanced_latin_square,
    generate_corpus,
    read_corpus,
    study_plan,
    write_corpus,
)
from sim.touch.annotate import HUG
from sim.touch.corpus import corpus_styles, corpus_users
from sim.touch.labels import ACTIVE_LABELS
from sim.touch.person import NoiseTiming
from sim.touch.populations import POPULATIONS, population
from sim.touch.stats import BASELINE_SAMPLES
from tests.helpers.fingerprint import Fingerprint, fingerprint, golden

pytestmark = pytest.mark.unit


def _same_corpus(a: Corpus, b: Corpus) -> None:
    assert a.seed == b.seed
    assert a.variability == b.variability
    assert a.sensor == b.sensor
    assert a.users == b.users
    assert len(a.hugs) == len(b.hugs)
    for x, y in zip(a.hugs, b.hugs, strict=True):
        assert (x.hug_id, x.user_id, x.index, x.instructed, x.response) == (
            y.hug_id,
            y.user_id,
            y.index,
            y.instructed,
            y.response,
        )
        for name in ("t", "pressure_pa", "mic", "label", "contact"):
            left, right = getattr(x, name), getattr(y, name)
            assert left.dtype == right.dtype
            assert np.array_equal(left, right), name
        assert x.annotations == y.annotations
        assert x.truth == y.truth


def test_williams_square_is_balanced_for_order_and_carryover() -> None:
    square = balanced_latin_square(4)
    assert all(sorted(row) == [0, 1, 2, 3] for row in square)
    assert all(sorted(col) == [0, 1, 2, 3] for col in zip(*square, strict=True))
    pairs = Counter(p for row in square for p in itertools.pairwise(row))
    assert len(pairs) == 12
    assert set(pairs.values()) == {1}
    with pytest.raises(ValueError, match="even"):
        balanced_latin_square(3)


def test_32_users_see_every_pairing_once_in_balanced_orders() -> None:
    plans = [study_plan(u, 16) for u in range(32)]
    group_orders = [[plan[4 * g][0] for g in range(4)] for plan in plans]
    for plan in plans:
        assert len(set(plan)) == 16
        for g in range(4):
            assert len({action for action, _ in plan[4 * g : 4 * g + 4]}) == 1
    for position in range(4):
        counts = Counter(order[position] for order in group_orders)
        assert counts == dict.fromkeys(INSTRUCTED_ACTIONS, 8)
    carryover = Counter(p for order in group_orders for p in itertools.pairwise(order))
    assert set(carryover.values()) == {8}
    for slot in range(16):
        responses = Counter(plan[slot][1] for plan in plans)
        assert responses == dict.fromkeys(ROBOT_RESPONSES, 8)


def test_users_carry_the_papers_named_styles_and_combiner_share() -> None:
    users = corpus_users(32, 16, seed=0, variability=Variability())
    by_id = {u.user_id: u.person for u in users}
    assert by_id["P08"].style is Style.STRONG_PATTER
    assert by_id["P13"].style is Style.LIGHT_PRESSER
    assert by_id["P16"].style is Style.REAPPLY_SQUEEZER
    assert by_id["P06"].combine_prob > 0
    assert sum(p.combine_prob > 0 for p in by_id.values()) == 7
    inflations = [p.chamber.inflation_pa for p in by_id.values()]
    assert np.std(inflations) > 100


def test_generated_corpus_has_the_studys_shape() -> None:
    corpus = generate_corpus(users=4, hugs=16, seed=1)
    assert len(corpus.hugs) == 64
    for hug in corpus.hugs:
        assert 15.0 < hug.duration_s < 36.0
        assert abs(len(hug.t) / hug.duration_s - 45.0) < 0.5
        marks = hug.annotations
        assert marks[0].label == HUG
        assert all(m.label in LABEL_NAMES for m in marks[1:])
        assert all(marks[0].start_s <= m.start_s < m.end_s <= marks[0].end_s for m in marks[1:])
        if hug.instructed is not Action.HOLD:
            assert any(m.label != HUG for m in marks)


def test_annotations_follow_the_truth_within_the_jitter() -> None:
    v = Variability(label_noise=0.0, annotation_jitter_s=0.1)
    corpus = generate_corpus(users=3, hugs=8, seed=2, variability=v)
    for hug in corpus.hugs:
        active = [s for s in hug.truth if s.action.label in ACTIVE_LABELS]
        for mark in hug.annotations[1:]:
            nearest = min(active, key=lambda s: abs(s.start_s - mark.start_s))
            assert abs(nearest.start_s - mark.start_s) < 0.5
            assert mark.label == nearest.action.label.text


def test_write_then_read_gives_the_same_corpus(tmp_path: Path) -> None:
    calls: list[tuple[int, int]] = []
    root = write_corpus(
        tmp_path / "c", users=3, hugs=4, seed=5, progress=lambda d, n: calls.append((d, n))
    )
    assert calls[-1] == (12, 12)
    assert len(calls) == 12
    _same_corpus(read_corpus(root), generate_corpus(users=3, hugs=4, seed=5))
    _same_corpus(read_corpus(root / "manifest.json"), read_corpus(root))


def test_files_are_plain_csv_and_json(tmp_path: Path) -> None:
    root = write_corpus(tmp_path, users=1, hugs=2, seed=0)
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["format"] == "huggiebot-touch-corpus"
    assert manifest["seed"] == 0
    assert manifest["sample_rate_hz"] == 45.0
    assert manifest["variability"] == Variability().to_dict()
    hug = manifest["hugs"][0]
    lines = (root / hug["samples"]).read_text().splitlines()
    assert lines[0] == "t_s,pressure_pa,mic,truth,contact"
    assert len(lines) == hug["n_samples"] + 1
    t, pressure, mic, truth, contact = lines[1].split(",")
    assert 0.0 <= float(t) < 0.01
    assert 95_000 < float(pressure) < 110_000
    assert 0 <= int(mic) <= 1023
    assert truth in LABEL_NAMES
    assert contact in ("0", "1")
    assert (root / hug["annotations"]).read_text().startswith("start_s,end_s,label\n")
    assert (root / hug["truth"]).read_text().startswith("start_s,end_s,action\n")


def test_same_seed_writes_the_same_bytes(tmp_path: Path) -> None:
    a = write_corpus(tmp_path / "a", users=2, hugs=2, seed=9)
    b = write_corpus(tmp_path / "b", users=2, hugs=2, seed=9)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    assert all((a / f).read_bytes() == (b / f).read_bytes() for f in files)
    other = generate_corpus(users=2, hugs=2, seed=10)
    assert not np.array_equal(other.hugs[0].pressure_pa, read_corpus(a).hugs[0].pressure_pa)


def test_more_users_start_with_the_same_users() -> None:
    v = Variability(combine=0.0)
    small = generate_corpus(users=2, hugs=4, seed=4, variability=v)
    large = generate_corpus(users=3, hugs=4, seed=4, variability=v)
    assert small.users[0].person == large.users[0].person
    assert np.array_equal(small.hugs[6].pressure_pa, large.hugs[6].pressure_pa)
    assert small.hugs[6].annotations == large.hugs[6].annotations


def test_full_corpus_is_written_within_the_budget(tmp_path: Path) -> None:
    start = time.perf_counter()
    root = write_corpus(tmp_path, users=32, hugs=16, seed=0)
    elapsed = time.perf_counter() - start
    manifest = json.loads((root / "manifest.json").read_text())
    assert len(manifest["hugs"]) == 512
    assert elapsed < 30.0


def _corpus_fingerprint(corpus: Corpus) -> Fingerprint:
    """The people (without the later noise-timing field), arrays, marks and truth."""
    items: list[tuple[str, object]] = []
    for user in corpus.users:
        values = user.person.to_dict()
        values["chamber"].pop("noise_timing")
        items.append(("person", values))
    for hug in corpus.hugs:
        items += [(name, getattr(hug, name)) for name in ("t", "pressure_pa", "mic", "label")]
        items += [("contact", hug.contact), ("annotations", list(hug.annotations))]
        items.append(("truth", list(hug.truth)))
    return fingerprint(items)


@pytest.mark.parametrize(
    ("users", "hugs", "seed", "variability"),
    [(4, 4, 3, Variability()), (16, 1, 5, Variability()), (2, 3, 7, Variability(construction=1.0))],
)
def test_default_knobs_give_the_same_corpus_as_before(
    users: int, hugs: int, seed: int, variability: Variability
) -> None:
    """Fingerprints taken before the force, share and noise-timing knobs and the populations
    (tests/golden/touch_fingerprints.json)."""
    corpus = generate_corpus(users=users, hugs=hugs, seed=seed, variability=variability)
    before = golden("touch_fingerprints.json")["corpus"][f"{users}-{hugs}-{seed}"]
    got = _corpus_fingerprint(corpus)
    assert got.matches(before["exact"], before["sums"]), (got, before)


def test_style_shares_set_the_corpus_styles() -> None:
    default = corpus_styles(32, 0, Variability())
    assert [i + 1 for i, s in enumerate(default) if s is not Style.TYPICAL] == [8, 13, 16]
    assert corpus_styles(4, 0, Variability()) == [Style.TYPICAL] * 4
    light = corpus_styles(16, 0, population("light"))
    assert Counter(light) == {Style.LIGHT_PRESSER: 4, Style.REAPPLY_SQUEEZER: 1, Style.TYPICAL: 11}
    assert light[12] is Style.LIGHT_PRESSER and light[7] is Style.TYPICAL  # P08 has no style
    assert set(corpus_styles(20, 1, population("reapply"))) == {Style.REAPPLY_SQUEEZER}
    only_light = Variability(light_share=1.0, reapply_share=0.0, strong_patter_share=0.0)
    assert set(corpus_styles(17, 2, only_light)) == {Style.LIGHT_PRESSER}
    mixed = Counter(corpus_styles(10, 3, population("all")))
    assert mixed == {
        Style.LIGHT_PRESSER: 2,
        Style.REAPPLY_SQUEEZER: 2,
        Style.STRONG_PATTER: 1,
        Style.TYPICAL: 5,
    }


def _baseline_mic(hug: HugRecord) -> float:
    first = int(np.flatnonzero(hug.contact)[0])
    return float(np.median(hug.mic[first : first + BASELINE_SAMPLES]))


@pytest.mark.parametrize("name", list(POPULATIONS))
def test_every_population_generates(name: str) -> None:
    corpus = generate_corpus(users=4, hugs=4, seed=6, population=name)
    assert corpus.population == name
    assert corpus.variability == population(name)
    assert len(corpus.hugs) == 16
    knobs = population(name)
    rooms = {u.user_id: u.person.chamber.room.value for u in corpus.users}
    noisy = [h for h in corpus.hugs if rooms[h.user_id] == "construction"]
    if knobs.construction in (0.0, 1.0):
        assert len(noisy) == 16 * knobs.construction
    # a quiet baseline hold reads 8-18 counts here, construction 34-92
    for hug in corpus.hugs:
        if hug in noisy and knobs.noise_timing is NoiseTiming.ANY:
            continue  # random bursts: the baseline may or may not be loud
        loud = hug in noisy and knobs.noise_timing is not NoiseTiming.GESTURES
        assert (_baseline_mic(hug) > 28) == loud, hug.hug_id


def test_light_population_presses_less_than_the_default() -> None:
    def held(corpus: Corpus) -> float:
        levels = []
        for hug in corpus.hugs:
            first = int(np.flatnonzero(hug.contact)[0])
            rest = np.median(hug.pressure_pa[:first])
            levels.append(np.median(hug.pressure_pa[first + 27 : first + BASELINE_SAMPLES]) - rest)
        return float(np.median(levels))

    default = held(generate_corpus(users=16, hugs=1, seed=8))
    light = held(generate_corpus(users=16, hugs=1, seed=8, population="light"))
    assert light < 0.5 * default


def test_manifest_records_population_styles_and_rooms(tmp_path: Path) -> None:
    root = write_corpus(tmp_path, users=2, hugs=2, seed=3, population="all")
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["population"] == "all"
    assert manifest["variability"] == population("all").to_dict()
    assert manifest["variability"]["noise_timing"] == "baseline"
    corpus = read_corpus(root)
    assert corpus.population == "all"
    assert corpus.variability == population("all")
    rooms = {p["user_id"]: p["room"] for p in manifest["participants"]}
    assert {p["style"] for p in manifest["participants"]} <= {s.value for s in Style}
    for hug in manifest["hugs"]:
        assert hug["room"] == rooms[hug["user_id"]]
        assert hug["room"] == corpus.user(hug["user_id"]).person.chamber.room.value
    plain = write_corpus(tmp_path / "plain", users=1, hugs=1, seed=3)
    assert json.loads((plain / "manifest.json").read_text())["population"] is None


def test_a_manifest_without_the_new_knobs_still_reads(tmp_path: Path) -> None:
    root = write_corpus(tmp_path, users=1, hugs=1, seed=2)
    path = root / "manifest.json"
    manifest = json.loads(path.read_text())
    for knob in ("force", "light_share", "reapply_share", "strong_patter_share", "noise_timing"):
        del manifest["variability"][knob]
    del manifest["participants"][0]["person"]["chamber"]["noise_timing"]
    del manifest["population"]
    path.write_text(json.dumps(manifest))
    corpus = read_corpus(root)
    assert corpus.variability == Variability()
    assert corpus.population is None


def test_synth_cli_takes_a_population_and_refuses_unknown_names(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "noisy"
    argv = ["synth", "corpus", str(out), "--users", "2", "--hugs", "1", "--population", "noisy"]
    assert main([*argv, "--noise-timing", "gestures", "--force", "0.8"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["population"] == "noisy"
    assert manifest["variability"]["construction"] == 1.0  # the population's
    assert manifest["variability"]["noise_timing"] == "gestures"  # the options override it
    assert manifest["variability"]["force"] == 0.8
    assert {h["room"] for h in manifest["hugs"]} == {"construction"}
    capsys.readouterr()
    assert main(["synth", "corpus", str(tmp_path / "x"), "--population", "loud"]) == 2
    err = capsys.readouterr().err
    assert "unknown population 'loud'" in err
    assert all(name in err for name in POPULATIONS)
    assert not (tmp_path / "x").exists()
    assert main(["synth", "populations"]) == 0
    listing = capsys.readouterr().out
    assert all(f"{name}: {POPULATIONS[name][0]}" in listing for name in POPULATIONS)
    assert "--noise-timing baseline" in listing
