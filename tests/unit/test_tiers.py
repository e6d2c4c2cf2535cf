"""Every test declares its tier once; a test with none, or with two, stops the run."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from tests.conftest import TIERS, untiered

pytestmark = pytest.mark.unit


@dataclass(frozen=True)
class Marker:
    name: str


@dataclass
class Item:
    """What the check reads of a collected test: its id and its markers."""

    nodeid: str
    marks: tuple[str, ...]

    def iter_markers(self) -> list[Marker]:
        return [Marker(name) for name in self.marks]


def test_one_tier_each_passes_and_none_or_two_are_named() -> None:
    items = [
        Item("a::ok", ("unit", "timeout")),
        Item("b::none", ("timeout",)),
        Item("c::two", ("unit", "robot")),
        Item("d::docker", ("docker",)),
    ]
    assert untiered(items) == ["  b::none: no tier", "  c::two: robot, unit"]  # type: ignore[arg-type]


def test_the_tiers_are_the_markers_pyproject_declares(pytestconfig: pytest.Config) -> None:
    declared = [line.split(":")[0] for line in pytestconfig.getini("markers")]
    assert set(TIERS) <= set(declared)
