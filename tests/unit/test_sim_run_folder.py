"""Run folders of ``huggiebot sim``: named by start time, old ones cleaned up, nothing else."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import pytest

from sim.run_folder import MARKER, Entry, create, release, run_name, to_delete

pytestmark = pytest.mark.unit


def run(name: str) -> Entry:
    return Entry(name, is_dir=True, has_marker=True)


def test_a_run_is_named_by_its_start_time_and_made_unique_within_the_second() -> None:
    start = datetime(2026, 12, 23, 20, 14, 11)
    assert run_name(start) == "2026-12-23_20-14-11"
    assert run_name(start, ["2026-12-23_20-14-11"]) == "2026-12-23_20-14-11-2"
    assert run_name(start, ["2026-12-23_20-14-11", "2026-12-23_20-14-11-2"]).endswith("-3")


def test_the_oldest_runs_beyond_keep_are_deleted_and_the_current_one_never() -> None:
    names = [f"2026-12-2{d}_10-00-00" for d in range(1, 8)]
    entries = [run(n) for n in names]
    assert to_delete(entries, keep=5, current=names[-1]) == names[1::-1]
    assert to_delete(entries, keep=0, current=names[-1]) == []  # 0 keeps all
    assert to_delete(entries, keep=1, current=names[0]) == names[1:][::-1]  # even if oldest
    same_second = [run("2026-12-23_10-00-00"), run("2026-12-23_10-00-00-2")]
    assert to_delete(same_second, keep=1) == ["2026-12-23_10-00-00"]
    ten = [run("2026-12-23_10-00-00-10"), run("2026-12-23_10-00-00-9")]
    assert to_delete(ten, keep=1) == ["2026-12-23_10-00-00-9"]  # numbers, not text order
    going = Entry(names[0], is_dir=True, has_marker=True, running=True)
    assert to_delete([going, *entries[1:]], keep=5, current=names[-1]) == [names[1]]


def test_only_folders_a_run_made_are_ever_deleted() -> None:
    old = "2020-01-01_00-00-00"
    strangers = [
        Entry(old, is_dir=True, has_marker=False),  # a run's name but not made by a run
        Entry("2020-01-01_00-00-01", is_dir=False, has_marker=True),  # a file
        Entry("notes", is_dir=True, has_marker=True),  # a marker but not a run's name
        Entry("2020-01-01_00-00-02.bak", is_dir=True, has_marker=True),
    ]
    assert to_delete([*strangers, run("2026-01-01_00-00-00")], keep=1) == []


def test_create_makes_the_folder_and_cleans_up_only_old_runs(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    made = [create(runs, datetime(2026, 12, 23, 10, 0, s), keep=3) for s in range(5)]
    assert all((m / MARKER).is_file() for m in made[2:])
    left = sorted(p.name for p in runs.iterdir())
    assert left == [m.name for m in made[2:]]
    foreign = runs / "2000-01-01_00-00-00"
    foreign.mkdir()
    (runs / "keep-me.txt").write_text("mine")
    again = create(runs, datetime(2026, 12, 23, 10, 0, 4), keep=1)  # the same second as made[4]
    assert again.name == "2026-12-23_10-00-04-2"
    assert sorted(p.name for p in runs.iterdir()) == [foreign.name, again.name, "keep-me.txt"]
    create(runs, datetime(2026, 12, 23, 11, 0, 0), keep=0)
    assert again.exists()  # 0 keeps all


def test_a_run_still_going_is_never_deleted(tmp_path: Path) -> None:
    import fcntl
    import os

    other = create(tmp_path, datetime(2026, 1, 1, 0, 0, 0), keep=1)
    release()
    fd = os.open(other / MARKER, os.O_RDONLY)  # another simulation, still running
    fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    try:
        mine = create(tmp_path, datetime(2026, 1, 1, 0, 0, 1), keep=1)
        assert other.exists() and mine.exists()
    finally:
        os.close(fd)
    create(tmp_path, datetime(2026, 1, 1, 0, 0, 2), keep=1)
    assert not other.exists() and not mine.exists()
