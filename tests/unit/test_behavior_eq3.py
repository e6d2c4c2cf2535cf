"""Eq. 3 and the ratings file: the paper's published probabilities, sampling, validation."""

from __future__ import annotations

import json
import math
import random
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import chisquare

from services.behavior import eq3
from services.behavior.eq3 import GESTURES, Gesture, ResponseModel

pytestmark = pytest.mark.unit

# PAPER.md §4, rows = detected user action, columns = robot gesture (hold, rub, pat, squeeze).
PUBLISHED: dict[Gesture, tuple[float, ...]] = {
    "hold": (0.11, 0.22, 0.10, 0.57),
    "rub": (0.01, 0.30, 0.14, 0.55),
    "pat": (0.00, 0.27, 0.21, 0.52),
    "squeeze": (0.00, 0.10, 0.09, 0.81),
}
DRAWS = 20_000
ALPHA = 0.01


@pytest.fixture(scope="module")
def model() -> ResponseModel:
    return eq3.load_model()


def _file_data() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(eq3.DEFAULT_RATINGS.read_text(encoding="utf-8"))
    return data


def test_ratings_file_holds_the_paper_parameters(model: ResponseModel) -> None:
    assert model.eta == 5.0
    assert model.m == 3.0
    assert model.source
    # The four hold ratings the paper prints in its text.
    assert [model.rating(a, "hold") for a in GESTURES] == [6.6, 5.2, 4.9, 4.9]


@pytest.mark.parametrize("action", GESTURES)
def test_published_probabilities_are_reproduced(model: ResponseModel, action: Gesture) -> None:
    probs = model.probabilities(action)
    assert [round(probs[g], 2) for g in GESTURES] == list(PUBLISHED[action])
    assert math.isclose(sum(probs.values()), 1.0)


@pytest.mark.parametrize("exclude", [(), ("squeeze",)])
@pytest.mark.parametrize("action", GESTURES)
def test_draws_follow_eq3(
    model: ResponseModel, action: Gesture, exclude: tuple[Gesture, ...]
) -> None:
    """Goodness of fit over the cells Eq. 3 allows; the zero cells must stay empty."""
    rng = random.Random(f"chi2:{action}:{exclude}")
    counts = Counter(eq3.draw(model, action, rng, exclude).gesture for _ in range(DRAWS))
    probs = model.probabilities(action, exclude)
    allowed = [g for g in GESTURES if probs[g] > 0]
    assert all(counts[g] == 0 for g in GESTURES if probs[g] == 0)
    observed = [counts[g] for g in allowed]
    expected = [DRAWS * probs[g] for g in allowed]
    assert sum(observed) == DRAWS
    assert chisquare(observed, expected).pvalue > ALPHA


def test_draw_reports_its_inputs(model: ResponseModel) -> None:
    rng = random.Random(7)
    d = eq3.draw(model, "rub", rng, ("squeeze",))
    assert d.u == random.Random(7).random()
    assert d.excluded == ("squeeze",)
    assert d.probabilities["squeeze"] == 0.0
    assert d.gesture == eq3.choose(d.probabilities, d.u)
    assert d.action == "rub"


def test_exclusion_renormalises(model: ResponseModel) -> None:
    full = model.probabilities("rub")
    cut = model.probabilities("rub", ("squeeze",))
    rest = 1.0 - full["squeeze"]
    for g in ("hold", "rub", "pat"):
        assert math.isclose(cut[g], full[g] / rest)
    assert cut["squeeze"] == 0.0


def test_choose_stacks_in_order() -> None:
    probs: dict[Gesture, float] = {"hold": 0.0, "rub": 0.25, "pat": 0.25, "squeeze": 0.5}
    assert eq3.choose(probs, 0.0) == "rub"
    assert eq3.choose(probs, 0.2499) == "rub"
    assert eq3.choose(probs, 0.25) == "pat"
    assert eq3.choose(probs, 0.5) == "squeeze"
    assert eq3.choose(probs, 0.99999999) == "squeeze"
    assert eq3.choose(dict.fromkeys(GESTURES, 0.0), 0.3) == "hold"


def test_m_zero_is_uniform_over_gestures_rated_above_neutral(model: ResponseModel) -> None:
    flat = replace(model, m=0.0)
    assert flat.probabilities("hold") == dict.fromkeys(GESTURES, 0.25)
    pat = flat.probabilities("pat")  # hold|pat is rated below neutral: still never chosen
    assert pat["hold"] == 0.0
    assert all(math.isclose(pat[g], 1 / 3) for g in ("rub", "pat", "squeeze"))


def test_m_infinite_is_argmax_and_splits_ties(model: ResponseModel) -> None:
    greedy = replace(model, m=math.inf)
    for action in GESTURES:
        assert greedy.probabilities(action)["squeeze"] == 1.0
    assert greedy.probabilities("rub", ("squeeze",))["rub"] == 1.0
    tie = ResponseModel(ratings=((8, 8, 1, 1),) * 4, m=math.inf)
    assert tie.probabilities("hold") == {"hold": 0.5, "rub": 0.5, "pat": 0.0, "squeeze": 0.0}


def test_huge_m_does_not_overflow(model: ResponseModel) -> None:
    probs = replace(model, m=5000.0).probabilities("hold")
    assert probs["squeeze"] == 1.0
    assert math.isclose(sum(probs.values()), 1.0)


ratings = st.floats(0.0, 10.0, allow_nan=False)


@given(st.tuples(ratings, ratings, ratings, ratings), st.floats(0.0, 50.0))
def test_probabilities_are_a_distribution_and_monotone(row: tuple[float, ...], m: float) -> None:
    named = dict(zip(GESTURES, row, strict=True))
    probs = eq3.probabilities(named, 5.0, m)
    if max(row) <= 5.0:
        assert set(probs.values()) == {0.0}
        return
    assert math.isclose(sum(probs.values()), 1.0)
    for g in GESTURES:
        if named[g] <= 5.0:
            assert probs[g] == 0.0
        for h in GESTURES:
            if named[g] > named[h]:
                assert probs[g] >= probs[h]


def test_render_table_shows_every_probability(model: ResponseModel) -> None:
    text = eq3.render_table(model)
    lines = text.splitlines()
    assert "eta=5" in lines[0] and "m=3" in lines[0]
    for action, row in PUBLISHED.items():
        line = next(ln for ln in lines if ln.startswith(action + " "))
        assert [float(x) for x in line.split()[1:]] == list(row)
    assert lines[-1].startswith("source: ")


def test_m_may_be_given_as_inf() -> None:
    data = _file_data()
    data["m"] = "inf"
    assert eq3.ResponseModel.from_mapping(data).m == math.inf


# ------------------------------------------------------------------------------ error paths


def _with(path: tuple[str, ...], value: object) -> dict[str, Any]:
    data = _file_data()
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (("ratings", "pat"), _DELETE, "missing row for user action 'pat'"),
        (("ratings", "tickle"), {}, "unknown row for user action ['tickle']"),
        (
            ("ratings", "rub", "squeeze"),
            _DELETE,
            "['rub']: missing column for robot gesture 'squeeze'",
        ),
        (("ratings", "rub", "lean"), 6.0, "ratings['rub']: unknown column"),
        (("ratings", "hold", "rub"), "7.0", "ratings['hold']['rub']: '7.0' is not a number"),
        (("ratings", "hold", "rub"), True, "ratings['hold']['rub']: True is not a number"),
        (("ratings", "hold", "rub"), None, "is not a number"),
        (("ratings", "hold", "pat"), 10.5, "ratings['hold']['pat']: 10.5 is outside [0, 10]"),
        (("ratings", "hold", "pat"), -1, "ratings['hold']['pat']: -1.0 is outside [0, 10]"),
        (("ratings", "hold", "pat"), math.nan, "not a finite number"),
        (
            ("ratings", "squeeze"),
            dict.fromkeys(GESTURES, 4.0),
            "['squeeze']: every rating is at or below",
        ),
        (("ratings", "squeeze"), dict.fromkeys(GESTURES, 5.0), "no gesture could ever be chosen"),
        (("ratings", "rub"), [5, 6, 7, 8], "ratings['rub']: must be an object"),
        (("ratings",), [], "ratings: must be an object"),
        (("ratings",), _DELETE, "missing key 'ratings'"),
        (("m",), -1, "'m': -1.0 is negative"),
        (("m",), "three", "'m': 'three' is not a number"),
        (("eta",), 12, "'eta': 12.0 is outside [0, 10)"),
        (("etta",), 5, "unknown key(s) ['etta']"),
        (("source",), 3, "'source' must be a string"),
    ],
)
def test_ratings_errors_name_the_problem(
    path: tuple[str, ...], value: object, message: str
) -> None:
    with pytest.raises(ValueError) as err:
        ResponseModel.from_mapping(_with(path, value))
    assert message in str(err.value)


def test_not_an_object() -> None:
    with pytest.raises(ValueError, match="top level must be a JSON object"):
        ResponseModel.from_mapping([1, 2])


def test_bad_json_and_missing_file_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "ratings.json"
    bad.write_text("{not json", encoding="utf-8")
    with pytest.raises(ValueError, match=r"ratings\.json: ratings file: not valid JSON"):
        eq3.load_model(bad)
    with pytest.raises(ValueError, match="cannot be read"):
        eq3.load_model(tmp_path / "absent.json")


def test_a_lab_can_replace_the_file(tmp_path: Path) -> None:
    data = _file_data()
    data["ratings"]["hold"] = {"hold": 9.0, "rub": 5.0, "pat": 5.0, "squeeze": 5.0}
    path = tmp_path / "lab.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    assert eq3.load_model(path).probabilities("hold")["hold"] == 1.0


def test_direct_construction_is_validated() -> None:
    with pytest.raises(ValueError, match="4x4 matrix"):
        ResponseModel(ratings=((6.0, 6.0),))
    with pytest.raises(ValueError, match="'m'"):
        ResponseModel(ratings=((6.0,) * 4,) * 4, m=math.nan)
