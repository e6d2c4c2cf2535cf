"""Scenario files: a full file read into the model; each kind of mistake refused by name."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.scenario import Acceptance, Ending, ScenarioError, load_all, parse

pytestmark = pytest.mark.unit

GOOD = """
[scenario]
name = "passer in front"
about = "a passer crosses while the user walks in"
limit_s = 90
seed = 3

[[visitor]]
height_m = 1.65
build = 0.9
girth_m = 0.8
accept = "hesitate"
hesitate_s = 2.5
hug = ["hold 3", "rub 2", "hold 2"]
end = "lean_back"
lean_back = { after_s = 4.0, ramp_n_per_s = 300, max_n = 500 }
touch = { style = "light-presser", strength = 0.4, single_squeeze = true }
[visitor.walk]
start = [-4.5, 2.5]
waypoints = [{ to = [0.0, 2.5], speed_mps = 0.8, pause_s = 1.0 }]

[[person]]
height_m = 1.85
walk = { start = [-3.0, 1.5], enter_s = 4.0, waypoints = [{ to = [3.0, 1.5] }] }

[expect]
hugged = true
height_m = 1.65
height_tol_m = 0.05
released_by = "lean_back"
release_within_s = 1.5
"""


def test_a_good_file_is_read_whole() -> None:
    spec = parse(GOOD, "good.toml")
    assert (spec.name, spec.limit_s, spec.seed) == ("passer in front", 90.0, 3)
    (v,) = spec.visitors
    assert (v.height_m, v.build, v.girth_m) == (1.65, 0.9, 0.8)
    assert v.accept is Acceptance.HESITATE and v.hesitate_s == 2.5
    assert v.hug == (("hold", 3.0), ("rub", 2.0), ("hold", 2.0))
    assert v.end is Ending.LEAN_BACK and v.lean.after_s == 4.0 and v.lean.max_n == 500
    assert v.touch_style == "light-presser"
    assert dict(v.touch) == {"strength": 0.4, "single_squeeze": 1.0}
    assert v.walk.waypoints[0].speed_mps == 0.8 and v.walk.waypoints[0].pause_s == 1.0
    (p,) = spec.others
    assert p.height_m == 1.85 and p.walk.enter_s == 4.0 and p.with_visitor == 1
    assert spec.expect.released_by == "lean_back" and spec.expect.release_within_s == 1.5


def test_the_defaults_are_the_papers_visitor() -> None:
    spec = parse('[scenario]\nname = "x"\n[[visitor]]\n', "d.toml")
    (v,) = spec.visitors
    assert v.accept is Acceptance.ACCEPT and v.hug == "natural" and v.end is Ending.HANDS_OFF
    assert v.walk.end == (0.0, 2.5)
    assert spec.expect.max_embraces_of_nobody == 0 and spec.expect.hugged is None


def test_timed_walk_includes_pauses() -> None:
    spec = parse(GOOD, "good.toml")
    timed = spec.visitors[0].walk.timed(10.0)
    assert timed[0] == (10.0, -4.5, 2.5)
    assert timed[1][0] == pytest.approx(10.0 + 4.5 / 0.8)
    assert timed[2][0] == pytest.approx(timed[1][0] + 1.0) and timed[2][1:] == timed[1][1:]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            ("height_m = 1.65", "height_m = 3.1"),
            r"visitor\[1\]\.height_m: expected a number from 1 to 2.3, not 3.1",
        ),
        (("height_m = 1.65", 'height_m = "tall"'), r"visitor\[1\]\.height_m: expected a number"),
        (
            ("build = 0.9", "biuld = 0.9"),
            r"visitor\[1\]\.biuld: unknown key; allowed here: .*build",
        ),
        (
            ('accept = "hesitate"', 'accept = "maybe"'),
            r"visitor\[1\]\.accept: expected one of accept, hesitate, walk_away",
        ),
        (
            ('hug = ["hold 3", "rub 2", "hold 2"]', 'hug = ["hold 3", "tickle 2"]'),
            r"visitor\[1\]\.hug: expected .* not 'tickle 2'",
        ),
        (
            ('hug = ["hold 3", "rub 2", "hold 2"]', 'hug = "dance"'),
            r"visitor\[1\]\.hug: expected one of natural",
        ),
        (
            ("strength = 0.4", "strenght = 0.4"),
            r"visitor\[1\]\.touch\.strenght: unknown key; allowed here: style, strength",
        ),
        (
            ("speed_mps = 0.8", "speed_mps = 0"),
            r"visitor\[1\]\.walk\.waypoints\[1\]\.speed_mps: expected a number from 0.05 to 3",
        ),
        (
            ("start = [-4.5, 2.5]", "start = [-4.5]"),
            r"visitor\[1\]\.walk\.start: expected \[x, z\]",
        ),
        (
            ("release_within_s = 1.5", "release_within_s = -1"),
            r"expect\.release_within_s: expected a number from 0 to 60",
        ),
        (
            ('released_by = "lean_back"', 'released_by = "magic"'),
            r"expect\.released_by: expected one of hands_off, lean_back",
        ),
        (("hugged = true", "hugged = 1"), r"expect\.hugged: expected true or false, not 1"),
        (("seed = 3", "seed = 3.5"), r"scenario\.seed: expected a whole number"),
        (
            ("[expect]", "[expected]"),
            r"expected: unknown key; allowed here: expect, person, scenario, visitor",
        ),
        (
            ('end = "lean_back"', 'end = "after"'),
            r'visitor\[1\]\.end_after_s: expected seconds from 1 to 300 with end = "after"',
        ),
        (("limit_s = 90", 'limit_s = "long"'), r"scenario\.limit_s: expected a number"),
    ],
)
def test_mistakes_are_refused_naming_file_key_and_what_is_allowed(
    change: tuple[str, str], message: str
) -> None:
    old, new = change
    assert old in GOOD
    with pytest.raises(ScenarioError, match=r"^bad\.toml: " + message):
        parse(GOOD.replace(old, new, 1), "bad.toml")


def test_a_scenario_needs_a_name_and_a_visitor() -> None:
    with pytest.raises(ScenarioError, match=r"scenario\.name: expected a non-empty string"):
        parse("[[visitor]]\n", "n.toml")
    with pytest.raises(ScenarioError, match=r"visitor: expected one or more \[\[visitor\]\]"):
        parse('[scenario]\nname = "x"\n', "v.toml")


def test_broken_toml_names_the_file() -> None:
    with pytest.raises(ScenarioError, match=r"^b\.toml: not valid TOML"):
        parse("[scenario\n", "b.toml")


def test_a_person_follows_an_existing_visitor() -> None:
    text = GOOD.replace("height_m = 1.85\n", "height_m = 1.85\nwith_visitor = 2\n")
    with pytest.raises(
        ScenarioError, match=r"person\[1\]\.with_visitor: expected a whole number from 1 to 1"
    ):
        parse(text, "p.toml")


def test_a_folder_is_read_in_name_order_and_names_must_differ(tmp_path: Path) -> None:
    (tmp_path / "b.toml").write_text('[scenario]\nname = "b"\n[[visitor]]\n')
    (tmp_path / "a.toml").write_text('[scenario]\nname = "a"\n[[visitor]]\n')
    (tmp_path / "notes.txt").write_text("not a scenario")
    assert [s.name for s in load_all(tmp_path)] == ["a", "b"]
    (tmp_path / "c.toml").write_text('[scenario]\nname = "a"\n[[visitor]]\n')
    with pytest.raises(ScenarioError, match="two scenarios named 'a'"):
        load_all(tmp_path)
    with pytest.raises(ScenarioError, match="without any"):
        load_all(tmp_path / "empty" if (tmp_path / "empty").mkdir() is None else tmp_path)
