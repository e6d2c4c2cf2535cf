"""The runtime every service stands on.

A service declares its subscriptions, publishers, timers and hardware threads, then calls
``run()``. Zenoh's callbacks only copy the payload into a bounded inbox (never blocking Zenoh's
threads; payloads above the type's size limit are refused before they are copied; what
overflows is counted); one worker, the main thread, decodes, validates and calls the handlers
in arrival order, and fires the timers, so service logic needs no locks. The runtime holds the
liveliness token ``huggiebot/<robot>/alive/<service>`` and publishes a ServiceStatus every
period.

No message and no handler can kill a service or pass unnoticed:

- Anything that fails to decode or validate is dropped as invalid: counted in
  ``dropped_invalid`` and logged, never raised. So is a message whose ``t`` is further than
  ``[runtime] max_skew_s`` from this host's clock (0 turns that off, for replays of old
  recordings); tools (``announce=False``, e.g. ``bus echo``) still receive such messages, and
  can ask ``skew_of(msg)`` to mark them.
- A handler or timer that raises is counted in ``handler_errors`` and logged (rate-limited);
  the service goes on serving.
- A *critical* handler, timer or alive watcher that raises is a failure of the service, and so
  is a hardware thread that raises, an exception escaping the worker, or an overflow of the
  priority inbox. On a failure the worker calls every ``on_failure`` action (the service's
  safe action, each guarded), publishes a last status with state ``failed``, closes cleanly,
  and ``run()`` returns EXIT_FAILED (70) so the supervisor restarts the service. A thread that
  returns normally is not a failure.
- Critical subscriptions and alive watchers feed a separate, bounded priority inbox that the
  worker always drains first, so a command never waits behind sensor traffic or is dropped
  by a full inbox. Critical publishers send reliably, at interactive-high priority, unbatched,
  and block rather than drop under congestion.

On SIGINT/SIGTERM the runtime undeclares everything, closes the session and returns 0.

For tests on real processes, ``HUGGIEBOT_FAULT_INJECTION=1`` makes ``run()`` install two
signal handlers: after SIGUSR1 every handler, alive watcher and timer of the service raises
``RuntimeError("injected fault")`` (the runtime's status timer excepted); after SIGUSR2
``failpoint(name)``, which hardware and control threads call once per loop iteration, raises.
Without it neither signal is touched and ``failpoint`` does nothing.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Final, Generic, TypeVar

import zenoh

from common import access
from common.bus import open_session
from common.codec import DecodeError
from common.config import BusSettings, LogSettings, RuntimeSettings, Source, load
from common.keys import Keys, check_service_name, service_of_alive
from common.messages import Message, ServiceStatus, decode_any, wire_encoding

M = TypeVar("M", bound=Message)
log = logging.getLogger("huggiebot.runtime")

EXIT_FAILED: Final = 70  # sysexits' EX_SOFTWARE: the service failed and should be restarted
PRIORITY_INBOX: Final = 1024  # critical samples waiting; more means the worker is stuck
FAULT_INJECTION_ENV: Final = "HUGGIEBOT_FAULT_INJECTION"

_POLL_S = 0.05  # the longest the worker sleeps before it looks at the stop flag again
_LOG_AT = (1, 10, 100, 1000)  # repeated problems are logged at these counts, then every 10,000

# Critical publishers: never dropped (block instead), ahead of data traffic, not batched.
# Reliability is set explicitly: zenoh-python's Reliability.DEFAULT reads BEST_EFFORT.
_CRITICAL_QOS: Final[dict[str, Any]] = {
    "congestion_control": zenoh.CongestionControl.BLOCK,
    "priority": zenoh.Priority.INTERACTIVE_HIGH,
    "express": True,
    "reliability": zenoh.Reliability.RELIABLE,
}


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
    handler_errors: int = 0


class Publisher(Generic[M]):
    """A typed publisher: only messages of its type go out, each counted."""

    def __init__(
        self, service: Service, key: str, msg_type: type[M], *, critical: bool = False
    ) -> None:
        self.key = key
        self.msg_type = msg_type
        self.critical = critical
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


def _name_of(fn: Callable[..., Any]) -> str:
    return str(getattr(fn, "__qualname__", None) or repr(fn))


@dataclass
class _Subscription:
    key: str
    msg_type: type[Message] | None
    handler: Callable[[Any, str], None]
    max_bytes: int
    critical: bool = False

    @property
    def what(self) -> str:
        return f"handler {_name_of(self.handler)} for {self.key}"


@dataclass
class _Timer:
    period_s: float
    fn: Callable[[], None]
    critical: bool = False
    injectable: bool = True  # False only for the runtime's own status timer
    due: float = 0.0

    @property
    def what(self) -> str:
        return f"timer {_name_of(self.fn)}"


@dataclass
class _AliveWatcher:
    pattern: str
    handler: Callable[[str, bool], None]
    critical: bool = False

    @property
    def what(self) -> str:
        return f"alive watcher {_name_of(self.handler)}"


class _Inbox:
    """Two bounded FIFOs under one lock; ``get`` always takes from the priority one first.

    What does not fit is refused (drop-newest), never waited for: ``put`` runs on Zenoh's
    threads. The lock is reentrant so that a signal handler on the worker may ``wake`` it.
    """

    def __init__(self, size: int, priority_size: int) -> None:
        self._ready = threading.Condition(threading.RLock())
        self._normal: deque[tuple[Any, ...]] = deque()
        self._priority: deque[tuple[Any, ...]] = deque()
        self._size = size
        self._priority_size = priority_size

    def put(self, item: tuple[Any, ...], priority: bool) -> bool:
        """Queue ``item``; False when its queue is full."""
        queue, limit = (
            (self._priority, self._priority_size) if priority else (self._normal, self._size)
        )
        with self._ready:
            if len(queue) >= limit:
                return False
            queue.append(item)
            self._ready.notify()
        return True

    def get(self, timeout: float) -> tuple[Any, ...] | None:
        """The next item, priority first; None when nothing came within ``timeout``."""
        with self._ready:
            if not self._priority and not self._normal:
                self._ready.wait(timeout)
            if self._priority:
                return self._priority.popleft()
            if self._normal:
                return self._normal.popleft()
            return None

    def wake(self) -> None:
        with self._ready:
            self._ready.notify()


class Service:
    """Lifecycle, inbox, timers, liveliness, status and failure handling for one service."""

    def __init__(
        self,
        name: str,
        settings: ServiceSettings | None = None,
        *,
        robot: str | None = None,
        announce: bool = True,
    ) -> None:
        """``announce=False`` is for tools (echo, list): no liveliness token, no status, and
        messages outside the clock window are passed on rather than dropped."""
        self.name = check_service_name(name)
        self.settings = settings or ServiceSettings.load()
        self.identity = self.settings.bus.identity or (name if announce else access.OBSERVER)
        """The name on this process's certificate, on a secure bus."""
        self.keys = Keys(robot or self.settings.bus.robot)
        self.counters = Counters()
        self.state = "starting"
        self.status_detail: Callable[[], dict[str, Any]] = dict
        self.session: zenoh.Session | None = None
        self.announce = announce
        self._subs: list[_Subscription] = []
        self._pubs: list[Publisher[Any]] = []
        self._timers: list[_Timer] = []
        self._alive_watchers: list[_AliveWatcher] = []
        self._on_start: list[Callable[[], None]] = []
        self._on_failure: list[Callable[[str], None]] = []
        self._threads: list[threading.Thread] = []
        self._declared: list[Any] = []
        self._inbox = _Inbox(self.settings.runtime.inbox, PRIORITY_INBOX)
        self._stop = threading.Event()
        self._started = time.monotonic()
        self._invalid_by_key: dict[str, int] = {}
        self._errors_by_handler: dict[str, int] = {}
        self._failure: str | None = None  # set on the worker once the service has failed
        self._pending_failure: str | None = None  # reported by another thread, for the worker
        self._pending_lock = threading.Lock()
        self._inject_handlers = False  # SIGUSR1 under HUGGIEBOT_FAULT_INJECTION=1
        self._inject_failpoints = False  # SIGUSR2 under HUGGIEBOT_FAULT_INJECTION=1
        self._injection_note: str | None = None  # logged by the worker, not the signal handler
        self._status_pub = self.publisher(self.keys.status(self.name), ServiceStatus)

    # declaration ---------------------------------------------------------------------------
    def subscribe(
        self,
        key: str,
        msg_type: type[M],
        handler: Callable[[M, str], None],
        *,
        critical: bool = False,
    ) -> None:
        """Decode ``msg_type`` from ``key`` and call ``handler(msg, concrete_key)``.

        ``critical``: the samples go to the priority inbox, and a handler that raises fails
        the service (safe actions, exit EXIT_FAILED) instead of being logged and skipped.
        """
        self._subs.append(_Subscription(key, msg_type, handler, msg_type.MAX_BYTES, critical))

    def subscribe_any(
        self, key: str, handler: Callable[[Message, str], None], max_bytes: int = 1 << 22
    ) -> None:
        """Decode any known message kind from ``key`` (tools such as ``bus echo``)."""
        self._subs.append(_Subscription(key, None, handler, max_bytes))

    def publisher(
        self, key: str, msg_type: type[M], *, critical: bool = False, first_seq: int = 0
    ) -> Publisher[M]:
        """``critical``: reliable, interactive-high priority, express, blocking when congested
        (a command must not be dropped; a put may then wait for the network). ``first_seq``:
        the sequence number before the first message (so one can continue across restarts).
        """
        if self.settings.bus.secure and not access.may_put(self.identity, self.keys.robot, key):
            log.error(
                "%s is not among %s's keys in the access table: the router will drop every "
                "message put on it",
                key,
                self.identity,
            )
        pub = Publisher(self, key, msg_type, critical=critical)
        pub.seq = first_seq
        self._pubs.append(pub)
        return pub

    def put(self, key: str, msg: Message) -> None:
        """Publish on a key chosen at run time (e.g. one per robot of a fleet), counted."""
        if self.session is None:
            raise RuntimeError("put() before the service started")
        self.session.put(key, msg.encode(), encoding=wire_encoding(type(msg)))
        self.counters.published += 1

    def every(self, period_s: float, fn: Callable[[], None], *, critical: bool = False) -> None:
        """Call ``fn`` on the worker every ``period_s`` seconds (wall-clock scheduling);
        ``critical``: if it raises, the service fails."""
        self._timers.append(_Timer(period_s, fn, critical))

    def on_start(self, fn: Callable[[], None]) -> None:
        self._on_start.append(fn)

    def on_failure(self, fn: Callable[[str], None]) -> None:
        """Register a safe action, called on the worker with the reason when the service fails.

        Several may be registered; each runs even if an earlier one raised. The bus is still
        open while they run, so an action may publish (e.g. a stop command).
        """
        self._on_failure.append(fn)

    def thread(self, target: Callable[[threading.Event], None], name: str) -> None:
        """Run ``target(stop_event)`` in a thread once the bus is up; joined at shutdown.

        For blocking hardware reads (a serial port) that must not wait on the worker. If the
        thread raises, the service fails; returning normally is not a failure.
        """
        self._threads.append(
            threading.Thread(target=self._guard_thread, args=(target, name), name=name, daemon=True)
        )

    def _guard_thread(self, target: Callable[[threading.Event], None], name: str) -> None:
        try:
            target(self._stop)
        except BaseException as exc:  # a dead hardware thread is a failure of the service
            log.critical("thread %s failed; the service fails", name, exc_info=True)
            self._report_failure(f"thread {name} failed: {type(exc).__name__}: {exc}")

    def watch_alive(
        self, handler: Callable[[str, bool], None], pattern: str = "*", *, critical: bool = False
    ) -> None:
        """``handler(service, alive)`` whenever a liveliness token appears or vanishes;
        ``critical``: through the priority inbox, and a handler that raises fails the service."""
        self._alive_watchers.append(_AliveWatcher(self.keys.alive(pattern), handler, critical))

    def failpoint(self, name: str) -> None:
        """Raise ``RuntimeError`` once SIGUSR2 armed fault injection; otherwise do nothing.

        Hardware and control threads call it once per loop iteration, so tests can make them
        die on a real process (``HUGGIEBOT_FAULT_INJECTION=1``).
        """
        if self._inject_failpoints:
            raise RuntimeError(f"injected fault at {name}")

    def skew_of(self, msg: Message) -> float | None:
        """How far ``msg.t`` is from this host's clock (s, positive: ahead) when that is more
        than ``max_skew_s``; None when it is within the window or the check is off."""
        limit = self.settings.runtime.max_skew_s
        if not limit:
            return None
        skew = msg.t - time.time()
        return skew if abs(skew) > limit else None

    # lifecycle -----------------------------------------------------------------------------
    def stop(self) -> None:
        self._stop.set()
        self._inbox.wake()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    @property
    def failure(self) -> str | None:
        """Why the service failed, or None."""
        return self._failure

    def run(self, install_signals: bool = True) -> int:
        """Open the bus, serve until stopped, clean up; returns the exit code.

        0 after SIGINT/SIGTERM or ``stop()``; EXIT_FAILED after a failure (see the module).
        """
        if install_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, lambda *_: self._stop.set())
            if os.environ.get(FAULT_INJECTION_ENV) == "1":
                self._install_fault_injection()
        self.session = open_session(self.settings.bus, self._stop, self.identity)
        try:
            self._declare(self.session)
            self.state = "running"
            for fn in self._on_start:
                fn()
            for thread in self._threads:
                thread.start()
            self._loop()
        except Exception as exc:
            log.critical("the service's worker failed", exc_info=True)
            self._fail(f"worker failed: {type(exc).__name__}: {exc}")
        finally:
            self._close()
        if self._failure is not None:
            log.error("exiting with code %d: %s", EXIT_FAILED, self._failure)
            return EXIT_FAILED
        return 0

    def _install_fault_injection(self) -> None:
        def handlers_raise(*_: object) -> None:
            self._inject_handlers = True
            self._injection_note = "fault injection: SIGUSR1, every handler and timer now raises"

        def failpoints_raise(*_: object) -> None:
            self._inject_failpoints = True
            self._injection_note = "fault injection: SIGUSR2, every failpoint now raises"

        signal.signal(signal.SIGUSR1, handlers_raise)
        signal.signal(signal.SIGUSR2, failpoints_raise)
        log.warning(
            "fault injection enabled (%s=1): SIGUSR1 makes every handler and timer raise, "
            "SIGUSR2 makes every failpoint raise",
            FAULT_INJECTION_ENV,
        )

    def _declare(self, session: zenoh.Session) -> None:
        for pub in self._pubs:
            qos = _CRITICAL_QOS if pub.critical else {}
            encoding = wire_encoding(pub.msg_type)
            pub._pub = session.declare_publisher(pub.key, encoding=encoding, **qos)
            self._declared.append(pub._pub)
        for index, sub in enumerate(self._subs):
            self._declared.append(session.declare_subscriber(sub.key, self._zenoh_callback(index)))
        for index, watcher in enumerate(self._alive_watchers):
            self._declared.append(
                session.liveliness().declare_subscriber(
                    watcher.pattern, self._alive_callback(index, watcher.critical), history=True
                )
            )
        now = time.monotonic()
        for timer in self._timers:
            timer.due = now + timer.period_s
        if self.announce:
            self._declared.append(session.liveliness().declare_token(self.keys.alive(self.name)))
            period = self.settings.runtime.status_period_s
            self._timers.append(_Timer(period, self._publish_status, injectable=False, due=now))

    def _zenoh_callback(self, index: int) -> Callable[[zenoh.Sample], None]:
        sub = self._subs[index]
        max_bytes, critical = sub.max_bytes, sub.critical

        def callback(sample: zenoh.Sample) -> None:
            size = len(sample.payload)  # before any copy: an oversize payload is never copied
            if size > max_bytes:
                why = f"payload of {size} bytes is oversize"
                self._enqueue(("invalid", str(sample.key_expr), why), critical)
                return
            self._enqueue(("msg", index, str(sample.key_expr), sample.payload.to_bytes()), critical)

        return callback

    def _alive_callback(self, index: int, critical: bool) -> Callable[[zenoh.Sample], None]:
        def callback(sample: zenoh.Sample) -> None:
            alive = sample.kind == zenoh.SampleKind.PUT
            self._enqueue(("alive", index, str(sample.key_expr), alive), critical)

        return callback

    def _enqueue(self, item: tuple[Any, ...], critical: bool = False) -> None:
        """On Zenoh's threads: queue an item for the worker, never blocking."""
        if self._inbox.put(item, priority=critical):
            return
        self.counters.dropped_overflow += 1
        if critical:
            self._report_failure("priority inbox overflow")
        elif self.counters.dropped_overflow in (1, 10, 100, 1000, 10000):
            log.warning(
                "inbox full: %d messages dropped so far (worker too slow)",
                self.counters.dropped_overflow,
            )

    def _log_injection(self) -> None:
        """Log a fault-injection signal on the worker (a signal handler must not log)."""
        note, self._injection_note = self._injection_note, None
        if note is not None:
            log.warning("%s", note)

    def _report_failure(self, reason: str) -> None:
        """From any thread: the service has failed; the worker runs the safe actions."""
        with self._pending_lock:
            if self._pending_failure is None:
                self._pending_failure = reason
        self._inbox.wake()

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._log_injection()
            if self._pending_failure is not None:
                self._fail(self._pending_failure)
                return
            now = time.monotonic()
            next_due = now + _POLL_S
            for timer in self._timers:
                if timer.due <= now:
                    timer.due = max(timer.due + timer.period_s, now)
                    self._guard(timer.fn, timer, timer.injectable)
                next_due = min(next_due, timer.due)
            item = self._inbox.get(timeout=max(0.0, next_due - time.monotonic()))
            if item is not None:
                self._handle(item)

    def _handle(self, item: tuple[Any, ...]) -> None:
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
            except Exception as exc:  # decoding raises only DecodeError; if not, still invalid
                self._invalid(key, f"decoding failed: {type(exc).__name__}: {exc}")
                return
            if self.announce:
                skew = self.skew_of(msg)
                if skew is not None:
                    self._invalid(key, f"t={msg.t:.3f} is {skew:+.1f} s from this host's clock")
                    return
            self._guard(lambda: sub.handler(msg, key), sub)
        elif kind == "alive":
            _, index, key, alive = item
            watcher = self._alive_watchers[index]
            self._guard(lambda: watcher.handler(service_of_alive(key), alive), watcher)
        elif kind == "invalid":
            self.counters.received += 1
            self._invalid(item[1], item[2])

    def _invalid(self, key: str, why: str) -> None:
        self.counters.dropped_invalid += 1
        count = self._invalid_by_key.get(key, 0) + 1
        self._invalid_by_key[key] = count
        if count in _LOG_AT or count % 10000 == 0:
            log.warning(
                "dropped invalid message on %s (%d so far): %s",
                key,
                count,
                why,
                extra={"fields": {"key": key, "count": count}},
            )

    def _guard(
        self,
        fn: Callable[[], None],
        owner: _Subscription | _Timer | _AliveWatcher,
        injectable: bool = True,
    ) -> None:
        """Call a handler or timer: if it raises, count it, and log it (non-critical: the
        service goes on) or fail the service (critical). Nothing runs after a failure."""
        if self._failure is not None:
            return
        try:
            if injectable and self._inject_handlers:
                self._log_injection()
                raise RuntimeError("injected fault")
            fn()
        except Exception as exc:
            self.counters.handler_errors += 1
            what = owner.what
            if owner.critical:
                log.critical("critical %s failed", what, exc_info=True)
                self._fail(f"critical {what} failed: {type(exc).__name__}: {exc}")
                return
            count = self._errors_by_handler.get(what, 0) + 1
            self._errors_by_handler[what] = count
            if count in _LOG_AT or count % 10000 == 0:
                log.error(
                    "%s failed (%d so far); the service goes on",
                    what,
                    count,
                    exc_info=True,
                    extra={"fields": {"handler_errors": self.counters.handler_errors}},
                )

    def _fail(self, reason: str) -> None:
        """On the worker: run every safe action, publish a last status, stop; once only."""
        if self._failure is not None:
            return
        self._failure = reason
        self.state = "failed"
        log.critical(
            "service failed: %s; running %d safe action(s), then exiting with code %d",
            reason,
            len(self._on_failure),
            EXIT_FAILED,
        )
        for action in self._on_failure:
            try:
                action(reason)
            except Exception:
                log.critical("safe action %s failed", _name_of(action), exc_info=True)
        if self.announce and self._status_pub._pub is not None:
            try:
                self._publish_status()
            except Exception as exc:  # the bus may be what failed
                log.error("last status not published: %s", exc)
        self._stop.set()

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
                handler_errors=c.handler_errors,
                detail=self.status_detail(),
            )
        )

    def _close(self) -> None:
        if self._failure is None:
            self.state = "stopping"
        self._stop.set()
        for thread in self._threads:
            if thread.is_alive():
                thread.join(timeout=1.0)
        if self._pending_failure is not None:  # a thread that failed while stopping
            self._fail(self._pending_failure)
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
            "handler_errors": c.handler_errors,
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
