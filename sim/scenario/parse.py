"""Reading scenario files (TOML, the standard library's ``tomllib``), refusing what is wrong.

Every key is checked: an unknown key, a wrong type or a value out of range is a
``ScenarioError`` naming the file, the key (``visitor[1].walk.waypoints[2].speed_mps``) and
what is allowed, so a typo never runs silently as a default.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from sim.scenario.model import (
    Acceptance,
    Ending,
    Expect,
    LeanBack,
    Other,
    ScenarioSpec,
    VisitorSpec,
    Walk,
    Waypoint,
)
from sim.touch.labels import Action
from sim.touch.person import Person, Style
from sim.touch.script import ONE_GESTURE_CHOICES

HEIGHT_M = (1.0, 2.3)  # what the camera sim and the arm simulator take (SimPerson)
BUILD = (0.6, 1.6)
GIRTH_M = (0.5, 1.6)  # SimPerson's girth range
FLOOR_X_M = (-6.0, 6.0)
FLOOR_Z_M = (0.3, 8.0)  # in front of the camera, not inside the robot
SPEED_MPS = (0.05, 3.0)
SECONDS = (0.0, 600.0)
RELEASED_BY = ("hands_off", "lean_back")
TOUCH_KNOBS: dict[str, type] = {
    f.name: bool if f.type in ("bool", bool) else float
    for f in fields(Person)
    if f.name not in ("person_id", "style", "chamber")
}
"""The touch model's per-person knobs a file may set (sim/touch/person.py ``Person``)."""


class ScenarioError(ValueError):
    """A scenario file that cannot be used, and why."""


class _Table:
    """One TOML table being read: each key taken once, the rest refused at ``done``."""

    def __init__(self, data: Any, where: str, source: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{source}: {where or 'the file'}: expected a table")
        self.data = data
        self.where = where
        self.source = source
        self.taken: set[str] = set()

    def fail(self, key: str, allowed: str, got: Any = None, show: bool = True) -> ScenarioError:
        name = f"{self.where}.{key}" if self.where else key
        given = f", not {got!r}" if show else ""
        return ScenarioError(f"{self.source}: {name}: expected {allowed}{given}")

    def _get(self, key: str) -> Any:
        self.taken.add(key)
        return self.data.get(key)

    def has(self, key: str) -> bool:
        return key in self.data

    def number(
        self, key: str, default: float | None, lo: float, hi: float, *, integer: bool = False
    ) -> Any:
        value = self._get(key)
        kind = "a whole number" if integer else "a number"
        if value is None:
            return default
        ok = isinstance(value, int) if integer else isinstance(value, int | float)
        if isinstance(value, bool) or not ok or not math.isfinite(value):
            raise self.fail(key, f"{kind} from {lo:g} to {hi:g}", value)
        if not lo <= value <= hi:
            raise self.fail(key, f"{kind} from {lo:g} to {hi:g}", value)
        return int(value) if integer else float(value)

    def flag(self, key: str, default: bool | None) -> bool | None:
        value = self._get(key)
        if value is None:
            return default
        if not isinstance(value, bool):
            raise self.fail(key, "true or false", value)
        return value

    def text(self, key: str, default: str | None, choices: tuple[str, ...] = ()) -> Any:
        value = self._get(key)
        if value is None:
            return default
        allowed = f"one of {', '.join(choices)}" if choices else "a string"
        if not isinstance(value, str) or (choices and value not in choices):
            raise self.fail(key, allowed, value)
        return value

    def point(self, key: str, default: tuple[float, float]) -> tuple[float, float]:
        value = self._get(key)
        if value is None:
            return default
        allowed = (
            f"[x, z] in metres, x from {FLOOR_X_M[0]:g} to {FLOOR_X_M[1]:g}, "
            f"z from {FLOOR_Z_M[0]:g} to {FLOOR_Z_M[1]:g}"
        )
        if not (isinstance(value, list) and len(value) == 2) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        ):
            raise self.fail(key, allowed, value)
        x, z = float(value[0]), float(value[1])
        if not (FLOOR_X_M[0] <= x <= FLOOR_X_M[1] and FLOOR_Z_M[0] <= z <= FLOOR_Z_M[1]):
            raise self.fail(key, allowed, value)
        return x, z

    def table(self, key: str) -> _Table:
        value = self._get(key)
        where = f"{self.where}.{key}" if self.where else key
        return _Table({} if value is None else value, where, self.source)

    def tables(self, key: str) -> list[_Table]:
        value = self._get(key)
        if value is None:
            return []
        where = f"{self.where}.{key}" if self.where else key
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(key, f"an array of tables ([[{where}]])", value, show=False)
        return [_Table(v, f"{where}[{i}]", self.source) for i, v in enumerate(value, 1)]

    def raw(self, key: str) -> Any:
        return self._get(key)

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.taken)
        if unknown:
            name = f"{self.where}.{unknown[0]}" if self.where else unknown[0]
            known = ", ".join(sorted(self.taken))
            raise ScenarioError(f"{self.source}: {name}: unknown key; allowed here: {known}")


def parse(text: str, source: str = "<scenario>") -> ScenarioSpec:
    """A scenario from the text of its file; ``source`` names it in errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from exc
    top = _Table(data, "", source)
    head = top.table("scenario")
    name = head.text("name", None)
    if not name:
        raise head.fail("name", "a non-empty string (the scenario's name)", name)
    spec_head = {
        "name": name,
        "about": head.text("about", ""),
        "limit_s": head.number("limit_s", 120.0, 5.0, 1800.0),
        "seed": head.number("seed", 0, 0, 2**31 - 1, integer=True),
    }
    head.done()
    visitors = tuple(_visitor(t) for t in top.tables("visitor"))
    if not visitors:
        raise top.fail("visitor", "one or more [[visitor]] tables", show=False)
    others = tuple(_other(t, len(visitors)) for t in top.tables("person"))
    expect = _expect(top.table("expect"))
    top.done()
    return ScenarioSpec(source=source, visitors=visitors, others=others, expect=expect, **spec_head)


def load(path: Path) -> ScenarioSpec:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot be read: {exc}") from exc
    return parse(text, str(path))


def load_all(path: Path) -> tuple[ScenarioSpec, ...]:
    """One file, or each ``*.toml`` of a folder in name order."""
    if path.is_dir():
        files = sorted(path.glob("*.toml"))
        if not files:
            raise ScenarioError(f"{path}: a folder without any *.toml scenario")
        specs = tuple(load(f) for f in files)
    else:
        specs = (load(path),)
    names = [s.name for s in specs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ScenarioError(f"{path}: two scenarios named {twice[0]!r}: names must differ")
    return specs


def _walk(t: _Table, default_start: tuple[float, float]) -> Walk:
    start = t.point("start", default_start)
    points = []
    for wp in t.tables("waypoints"):
        if not wp.has("to"):
            raise wp.fail("to", "[x, z]: where this waypoint is (it has none)", show=False)
        x, z = wp.point("to", (0.0, 0.0))
        points.append(
            Waypoint(
                x,
                z,
                wp.number("speed_mps", 1.0, *SPEED_MPS),
                wp.number("pause_s", 0.0, *SECONDS),
            )
        )
        wp.done()
    walk = Walk(
        start, tuple(points) if points else Walk().waypoints, t.number("enter_s", 0.0, *SECONDS)
    )
    t.done()
    return walk


def _visitor(t: _Table) -> VisitorSpec:
    walk = _walk(t.table("walk"), Walk().start)
    accept = Acceptance(t.text("accept", "accept", tuple(a.value for a in Acceptance)))
    hug = _hug(t)
    end = Ending(t.text("end", "hands_off", tuple(e.value for e in Ending)))
    after_s = t.number("end_after_s", None, 1.0, 300.0)
    if end is Ending.AFTER and after_s is None:
        raise t.fail("end_after_s", 'seconds from 1 to 300 with end = "after"', show=False)
    lean_t = t.table("lean_back")
    lean = LeanBack(
        lean_t.number("after_s", None, 0.5, 300.0),
        lean_t.number("ramp_n_per_s", 200.0, 10.0, 5000.0),
        lean_t.number("max_n", 400.0, 20.0, 2000.0),
    )
    lean_t.done()
    touch_style, knobs = _touch(t.table("touch"))
    spec = VisitorSpec(
        height_m=t.number("height_m", 1.70, *HEIGHT_M),
        build=t.number("build", 1.0, *BUILD),
        girth_m=t.number("girth_m", 0.95, *GIRTH_M),
        walk=walk,
        accept=accept,
        reaction_s=t.number("reaction_s", 1.0, *SECONDS),
        hesitate_s=t.number("hesitate_s", 3.0, *SECONDS),
        step_m=t.number("step_m", 0.2, 0.05, 1.5),
        approach_speed_mps=t.number("approach_speed_mps", 1.0, *SPEED_MPS),
        give_up_s=t.number("give_up_s", 40.0, 1.0, 600.0),
        touch_style=touch_style,
        touch=knobs,
        hug=hug,
        end=end,
        after_s=after_s or 0.0,
        lean=lean,
        leave_speed_mps=t.number("leave_speed_mps", 1.0, *SPEED_MPS),
    )
    t.done()
    return spec


def _hug(t: _Table) -> str | tuple[tuple[str, float], ...]:
    value = t.raw("hug")
    names = ("natural", *ONE_GESTURE_CHOICES)
    actions = tuple(a.value for a in Action if a is not Action.IDLE)
    allowed = (
        f'one of {", ".join(names)}, or a timeline of "ACTION SECONDS" strings with ACTION '
        f'one of {", ".join(actions)} (e.g. ["hold 3", "rub 2", "hold 2"])'
    )
    if value is None:
        return "natural"
    if isinstance(value, str):
        if value not in names:
            raise t.fail("hug", allowed, value)
        return value
    if not isinstance(value, list) or not value:
        raise t.fail("hug", allowed, value)
    timeline: list[tuple[str, float]] = []
    for item in value:
        parts = item.split() if isinstance(item, str) else []
        if len(parts) != 2 or parts[0] not in actions:
            raise t.fail("hug", allowed, item)
        try:
            seconds = float(parts[1])
        except ValueError:
            raise t.fail("hug", allowed, item) from None
        if not 0.1 <= seconds <= 120.0:
            raise t.fail("hug", "each step 0.1 to 120 s long", item)
        timeline.append((parts[0], seconds))
    return tuple(timeline)


def _touch(t: _Table) -> tuple[str | None, tuple[tuple[str, float], ...]]:
    style = t.text("style", None, tuple(s.value for s in Style))
    knobs: list[tuple[str, float]] = []
    for key in sorted(set(t.data) - {"style"}):
        if key not in TOUCH_KNOBS:
            known = ", ".join(("style", *TOUCH_KNOBS))
            raise ScenarioError(f"{t.source}: {t.where}.{key}: unknown key; allowed here: {known}")
        if TOUCH_KNOBS[key] is bool:
            knobs.append((key, float(bool(t.flag(key, False)))))
        else:
            knobs.append((key, t.number(key, 0.0, 0.0, 1e6)))
    t.done()
    return style, tuple(knobs)


def _other(t: _Table, visitors: int) -> Other:
    other = Other(
        height_m=t.number("height_m", 1.70, *HEIGHT_M),
        build=t.number("build", 1.0, *BUILD),
        walk=_walk(t.table("walk"), Walk().start),
        with_visitor=t.number("with_visitor", 1, 1, visitors, integer=True),
    )
    t.done()
    return other


def _expect(t: _Table) -> Expect:
    expect = Expect(
        hugged=t.flag("hugged", None),
        height_m=t.number("height_m", None, *HEIGHT_M),
        height_tol_m=t.number("height_tol_m", 0.05, 0.0, 0.5),
        embraced=t.flag("embraced", None),
        released_by=t.text("released_by", None, RELEASED_BY),
        release_within_s=t.number("release_within_s", None, 0.0, 60.0),
        max_embraces_of_nobody=t.number("max_embraces_of_nobody", 0, 0, 100, integer=True),
        max_embraces_of_wrong_person=t.number(
            "max_embraces_of_wrong_person", 0, 0, 100, integer=True
        ),
    )
    t.done()
    return expect
