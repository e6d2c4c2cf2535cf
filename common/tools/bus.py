"""``huggiebot bus``: look at the bus like ``ros2 node list`` / ``ros2 topic``.

``list`` the live services with their health, ``keys`` every key in use, ``hz`` the rate,
jitter and sequence gaps of a key, ``echo`` messages decoded, ``pub`` a message, ``wait``
until services are up (``common/tools/bus_wait.py``). The tools
only look (identity ``observer``) except ``pub``. Zenoh's callbacks here only copy what
arrives; counting, decoding and printing happen on the main thread.
"""

from __future__ import annotations

import argparse
import difflib
import json
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Final, TypeAlias

import msgpack
import zenoh

from common import access, logs
from common.bus import open_session
from common.codec import DecodeError
from common.config import Source
from common.display import (
    INLINE_MAX,
    LIST_HEADERS,
    encoding_kind,
    format_message,
    hz_line,
    message_json,
    service_rows,
    table,
)
from common.keys import ROOT, Keys
from common.messages import Message, ServiceStatus, decode_any, message_types, wire_encoding
from common.rates import KeyTally, Stream
from common.runtime import Service, ServiceSettings
from common.tools import bus_wait

QUIET_NOTE_S: Final = 3.0
"""After this long with nothing on KEYEXPR, echo and hz say so and name the keys in use."""

_POLL_S: Final = 0.05
_TAP_LIMIT: Final = 100_000  # samples waiting for the main thread; more are counted, dropped
_SENDER_FIELDS: Final = ("sender", "service")

KEYS_HELP = """\
Every key published to during the window, with: KIND, the kind and version at the head of
each payload ('?' when the payload is not a message); ENCODING, the kind and version the
sample's Zenoh encoding names (our publishers send application/msgpack;huggiebot.<kind>.v<N>;
anything else is shown as it came, e.g. zenoh/bytes from a put without an encoding); COUNT
and RATE over the window; DECLARED, who may publish the key according to the access table
(common/access.py; '-' for a key the table does not list); SEEN, the values of the messages'
own 'sender' or 'service' field, for the kinds that have one ('-' otherwise). Zenoh does not
tell a subscriber who published a sample, so nothing else is claimed."""


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    _configure_list(sub)
    _configure_keys(sub)
    _configure_hz(sub)
    _configure_echo(sub)
    _configure_pub(sub)
    bus_wait.configure(sub)


Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


def _configure_list(sub: Subparsers) -> None:
    ls = sub.add_parser(
        "list",
        help="the services alive on the bus, with state, uptime and counters",
        description="List the services that hold a liveliness token, with each one's state, "
        "uptime, messages received and published, messages dropped (invalid + inbox "
        "overflow) and handler errors, from the ServiceStatus it publishes every status "
        "period (1 s by default). Waits until every live service has reported (or "
        "--timeout). Exits 1 when no service is alive.",
    )
    ls.add_argument("--all-robots", action="store_true", help="every robot id, not only ours")
    ls.add_argument(
        "--timeout",
        type=float,
        default=3.0,
        help="the longest to wait for the services and their statuses, in seconds (default 3)",
    )


def _configure_keys(sub: Subparsers) -> None:
    keys = sub.add_parser(
        "keys",
        help="every key in use: kind, count, rate, publishers",
        description=KEYS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    keys.add_argument(
        "keyexpr", nargs="?", default="**", help="what to watch, relative to the robot (**)"
    )
    keys.add_argument("--duration", type=float, default=2.0, help="seconds to watch (default 2)")
    keys.add_argument("--all-robots", action="store_true", help="every robot id, not only ours")


def _configure_hz(sub: Subparsers) -> None:
    hz = sub.add_parser(
        "hz",
        help="rate, jitter and sequence gaps of a key, every second",
        description="Print, every second and for each key matching KEYEXPR: the rate, the "
        "mean, standard deviation (jitter), min and max of the intervals between arrivals "
        "over the last --window messages, and the gaps in the messages' seq numbers since "
        "the start (gaps: places where numbers were skipped; missing: how many; back: a "
        "number not above the previous one, e.g. a publisher that restarted). Times are "
        "arrival times on this host. Exits 1 if nothing arrived.",
    )
    hz.add_argument("keyexpr", help="key expression, relative to the robot unless absolute")
    hz.add_argument("--window", type=int, default=100, help="messages per window (default 100)")
    hz.add_argument("--count", type=int, default=0, help="exit after this many (0: never)")
    hz.add_argument("--timeout", type=float, default=0.0, help="exit after S seconds (0: never)")


def _configure_echo(sub: Subparsers) -> None:
    echo = sub.add_parser(
        "echo",
        help="print decoded messages live, one line each",
        description="Print every message on KEYEXPR, decoded, one line each. A key that does "
        "not start with 'huggiebot/' is taken relative to the robot: 'chest/sample' means "
        "'huggiebot/<robot>/chest/sample'. Wildcards: '*' one chunk, '**' any. Arrays of up "
        f"to {INLINE_MAX} numbers are shown whole, larger ones as <dtype shape>; gesture "
        "probabilities are labelled with the gesture names. Invalid messages are counted "
        "and logged, never printed; a message stamped further than [runtime] max_skew_s "
        "from this host's clock, which services refuse, is printed marked. If nothing "
        f"arrives within {QUIET_NOTE_S:g} s, a note on stderr names the keys in use that are "
        "closest to KEYEXPR.",
    )
    echo.add_argument("keyexpr", help="key expression, e.g. chest/sample or 'huggiebot/**'")
    echo.add_argument("--count", type=int, default=0, help="exit after this many (0: never)")
    echo.add_argument("--timeout", type=float, default=0.0, help="exit after S seconds (0: never)")
    echo.add_argument(
        "--json",
        action="store_true",
        help='one JSON object per line: {"key", "kind", "fields"} (large arrays summarised)',
    )
    echo.add_argument(
        "--field",
        action="append",
        dest="fields",
        metavar="NAME",
        help="print only this field (repeatable); messages with none of them are skipped",
    )


def _configure_pub(sub: Subparsers) -> None:
    pub = sub.add_parser(
        "pub",
        help="publish a message from the command line",
        description="Publish a message: KIND is a message kind (see --list-kinds); FIELD=VALUE "
        "pairs give its fields, VALUE as JSON (text without quotes is taken as text). seq and "
        "t are filled in when left out (seq: microseconds since 1970, so it grows across "
        "runs). Example: huggiebot bus pub arms/command arm_command sender=behavior id=c1 "
        'kind=gesture \'params={"gesture": "rub"}\'',
    )
    pub.add_argument("keyexpr", nargs="?", help="key, relative to the robot unless absolute")
    pub.add_argument("kind", nargs="?", help="message kind")
    pub.add_argument("fields", nargs="*", help="FIELD=VALUE pairs")
    pub.add_argument("--rate", type=float, default=1.0, help="messages per second when --count>1")
    pub.add_argument("--count", type=int, default=1, help="how many to publish")
    pub.add_argument("--list-kinds", action="store_true", help="list message kinds and fields")


def resolve_key(keys: Keys, keyexpr: str) -> str:
    return keyexpr if keyexpr.startswith(ROOT + "/") else f"{ROOT}/{keys.robot}/{keyexpr}"


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("bus", settings.log)
    actions: dict[str, Callable[[ServiceSettings, argparse.Namespace], int]] = {
        "list": _list,
        "keys": _keys,
        "hz": _hz,
        "echo": _echo,
        "pub": _pub,
        "wait": bus_wait.run,
    }
    return actions[args.action](settings, args)


# pure helpers ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Header:
    """The head of a message on the wire: ``[kind, version, seq, ...]``."""

    kind: str
    version: int
    seq: int | None


def peek(payload: bytes) -> Header | None:
    """Kind, version and seq of a payload without decoding the rest (a depth frame's pixels
    are never touched); None when the payload is not shaped like a message."""
    unpacker = msgpack.Unpacker(raw=False, max_buffer_size=max(len(payload), 1))
    try:
        unpacker.feed(payload)
        size = unpacker.read_array_header()
        if size < 2:
            return None
        kind, version = unpacker.unpack(), unpacker.unpack()
        seq = unpacker.unpack() if size > 2 else None
    except (msgpack.UnpackException, ValueError):
        return None
    if not isinstance(kind, str) or type(version) is not int:
        return None
    return Header(kind, version, seq if type(seq) is int else None)


def who_of(key: str) -> tuple[str, str]:
    """(robot, service) of ``huggiebot/<robot>/alive/<service>`` or ``.../status/<service>``."""
    parts = key.split("/")
    return parts[1], parts[-1]


def list_settled(
    elapsed_s: float,
    quiet_s: float,
    alive: set[tuple[str, str]],
    reported: Iterable[tuple[str, str]],
    min_s: float = 0.5,
    min_quiet_s: float = 0.3,
) -> bool:
    """Whether ``bus list`` has waited enough: every live service has reported a status, and
    no new token came for a while (tokens of peers met late arrive in that time)."""
    return elapsed_s >= min_s and quiet_s >= min_quiet_s and alive <= set(reported)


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


def declared_publishers(key: str) -> tuple[str, ...] | None:
    """Who may publish the concrete ``key`` according to the access table; None if unlisted."""
    parts = key.split("/", 2)
    if len(parts) < 3 or parts[0] != ROOT:
        return None
    for route in access.ROUTES:
        if route.key == parts[2]:
            return route.publishers
    return None


def kind_text(header: Header | None) -> str:
    if header is None or header.kind not in message_types():
        return "?"
    return f"{header.kind} v{header.version}"


def encoding_text(encoding: str) -> str:
    ours = encoding_kind(encoding)
    return f"{ours[0]} v{ours[1]}" if ours else encoding


def senders_of(header: Header | None, payload: bytes) -> list[str]:
    """The ``sender``/``service`` field of the kinds that carry one (decoded only for them)."""
    cls = message_types().get(header.kind) if header else None
    if cls is None or not any(f in cls._names for f in _SENDER_FIELDS):
        return []
    try:
        msg = decode_any(payload)
    except DecodeError:
        return []
    return [str(getattr(msg, f)) for f in _SENDER_FIELDS if f in cls._names]


def keys_rows(tallies: dict[str, KeyTally], window_s: float) -> list[list[str]]:
    rows = []
    for key in sorted(tallies):
        tally = tallies[key]
        declared = declared_publishers(key)
        rows.append(
            [
                key,
                ", ".join(sorted(tally.kinds)),
                ", ".join(sorted(encoding_text(e) for e in tally.encodings)),
                str(tally.count),
                f"{tally.rate_hz(window_s):.1f}",
                ", ".join(declared) if declared else "-",
                ", ".join(sorted(tally.senders)) or "-",
            ]
        )
    return rows


KEYS_HEADERS: Final = ("KEY", "KIND", "ENCODING", "COUNT", "RATE/s", "DECLARED", "SEEN")


# taps on the bus ---------------------------------------------------------------------------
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


def _say_dropped(tap: Tap) -> None:
    if tap.dropped:
        print(f"{tap.dropped} sample(s) not counted: this tool fell behind", file=sys.stderr)


# list --------------------------------------------------------------------------------------
def _list(settings: ServiceSettings, args: argparse.Namespace) -> int:
    keys = Keys.fleet() if args.all_robots else Keys(settings.bus.robot)
    session = open_session(settings.bus)
    try:
        alive, statuses = _watch_services(session, keys, args.timeout)
    finally:
        session.close()
    if not alive:
        print("no live services", file=sys.stderr)
        return 1
    print(table(LIST_HEADERS, service_rows(alive, statuses)))
    silent = sorted(f"{r}/{s}" for r, s in alive - set(statuses))
    if silent:
        print(f"no status within {args.timeout:g} s from: {', '.join(silent)}", file=sys.stderr)
    return 0


def _watch_services(
    session: zenoh.Session, keys: Keys, timeout_s: float
) -> tuple[set[tuple[str, str]], dict[tuple[str, str], ServiceStatus]]:
    watch = ServiceWatch(session, keys)
    started = time.monotonic()
    try:
        while True:
            alive, statuses, last_token = watch.snapshot()
            now = time.monotonic()
            if now - started >= timeout_s or list_settled(
                now - started, now - last_token, alive, statuses
            ):
                return alive, statuses
            time.sleep(_POLL_S)
    finally:
        watch.close()


# keys --------------------------------------------------------------------------------------
def _keys(settings: ServiceSettings, args: argparse.Namespace) -> int:
    keys = Keys.fleet() if args.all_robots else Keys(settings.bus.robot)
    expr = resolve_key(keys, args.keyexpr)
    tallies: dict[str, KeyTally] = {}
    session = open_session(settings.bus)
    try:
        tap = Tap(session, expr)
        deadline = time.monotonic() + args.duration
        while time.monotonic() < deadline:
            time.sleep(_POLL_S)
            _tally(tallies, tap.drain())
        tap.close()
        _tally(tallies, tap.drain())
        _say_dropped(tap)
    finally:
        session.close()
    if not tallies:
        print(f"nothing published on {expr} in {args.duration:g} s", file=sys.stderr)
        return 1
    print(table(KEYS_HEADERS, keys_rows(tallies, args.duration)))
    return 0


def _tally(tallies: dict[str, KeyTally], arrivals: list[Arrival]) -> None:
    for a in arrivals:
        header = peek(a.payload)
        tally = tallies.setdefault(a.key, KeyTally())
        tally.add(kind_text(header), a.encoding, senders_of(header, a.payload))


# hz ----------------------------------------------------------------------------------------
def _hz(settings: ServiceSettings, args: argparse.Namespace) -> int:
    if args.window < 2:
        print("--window needs at least 2 messages", file=sys.stderr)
        return 2
    keys = Keys(settings.bus.robot)
    expr = resolve_key(keys, args.keyexpr)
    streams: dict[str, Stream] = {}
    session = open_session(settings.bus)
    try:
        tap, watch = Tap(session, expr), KeyWatch(session)
        _hz_loop(args, tap, watch, streams, keys.robot, expr)
        _say_dropped(tap)
    finally:
        session.close()
    if not streams:
        print(f"no messages on {expr}", file=sys.stderr)
        return 1
    return 0


def _hz_loop(
    args: argparse.Namespace,
    tap: Tap,
    watch: KeyWatch,
    streams: dict[str, Stream],
    robot: str,
    expr: str,
) -> None:
    started = time.monotonic()
    next_report = started + 1.0
    noted = False
    while True:
        time.sleep(_POLL_S)
        for a in tap.drain():
            header = peek(a.payload)
            stream = streams.setdefault(a.key, Stream(args.window))
            stream.add(a.at, header.seq if header else None)
        now = time.monotonic()
        total = sum(s.total for s in streams.values())
        done = bool(args.count and total >= args.count) or bool(
            args.timeout and now - started >= args.timeout
        )
        if now >= next_report or (done and streams):
            next_report = now + 1.0
            _hz_report(streams)
        if not noted and (streams or now - started >= QUIET_NOTE_S):
            noted = True
            if not streams:
                print(no_match_note(expr, robot, watch.seen(), QUIET_NOTE_S), file=sys.stderr)
            watch.close()
        if done:
            return


def _hz_report(streams: dict[str, Stream]) -> None:
    """One line per key; with several keys, a blank line ends each report."""
    for key in sorted(streams):
        s = streams[key]
        print(hz_line(key, s.stats(), s.seq, s.take_new()))
    if len(streams) > 1:
        print()
    sys.stdout.flush()


# echo --------------------------------------------------------------------------------------
def _echo(settings: ServiceSettings, args: argparse.Namespace) -> int:
    tool = Service("echo", settings, announce=False)
    key = resolve_key(tool.keys, args.keyexpr)
    names: list[str] | None = args.fields
    seen = 0
    started = time.monotonic()
    watch: KeyWatch | None = None
    noted_kinds: set[str] = set()

    def show(msg: Message, concrete: str) -> None:
        nonlocal seen
        if names and _missing_fields(msg, names, concrete, noted_kinds) == len(names):
            return
        skew = tool.skew_of(msg)  # a service would refuse it; echo shows it, marked
        if args.json:
            line = message_json(concrete, msg, names, skew)
        else:
            line = format_message(concrete, msg, names)
            if skew is not None:
                line += f"  [t is {skew:+.1f} s from this host's clock]"
        print(line, flush=True)
        seen += 1
        if args.count and seen >= args.count:
            tool.stop()

    def start_watch() -> None:
        nonlocal watch
        assert tool.session is not None
        watch = KeyWatch(tool.session)

    def check_time() -> None:
        nonlocal watch
        elapsed = time.monotonic() - started
        if watch is not None and elapsed >= QUIET_NOTE_S:
            if tool.counters.received == 0:
                print(
                    no_match_note(key, tool.keys.robot, watch.seen(), QUIET_NOTE_S), file=sys.stderr
                )
            watch.close()
            watch = None
        if args.timeout and elapsed >= args.timeout:
            tool.stop()

    tool.subscribe_any(key, show)
    tool.on_start(start_watch)
    tool.every(0.1, check_time)
    code = tool.run()
    if tool.counters.dropped_invalid:
        print(f"{tool.counters.dropped_invalid} invalid message(s) dropped", file=sys.stderr)
    return code


def _missing_fields(msg: Message, names: list[str], key: str, noted: set[str]) -> int:
    """How many of ``names`` the message lacks; the first time per kind, a note says which."""
    missing = [n for n in names if n not in type(msg)._names]
    if missing and msg.KIND not in noted:
        noted.add(msg.KIND)
        print(
            f"note: {msg.KIND} (on {key}) has no field {', '.join(missing)}; its fields: "
            f"{', '.join(type(msg)._names)}",
            file=sys.stderr,
        )
    return len(missing)


# pub ---------------------------------------------------------------------------------------
def _parse_fields(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise ValueError(f"{pair!r} is not FIELD=VALUE")
        try:
            out[name] = json.loads(text)
        except json.JSONDecodeError:
            out[name] = text
    return out


def _pub(settings: ServiceSettings, args: argparse.Namespace) -> int:
    kinds = message_types()
    if args.list_kinds or not args.kind:
        for kind, cls in sorted(kinds.items()):
            print(f"{kind}: {', '.join(cls._names)}")
        return 0 if args.list_kinds else 2
    found = kinds.get(args.kind)
    if found is None:
        print(f"unknown kind {args.kind!r}; known: {', '.join(sorted(kinds))}", file=sys.stderr)
        return 2
    cls = found
    try:
        fields = _parse_fields(args.fields)
        unknown = set(fields) - set(cls._names)
        if unknown:
            raise ValueError(f"{args.kind} has no field(s) {sorted(unknown)}; it has {cls._names}")
        # one build up front, so a bad field fails before the bus is opened
        cls(**{"seq": 0, "t": time.time(), **fields})
    except (ValueError, TypeError, DecodeError) as exc:
        print(f"cannot build {args.kind}: {exc}", file=sys.stderr)
        return 2
    keys = Keys(settings.bus.robot)
    key = resolve_key(keys, args.keyexpr)
    identity = settings.bus.identity or access.OBSERVER
    if settings.bus.secure and not access.may_put(identity, keys.robot, key):
        print(
            f"note: the access table does not let {identity!r} put on {key}; the router will "
            "drop it (HUGGIEBOT_IDENTITY names the certificate to use)",
            file=sys.stderr,
        )
    first_seq = int(time.time() * 1_000_000)  # numbers that grow across runs, like behavior's
    session = open_session(settings.bus, identity=identity)
    try:
        publisher = session.declare_publisher(key, encoding=wire_encoding(cls))
        time.sleep(0.3)  # give the new publisher time to meet the subscribers
        for i in range(args.count):
            msg = cls(**{"seq": first_seq + i, "t": time.time(), **fields})
            publisher.put(msg.encode())
            print(format_message(key, msg))
            if i + 1 < args.count:
                time.sleep(1.0 / args.rate)
        time.sleep(0.2)
        publisher.undeclare()
    finally:
        session.close()
    return 0
