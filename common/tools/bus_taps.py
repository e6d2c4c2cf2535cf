"""Listening on the bus for the bus tools: Zenoh's callbacks here only copy what arrives;
counting, decoding and printing happen on the main thread. And what to say when a key is
quiet."""

from __future__ import annotations

import difflib
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Final

import zenoh

from common.bus import open_session
from common.codec import DecodeError
from common.config import BusSettings
from common.keys import ROOT, Keys
from common.messages import ServiceStatus

QUIET_NOTE_S: Final = 3.0
"""After this long with nothing on KEYEXPR, echo and hz say so and name the keys in use."""

POLL_S: Final = 0.05
_TAP_LIMIT: Final = 100_000  # samples waiting for the main thread; more are counted, dropped


@dataclass(frozen=True)
class Arrival:
    at: float  # time.monotonic() when the sample arrived
    key: str
    encoding: str
    payload: bytes


class Tap:
    """A subscriber whose callback only copies each sample into a bounded list."""

    def __init__(self, session: zenoh.Session, keyexpr: str) -> None:
        self._lock = threading.Lock()
        self._items: list[Arrival] = []
        self.dropped = 0
        self._sub = session.declare_subscriber(keyexpr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        item = Arrival(
            time.monotonic(), str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes()
        )
        with self._lock:
            if len(self._items) >= _TAP_LIMIT:
                self.dropped += 1
                return
            self._items.append(item)

    def drain(self) -> list[Arrival]:
        with self._lock:
            items, self._items = self._items, []
        return items

    def close(self) -> None:
        self._sub.undeclare()

    def say_dropped(self) -> None:
        if self.dropped:
            print(f"{self.dropped} sample(s) not counted: this tool fell behind", file=sys.stderr)


@contextmanager
def tapped(bus: BusSettings, keyexpr: str) -> Iterator[tuple[zenoh.Session, Tap]]:
    """A session with a ``Tap`` on ``keyexpr``; at the end, a note if the tap fell behind."""
    session = open_session(bus)
    try:
        tap = Tap(session, keyexpr)
        yield session, tap
        tap.say_dropped()
    finally:
        session.close()


class KeyWatch:
    """The keys published on anywhere under ``huggiebot/`` (names only, no payload copied)."""

    def __init__(self, session: zenoh.Session) -> None:
        self._lock = threading.Lock()
        self._seen: set[str] = set()
        self._sub: Any = session.declare_subscriber(f"{ROOT}/**", self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        with self._lock:
            self._seen.add(key)

    def seen(self) -> set[str]:
        with self._lock:
            return set(self._seen)

    def close(self) -> None:
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None


def who_of(key: str) -> tuple[str, str]:
    """(robot, service) of ``huggiebot/<robot>/alive/<service>`` or ``.../status/<service>``."""
    parts = key.split("/")
    return parts[1], parts[-1]


class ServiceWatch:
    """Liveliness tokens (``history``: those already there too) and the services' statuses."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self._lock = threading.Lock()
        self.alive: set[tuple[str, str]] = set()
        self.statuses: dict[tuple[str, str], ServiceStatus] = {}
        self.last_token = time.monotonic()
        self._subs = [
            session.liveliness().declare_subscriber(keys.alive("*"), self._on_token, history=True),
            session.declare_subscriber(keys.status("*"), self._on_status),
        ]

    def _on_token(self, sample: zenoh.Sample) -> None:
        who = who_of(str(sample.key_expr))
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(who)
                self.last_token = time.monotonic()
            else:
                self.alive.discard(who)

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            status = ServiceStatus.decode(sample.payload.to_bytes())
        except DecodeError:
            return
        with self._lock:
            self.statuses[who_of(str(sample.key_expr))] = status

    def snapshot(self) -> tuple[set[tuple[str, str]], dict[tuple[str, str], ServiceStatus], float]:
        with self._lock:
            return set(self.alive), dict(self.statuses), self.last_token

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


def no_match_note(wanted: str, robot: str, seen: Iterable[str], waited_s: float) -> str:
    """What to tell someone waiting on a key nothing is published on: the closest keys in use
    on this robot, or the robots that do publish, or that the bus is silent."""
    seen = set(seen)
    ours = sorted(k for k in seen if k.startswith(f"{ROOT}/{robot}/"))
    head = f"nothing on {wanted} after {waited_s:g} s"
    if ours:
        close = difflib.get_close_matches(wanted, ours, n=5, cutoff=0.3) or ours[:5]
        return (
            f"{head}; keys in use on robot {robot} closest to it: {', '.join(close)} "
            f"({len(ours)} keys in use; 'huggiebot bus keys' lists them)"
        )
    robots = sorted({p[1] for p in (k.split("/") for k in seen) if len(p) > 2 and p[0] == ROOT})
    if robots:
        return (
            f"{head}, and nothing is published for robot {robot}; robots publishing: "
            f"{', '.join(robots)} (--robot ID)"
        )
    return (
        f"{head}, and nothing is published on this bus at all: is anything running "
        "('huggiebot bus list')? same --bus-port / --connect as the services?"
    )
