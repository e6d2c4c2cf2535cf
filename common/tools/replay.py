"""``huggiebot replay FILE``: a recording played back onto the bus (like ``ros2 bag play``).

Every selected record is put on its key with its recorded spacing (divided by ``--speed``),
liveliness tokens appear and vanish as recorded, and the payloads are the recorded bytes
(with ``--keep-time``) or the same messages with ``t`` moved so the first one played is
stamped now (the default: services refuse messages far from their clock, ``[runtime]
max_skew_s``). So a recording stands in for the services that made it, e.g. ``--as
sensor,vision`` for the chest board and the camera, and live services downstream run on it.
"""

from __future__ import annotations

import argparse
import contextlib
import queue
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from common import access, logs
from common.bus import open_session
from common.config import Source
from common.messages import message_types, wire_encoding
from common.recording import (
    LIVELINESS,
    Record,
    RecordingError,
    read_records,
    recorded_channels,
)
from common.replay_plan import KeyFilter, ReplayOptions, plan, renamed
from common.runtime import ServiceSettings

_FINE_S = 0.003
PREFETCH = 20_000  # records read ahead of the clock


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[1] if __doc__ else ""
    parser.add_argument("file", type=Path, help="the recording (.mcap)")
    parser.add_argument("-r", "--speed", type=float, default=1.0, help="speed factor (2: twice)")
    parser.add_argument("-l", "--loop", action="store_true", help="play again and again")
    parser.add_argument(
        "--start", type=float, default=0.0, help="begin S seconds into the recording"
    )
    parser.add_argument("--end", type=float, help="end S seconds into the recording")
    parser.add_argument(
        "--include",
        action="append",
        default=[],
        metavar="KEYEXPR",
        help="play only keys matching (repeatable; relative to huggiebot/*/)",
    )
    parser.add_argument(
        "--exclude", action="append", default=[], metavar="KEYEXPR", help="skip keys matching"
    )
    parser.add_argument(
        "--as",
        dest="stand_in",
        default="",
        metavar="SERVICES",
        help="play only what these services publish (comma-separated, e.g. sensor,vision; "
        "from the access table, 'huggiebot config acl')",
    )
    parser.add_argument(
        "--to-robot", help="put everything under this robot id instead of the recorded one"
    )
    parser.add_argument(
        "--keep-time",
        action="store_true",
        help="put the recorded bytes unchanged (t as recorded): services then need "
        "HUGGIEBOT_RUNTIME_MAX_SKEW_S=0 for an old recording",
    )
    parser.add_argument(
        "--delay", type=float, default=1.0, help="seconds to wait after opening the bus"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("replay", settings.log)
    try:
        options = ReplayOptions(
            speed=args.speed,
            start_s=args.start,
            end_s=args.end,
            include=tuple(args.include),
            exclude=tuple(args.exclude),
            stand_in=tuple(s for s in args.stand_in.split(",") if s),
            robot=args.to_robot,
        )
        keys = _keys_of(args.file, options)
    except (ValueError, zenoh.ZError, RecordingError) as exc:
        print(f"huggiebot replay: {exc}", file=sys.stderr)
        return 2
    if not keys:
        print(f"huggiebot replay: nothing in {args.file} matches the selection", file=sys.stderr)
        return 2
    player = Player(settings, args.file, options, keep_time=args.keep_time, quiet=args.quiet)
    return player.run(keys, delay_s=args.delay, loop=args.loop)


def _keys_of(path: Path, options: ReplayOptions) -> dict[str, str]:
    """Every key the selection may put, with the kind it carries (from the file's channels,
    not its messages: a key with nothing in the time range only gets an unused publisher)."""
    keep = KeyFilter(options)
    return {renamed(key, options.robot): kind for key, kind in recorded_channels(path) if keep(key)}


def _note(text: str) -> None:
    print(f"note: {text}", file=sys.stderr)


class Player:
    def __init__(
        self,
        settings: ServiceSettings,
        path: Path,
        options: ReplayOptions,
        *,
        keep_time: bool = False,
        quiet: bool = False,
    ) -> None:
        self.settings = settings
        self.path = path
        self.options = options
        self.keep_time = keep_time
        self.quiet = quiet
        self.stop = threading.Event()
        self.stop_reading = threading.Event()
        self.late_ms: list[float] = []
        self.put = 0
        self._publishers: dict[str, Any] = {}
        self._tokens: dict[str, Any] = {}
        self._owner: dict[str, zenoh.Session] = {}

    def run(self, keys: dict[str, str], *, delay_s: float, loop: bool) -> int:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: self.stop.set())
        sessions: dict[str, zenoh.Session] = {}
        try:
            for identity in self.identities():
                sessions[identity] = open_session(self.settings.bus, self.stop, identity=identity)
            self._declare(sessions, keys)
            if self.stop.wait(delay_s):
                return 0
            while not self.stop.is_set():
                self._play_once()
                if not loop:
                    break
        finally:
            for token in self._tokens.values():
                token.undeclare()
            for pub in self._publishers.values():
                pub.undeclare()
            time.sleep(0.1)  # let the last puts leave before the session closes
            for session in sessions.values():
                session.close()
        self._report()
        return 0

    def identities(self) -> list[str]:
        """Whose certificates the player presents: on a secure bus with ``--as``, each stand-in
        service's own (one session each, so the router's access table sees the sensor's keys
        come from the sensor); otherwise the configured identity, or the observer's."""
        if self.settings.bus.identity:
            return [self.settings.bus.identity]
        if self.settings.bus.secure and self.options.stand_in:
            return list(self.options.stand_in)
        return [access.OBSERVER]

    def _declare(self, sessions: dict[str, zenoh.Session], keys: dict[str, str]) -> None:
        types = message_types()
        for key, kind in keys.items():
            session = self._session_for(sessions, key)
            if kind == LIVELINESS:
                continue
            cls = types.get(kind)
            encoding = wire_encoding(cls) if cls is not None else "application/octet-stream"
            self._publishers[key] = session.declare_publisher(
                key,
                encoding=zenoh.Encoding(encoding),
                congestion_control=zenoh.CongestionControl.BLOCK,  # late rather than lost
                reliability=zenoh.Reliability.RELIABLE,
            )

    def _session_for(self, sessions: dict[str, zenoh.Session], key: str) -> zenoh.Session:
        """The session of the first identity the access table lets put ``key`` (noted when
        none may: the router will drop it)."""
        robot = key.split("/")[1]
        allowed = [i for i in sessions if access.may_put(i, robot, key)]
        if self.settings.bus.secure and not allowed:
            _note(f"the access table does not let {', '.join(sessions)} put on {key}")
        session = sessions[allowed[0] if allowed else next(iter(sessions))]
        self._owner[key] = session
        return session

    def _play_once(self) -> None:
        restamp = None if self.keep_time else time.time()
        self.stop_reading.clear()
        ahead: queue.Queue[tuple[float, Record] | None] = queue.Queue(maxsize=PREFETCH)
        reader = threading.Thread(target=self._prefetch, args=(ahead, restamp), daemon=True)
        reader.start()
        started = time.monotonic()
        last_progress = started
        while (item := ahead.get()) is not None:
            due, record = item
            if self._wait_until(started + due):
                break
            self.late_ms.append((time.monotonic() - started - due) * 1e3)
            self._put(record)
            if not self.quiet and time.monotonic() - last_progress >= 5.0:
                last_progress = time.monotonic()
                print(
                    f"replay: {due * self.options.speed:7.1f} s of the recording, "
                    f"{self.put} messages",
                    file=sys.stderr,
                    flush=True,
                )
        self.stop_reading.set()
        reader.join(timeout=2.0)

    def _prefetch(
        self, ahead: queue.Queue[tuple[float, Record] | None], restamp: float | None
    ) -> None:
        """Read, decompress, select and restamp ahead of the clock, in a thread of its own,
        so a big chunk (a depth frame's) never makes the player late."""
        try:
            records = read_records(self.path, note=_note)
            for item in plan(records, self.options, restamp_to=restamp):
                while not self.stop_reading.is_set():
                    try:
                        ahead.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if self.stop_reading.is_set():
                    return
        finally:
            with contextlib.suppress(queue.Full):  # full: the player stopped taking
                ahead.put(None, timeout=1.0)

    def _wait_until(self, when: float) -> bool:
        """Sleep until the monotonic time ``when``; True if asked to stop meanwhile. The last
        few milliseconds are slept with time.sleep, which wakes far more exactly than an
        Event's wait."""
        coarse = when - time.monotonic() - _FINE_S
        if coarse > 0 and self.stop.wait(coarse):
            return True
        fine = when - time.monotonic()
        if fine > 0:
            time.sleep(fine)
        return self.stop.is_set()

    def _put(self, record: Record) -> None:
        """Liveliness as tokens; everything else as recorded, undecodable payloads too (they
        were on the bus; listeners count them as they did then)."""
        if record.kind == LIVELINESS:
            self._liveliness(record)
            return
        self._publishers[record.key].put(record.payload)
        self.put += 1

    def _liveliness(self, record: Record) -> None:
        token = self._tokens.pop(record.key, None)
        if token is not None:
            token.undeclare()
        if record.alive:
            session = self._owner[record.key]
            self._tokens[record.key] = session.liveliness().declare_token(record.key)

    def _report(self) -> None:
        late = np.asarray(self.late_ms or [0.0])
        print(
            f"replayed {self.put} messages from {self.path} at {self.options.speed:g}x; "
            f"timing error p50 {np.percentile(late, 50):.2f} ms, p99 "
            f"{np.percentile(late, 99):.2f} ms, max {late.max():.2f} ms",
            file=sys.stderr,
        )
