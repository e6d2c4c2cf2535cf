"""Where a ``huggiebot sim`` run keeps its logs: one folder per run, old runs cleaned up.

Each run gets a folder named by its start time (``2026-12-23_20-14-11``, ``-2`` added if two
runs start in the same second) under the runs directory (default ``huggiebot-sim`` in the
system's temporary directory, ``--runs-dir`` to choose), holding the services' logs, the
chest board's link, the secure bus's certificates, ``contacts.jsonl`` (every change of the
arms' contact with the person, written by arms-sim itself) and ``summary.json``. A run folder also
holds ``MARKER``, so cleaning up removes only what a run made: a folder is deleted only if it
has a run folder's name *and* its marker, and only beyond the newest ``--keep-runs``. A run
holds a lock on its marker while it runs, so a run still going (another simulation on this
machine) is never deleted, however many have started since.
"""

from __future__ import annotations

import fcntl
import logging
import os
import re
import shutil
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

log = logging.getLogger("huggiebot.sim")

MARKER = ".huggiebot-sim-run"
NAME_FORMAT = "%Y-%m-%d_%H-%M-%S"
RUN_NAME = re.compile(r"^\d{4}-\d\d-\d\d_\d\d-\d\d-\d\d(-\d+)?$")
DEFAULT_KEEP = 5
_held: list[int] = []  # this process's own run's lock, held until it exits
STAMP_LEN = len("2026-12-23_20-14-11")


def default_runs_dir() -> Path:
    return Path(tempfile.gettempdir()) / "huggiebot-sim"


def run_name(start: datetime, taken: Iterable[str] = ()) -> str:
    """The folder name of a run started at ``start``: its time, made unique among ``taken``."""
    base = start.strftime(NAME_FORMAT)
    names = set(taken)
    if base not in names:
        return base
    n = 2
    while f"{base}-{n}" in names:
        n += 1
    return f"{base}-{n}"


@dataclass(frozen=True)
class Entry:
    """One thing in the runs directory, as cleaning up sees it."""

    name: str
    is_dir: bool
    has_marker: bool
    running: bool = False  # its run still holds the marker's lock

    @property
    def is_run(self) -> bool:
        return self.is_dir and self.has_marker and bool(RUN_NAME.match(self.name))


def _order(name: str) -> tuple[str, int]:
    """Oldest first: by start time, then by the same second's suffix."""
    stamp, suffix = name[:STAMP_LEN], name[STAMP_LEN + 1 :]
    return stamp, int(suffix) if suffix else 1


def to_delete(entries: Iterable[Entry], keep: int, current: str | None = None) -> list[str]:
    """The run folders to delete so that the newest ``keep`` remain (0: keep all). Only run
    folders count and only they are ever named; ``current`` (this run) is never named."""
    if keep <= 0:
        return []
    runs = sorted((e for e in entries if e.is_run), key=lambda e: _order(e.name), reverse=True)
    kept = 1 if current in {e.name for e in runs} else 0
    out: list[str] = []
    for entry in runs:
        if entry.name == current:
            continue
        if kept < keep:
            kept += 1
        elif not entry.running:  # still going: kept, and counted among the newest
            out.append(entry.name)
    return out


def scan(runs_dir: Path) -> list[Entry]:
    if not runs_dir.is_dir():
        return []
    out = []
    for p in runs_dir.iterdir():
        marker = p / MARKER
        has = marker.is_file()
        out.append(Entry(p.name, p.is_dir() and not p.is_symlink(), has, has and _locked(marker)))
    return out


def release() -> None:
    """This process's run is over: its folder may be cleaned up by later runs."""
    while _held:
        os.close(_held.pop())


def _locked(marker: Path) -> bool:
    """Whether a run holds this marker's lock (it is still running)."""
    try:
        fd = os.open(marker, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # closing drops a lock taken here
    return False


def create(runs_dir: Path, start: datetime, keep: int) -> Path:
    """Make this run's folder under ``runs_dir`` and delete the runs beyond the newest
    ``keep`` (this one included)."""
    runs_dir.mkdir(parents=True, exist_ok=True)
    for _ in range(100):  # another run may take the same name between scan and mkdir
        folder = runs_dir / run_name(start, (e.name for e in scan(runs_dir)))
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        break
    else:
        raise FileExistsError(f"no free run folder name in {runs_dir}")
    marker = folder / MARKER
    marker.write_text("a huggiebot sim run; deleted when older runs are cleaned up\n")
    release()  # one run per process: an earlier one of ours is over
    fd = os.open(marker, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    _held.append(fd)
    for name in to_delete(scan(runs_dir), keep, current=folder.name):
        shutil.rmtree(runs_dir / name, ignore_errors=True)
        log.info("deleted an old run folder: %s (--keep-runs %d)", runs_dir / name, keep)
    return folder
