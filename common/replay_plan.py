"""What a replay plays and when: selection, renaming and timing of recorded records, no I/O.

``plan(records, options)`` yields ``(due_s, record)``: ``due_s`` is when, counted from the
start of playback, the record is to be put, the recording's own spacing divided by the
speed. Keys are chosen by Zenoh key expressions (``include``/``exclude``, relative to
``huggiebot/*/`` unless they start with ``huggiebot/``) or by the services a recording
stands in for (``stand_in``: the keys the access table lets them publish). ``robot`` moves
every key to another robot id. Restamping moves every message's ``t`` by one shift (``seq``
and every other field stay as recorded), so that old data looks live to services that refuse
messages far from their clock.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import zenoh

from common import access
from common.codec import DecodeError
from common.keys import ROOT, robot_of
from common.messages import decode_any
from common.recording import LIVELINESS, NS, UNDECODABLE, Record


@dataclass(frozen=True)
class ReplayOptions:
    speed: float = 1.0
    start_s: float = 0.0  # from the recording's first record
    end_s: float | None = None
    include: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ()
    stand_in: tuple[str, ...] = ()  # identities of common.access
    robot: str | None = None

    def __post_init__(self) -> None:
        if not self.speed > 0:
            raise ValueError(f"speed must be above 0, not {self.speed}")
        if self.start_s < 0 or (self.end_s is not None and self.end_s <= self.start_s):
            raise ValueError(f"time range {self.start_s}..{self.end_s} s is empty")
        unknown = set(self.stand_in) - set(access.IDENTITIES)
        if unknown:
            raise ValueError(
                f"unknown service(s) {sorted(unknown)}; one of {', '.join(access.SERVICES)}"
            )


def absolute(pattern: str) -> str:
    return pattern if pattern.startswith(ROOT + "/") else f"{ROOT}/*/{pattern}"


class KeyFilter:
    """Which recorded keys a replay puts."""

    def __init__(self, options: ReplayOptions) -> None:
        self._include = [zenoh.KeyExpr(absolute(p)) for p in options.include]
        self._exclude = [zenoh.KeyExpr(absolute(p)) for p in options.exclude]
        self._stand_in = options.stand_in
        self._decided: dict[str, bool] = {}  # a recording has few keys and many records

    def __call__(self, key: str) -> bool:
        found = self._decided.get(key)
        if found is None:
            found = self._decided[key] = self._decide(key)
        return found

    def _decide(self, key: str) -> bool:
        k = zenoh.KeyExpr(key)
        if self._include and not any(p.intersects(k) for p in self._include):
            return False
        if any(p.intersects(k) for p in self._exclude):
            return False
        if self._stand_in:
            robot = robot_of(key)
            return any(access.may_put(who, robot, key) for who in self._stand_in)
        return True


def renamed(key: str, robot: str | None) -> str:
    if robot is None:
        return key
    _root, _old, rest = key.split("/", 2)
    return f"{ROOT}/{robot}/{rest}"


def restamped(record: Record, shift_s: float) -> Record:
    """The record with its message's ``t`` moved by ``shift_s`` (payload re-encoded)."""
    if not shift_s or record.kind in (LIVELINESS, UNDECODABLE):
        return record
    try:
        msg = decode_any(record.payload)
    except DecodeError:
        return record
    moved = dataclasses.replace(msg, t=msg.t + shift_s)  # type: ignore[type-var]
    return dataclasses.replace(
        record, payload=moved.encode(), publish_ns=record.publish_ns + round(shift_s * NS)
    )


def plan(
    records: Iterable[Record], options: ReplayOptions, restamp_to: float | None = None
) -> Iterator[tuple[float, Record]]:
    """The records to put, each with its due time from the start of playback (seconds).

        ``records`` must be in log-time order (``read_records`` gives them so); the first record
        of the recording, selected or not, is time zero of ``start_s`` and ``end_s``; the tokens
    alive at ``start_s`` are declared first. With
        ``restamp_to`` (Unix time), every message's ``t`` moves by the same amount, so that the
        first record played is stamped as received at ``restamp_to``.
    """
    shift_s = 0.0
    keep = KeyFilter(options)
    first: int | None = None
    begin: int | None = None
    alive_before: dict[str, Record] = {}  # liveliness as it stood at start_s
    for record in records:
        if first is None:
            first = record.log_ns
        offset_s = (record.log_ns - first) / NS
        if not keep(record.key):
            continue
        if offset_s < options.start_s:
            if record.kind == LIVELINESS:
                alive_before[record.key] = record
            continue
        if options.end_s is not None and offset_s > options.end_s:
            return
        if begin is None:
            begin = record.log_ns
            if restamp_to is not None:
                shift_s = restamp_to - begin / NS
            for token in alive_before.values():
                if token.alive:
                    yield 0.0, dataclasses.replace(token, key=renamed(token.key, options.robot))
        due = (record.log_ns - begin) / NS / options.speed
        out = dataclasses.replace(record, key=renamed(record.key, options.robot))
        yield due, restamped(out, shift_s)
