"""arms-sim's own record of its contacts with the person, and the time to free read from it."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.arms.service import ContactLog, read_contacts
from sim.arms.world import Touch
from tests.helpers.sim_rig import FREE_HOLD_S, free_in_contacts

pytestmark = pytest.mark.unit
PRESS = [Touch("right_link5_0", 0.01, 40.0), Touch("left_link4_0", 0.005, -2.0)]


def test_only_changes_are_written_each_line_at_once_and_a_torn_line_is_skipped(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run" / "contacts.jsonl"
    log = ContactLog(path)
    log.note(1.0, [])
    log.note(1.01, [])
    log.note(2.0, PRESS)
    log.note(2.01, PRESS[:1])
    assert read_contacts(path) == [(1.0, False), (2.0, True)]  # flushed, not at close
    log.note(3.5, [])
    with path.open("a") as fh:
        fh.write('{"t": 4.0, "touc')  # the process died mid-line
    assert read_contacts(path) == [(1.0, False), (2.0, True), (3.5, False)]
    assert '"force_n": 40.0' in path.read_text().splitlines()[1]
    assert read_contacts(tmp_path / "none.jsonl") == []


def test_free_is_the_first_stretch_without_touch_that_lasts() -> None:
    changes = [(0.0, False), (10.0, True), (11.0, False), (11.1, True), (12.0, False)]
    assert free_in_contacts(changes, 10.5, 20.0) == pytest.approx(1.5)  # the 0.1 s bounce
    assert free_in_contacts(changes, 10.5, 12.0 + FREE_HOLD_S - 0.01) is None  # not yet
    assert free_in_contacts(changes, 12.5, 13.0) == 0.0  # already free
    assert free_in_contacts([(0.0, True)], 1.0, 9.0) is None  # still held
