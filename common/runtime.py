"""The runtime every service stands on.

A service declares its subscriptions, publishers and timers, then calls ``run()``. Zenoh's
callbacks only copy the payload into a bounded inbox (never blocking Zenoh's threads; what
overflows is counted); one worker, the main thread, decodes, validates and calls the handlers
in arrival order, and fires the timers, so service logic needs no locks. The runtime holds the
liveliness token ``huggiebot/<robot>/alive/<service>``, publishes a ServiceStatus every period,
and on SIGINT/SIGTERM undeclares everything, closes the session and returns 0.
"""

from __future__ import annotations

import logging
import queue
import signal
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import zenoh

from common.bus import open_session
from common.codec import DecodeError
from common.config import BusSettings, LogSettings, RuntimeSettings, Source, load
from common.keys import Keys, check_service_name, service_of_alive
from common.messages import Message, ServiceStatus, decode_any

M = TypeVar("M", bound=Message)
log = logging.getLogger("huggiebot.runtime")

_POLL_S = 0.05  # the longest the worker sleeps before it looks at the stop flag again


@dataclass(frozen=True)
class ServiceSettings:
    bus: BusSettings = field(default_factory=BusSettings)
    runtime: RuntimeSettings = field(default_factory=RuntimeSettings)
    log: LogSettings = field(default_factory=LogSettings)

    @classmethod
    def load(cls, source: Source | None = None) -> ServiceSettings:
        source = source or Source()
        return cls(
            bus=load(BusSettings, "bus", source),
            runtime=load(RuntimeSettings, "runtime", source),
            log=load(LogSettings, "log", source),
        )


@dataclass
class Counters:
    received: int = 0
    published: int = 0
    dropped_invalid: int = 0
    dropped_overflow: int = 0


class Publisher(Generic[M]):
    """A typed publisher: only messages of its type go out, each counted."""

    def __init__(self, service: Service, key: str, msg_type: type[M]) -> None:
        self.key = key
        self.msg_type = msg_type
        self._service = service
        self._pub: zenoh.Publisher | None = None
        self.seq = 0

    def next_seq(self) -> int:
        self.seq += 1
        return self.seq

    def put(self, msg: M) -> None:
        if not isinstance(msg, self.msg_type):
            raise TypeError(f"{self.key} carries {self.msg_type.__name__}, not {type(msg)}")
        if self._pub is None:
            raise RuntimeError(f"publisher {self.key} used before the service started")
        self._pub.put(msg.encode())
        self._service.counters.published += 1


@dataclass
class _Subscription:
    key: str
    msg_type: type[Message] | None
    handler: Callable[[Any, str], None]
    max_bytes: int


@dataclass
class _Timer:
    period_s: float
    fn: Callable[[], None]
    due: float = 0.0


class _Stop:
    """Inbox item that wakes the worker to stop."""


class Service:
    """Lifecycle, inbox, timers, liveliness and status for one named service."""

    def __init__(
        self,
        name: str,
        settings: ServiceSettings | None = None,
        *,
        robot: str | None = None,
        announce: bool = True,
    ) -> None:
        """``announce=False`` is for tools (echo, list): no liveliness token, no status."""
        self.name = check_service_name(name)
        self.settings = settings or ServiceSettings.load()
        self.keys = Keys(robot or self.settings.bus.robot)
        self.counters = Counters()
        self.state = "starting"
        self.status_detail: Callable[[], dict[str, Any]] = dict
        self.session: zenoh.Session | None = None
        self.announce = announce
        self._subs: list[_Subscription] = []
        self._pubs: list[Publisher[Any]] = []
        self._timers: list[_Timer] = []
        self._alive_watchers: list[tuple[str, Callable[[str, bool], None]]] = []
        self._on_start: list[Callable[[], None]] = []
        self._threads: list[threading.Thread] = []
        self._declared: list[Any] = []
        self._inbox: queue.Queue[Any] = queue.Queue(maxsize=self.settings.runtime.inbox)
        self._stop = threading.Event()
        self._started = time.monotonic()
        self._invalid_by_key: dict[str, int] = {}
        self._status_pub = self.publisher(self.keys.status(self.name), ServiceStatus)

    # declaration ---------------------------------------------------------------------------
    def subscribe(self, key: str, msg_type: type[M], handler: Callable[[M, str], None]) -> None:
        """Decode ``msg_type`` from ``key`` and call ``handler(msg, concrete_key)``."""
        self._subs.append(_Subscription(key, msg_type, handler, msg_type.MAX_BYTES))

    def subscribe_any(
        self, key: str, handler: Callable[[Message, str], None], max_bytes: int = 1 << 22
    ) -> None:
        """Decode any known message kind from ``key`` (tools such as ``bus echo``)."""
        self._subs.append(_Subscription(key, None, handler, max_bytes))

    def publisher(self, key: str, msg_type: type[M]) -> Publisher[M]:
        pub = Publisher(self, key, msg_type)
        self._pubs.append(pub)
        return pub

    def put(self, key: str, msg: Message) -> None:
        """Publish on a key chosen at run time (e.g. one per robot of a fleet), counted."""
        if self.session is None:
            raise RuntimeError("put() before the service started")
        self.session.put(key, msg.encode())
        self.counters.published += 1

    def every(self, period_s: float, fn: Callable[[], None]) -> None:
        """Call ``fn`` on the worker every ``period_s`` seconds (wall-clock scheduling)."""
        self._timers.append(_Timer(period_s, fn))

    def on_start(self, fn: Callable[[], None]) -> None:
        self._on_start.append(fn)

    def thread(self, target: Callable[[threading.Event], None], name: str) -> None:
        """Run ``target(stop_event)`` in a thread once the bus is up; joined at shutdown.

        For blocking hardware reads (a serial port) that must not wait on the worker.
        """
        self._threads.append(
            threading.Thread(target=self._guard_thread, args=(target,), name=name, daemon=True)
        )

    def _guard_thread(self, target: Callable[[threading.Event], None]) -> None:
        try:
            target(self._stop)
        except Exception:
            log.exception("thread failed; stopping the service")
            self._stop.set()

    def watch_alive(self, handler: Callable[[str, bool], None], pattern: str = "*") -> None:
        """``handler(service, alive)`` whenever a liveliness token appears or vanishes."""
        self._alive_watchers.append((self.keys.alive(pattern), handler))

    # lifecycle -----------------------------------------------------------------------------
    def stop(self) -> None:
        self._stop.set()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def run(self, install_signals: bool = True) -> int:
        """Open the bus, serve until stopped, clean up; returns the exit code."""
        if install_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, lambda *_: self._stop.set())
        self.session = open_session(self.settings.bus, self._stop)
        try:
            self._declare(self.session)
            self.state = "running"
            for fn in self._on_start:
                fn()
            for thread in self._threads:
                thread.start()
            self._loop()
        finally:
            self.state = "stopping"
            self._close()
        return 0

    def _declare(self, session: zenoh.Session) -> None:
        for pub in self._pubs:
            pub._pub = session.declare_publisher(pub.key)
            self._declared.append(pub._pub)
        for index, sub in enumerate(self._subs):
            self._declared.append(
                session.declare_subscriber(sub.key, self._zenoh_callback(index, sub.max_bytes))
            )
        for index, (pattern, _) in enumerate(self._alive_watchers):
            self._declared.append(
                session.liveliness().declare_subscriber(
                    pattern, self._alive_callback(index), history=True
                )
            )
        now = time.monotonic()
        for timer in self._timers:
            timer.due = now + timer.period_s
        if self.announce:
            self._declared.append(session.liveliness().declare_token(self.keys.alive(self.name)))
            self.every(self.settings.runtime.status_period_s, self._publish_status)
            self._timers[-1].due = now

    def _zenoh_callback(self, index: int, max_bytes: int) -> Callable[[zenoh.Sample], None]:
        def callback(sample: zenoh.Sample) -> None:
            payload = sample.payload.to_bytes()
            key = str(sample.key_expr)
            if len(payload) > max_bytes:
                self._enqueue(("invalid", key, f"payload of {len(payload)} bytes is oversize"))
                return
            self._enqueue(("msg", index, key, payload))

        return callback

    def _alive_callback(self, index: int) -> Callable[[zenoh.Sample], None]:
        def callback(sample: zenoh.Sample) -> None:
            alive = sample.kind == zenoh.SampleKind.PUT
            self._enqueue(("alive", index, str(sample.key_expr), alive))

        return callback

    def _enqueue(self, item: Any) -> None:
        try:
            self._inbox.put_nowait(item)
        except queue.Full:
            self.counters.dropped_overflow += 1
            if self.counters.dropped_overflow in (1, 10, 100, 1000, 10000):
                log.warning(
                    "inbox full: %d messages dropped so far (worker too slow)",
                    self.counters.dropped_overflow,
                )

    def _loop(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            next_due = now + _POLL_S
            for timer in self._timers:
                if timer.due <= now:
                    timer.due = max(timer.due + timer.period_s, now)
                    self._guard(timer.fn)
                next_due = min(next_due, timer.due)
            try:
                item = self._inbox.get(timeout=max(0.0, next_due - time.monotonic()))
            except queue.Empty:
                continue
            self._handle(item)

    def _handle(self, item: Any) -> None:
        kind = item[0]
        if kind == "msg":
            _, index, key, payload = item
            sub = self._subs[index]
            self.counters.received += 1
            try:
                msg = sub.msg_type.decode(payload) if sub.msg_type else decode_any(payload)
            except DecodeError as exc:
                self._invalid(key, str(exc))
                return
            self._guard(lambda: sub.handler(msg, key))
        elif kind == "alive":
            _, index, key, alive = item
            handler = self._alive_watchers[index][1]
            self._guard(lambda: handler(service_of_alive(key), alive))
        elif kind == "invalid":
            self.counters.received += 1
            self._invalid(item[1], item[2])

    def _invalid(self, key: str, why: str) -> None:
        self.counters.dropped_invalid += 1
        count = self._invalid_by_key.get(key, 0) + 1
        self._invalid_by_key[key] = count
        if count in (1, 10, 100, 1000) or count % 10000 == 0:
            log.warning(
                "dropped invalid message on %s (%d so far): %s",
                key,
                count,
                why,
                extra={"fields": {"key": key, "count": count}},
            )

    def _guard(self, fn: Callable[[], None]) -> None:
        """A handler that raises is a bug: log it loudly, keep serving the others."""
        try:
            fn()
        except Exception:
            log.exception("handler failed")

    def _publish_status(self) -> None:
        c = self.counters
        self._status_pub.put(
            ServiceStatus(
                seq=self._status_pub.next_seq(),
                t=time.time(),
                service=self.name,
                state=self.state,
                uptime_s=time.monotonic() - self._started,
                received=c.received,
                published=c.published,
                dropped_invalid=c.dropped_invalid,
                dropped_overflow=c.dropped_overflow,
                detail=self.status_detail(),
            )
        )

    def _close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            if thread.is_alive():
                thread.join(timeout=1.0)
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except Exception as exc:  # already gone with the session: nothing to undo
                log.debug("undeclare failed: %s", exc)
        self._declared.clear()
        if self.session is not None:
            self.session.close()
            self.session = None
        log.info("stopped", extra={"fields": self._counter_fields()})

    def _counter_fields(self) -> dict[str, int]:
        c = self.counters
        return {
            "received": c.received,
            "published": c.published,
            "dropped_invalid": c.dropped_invalid,
            "dropped_overflow": c.dropped_overflow,
        }


def alive_services(session: zenoh.Session, keys: Keys, timeout_s: float = 1.0) -> set[str]:
    """The services whose liveliness tokens are on the bus now."""
    replies = session.liveliness().get(keys.alive("*"), timeout=timeout_s)
    found = set()
    for reply in replies:
        if reply.ok is not None:
            found.add(service_of_alive(str(reply.ok.key_expr)))
    return found


def wait_for_services(
    session: zenoh.Session,
    keys: Keys,
    services: Iterable[str],
    timeout_s: float,
    poll_s: float = 0.2,
) -> set[str]:
    """Wait until every named service is alive; returns those still missing at the timeout."""
    wanted = set(services)
    deadline = time.monotonic() + timeout_s
    while True:
        missing = wanted - alive_services(session, keys, timeout_s=min(1.0, timeout_s))
        if not missing or time.monotonic() >= deadline:
            return missing
        time.sleep(poll_s)
