"""The Service: one process's lifecycle on the bus (see ``common.runtime`` for the rules).

It holds what the service declared, opens the bus, declares it there, runs the worker loop
(timers, then the inbox, priority first) on the calling thread, and closes everything again.
Zenoh's callbacks only copy payloads into the inbox; a failure reported from any thread is
carried out on the worker: the safe actions, a last status, exit code EXIT_FAILED.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from collections.abc import Callable
from typing import Any, Final

import zenoh

from common import access
from common.bus import open_session
from common.fault_injection import FaultInjection
from common.keys import Keys, check_service_name
from common.messages import Message, ServiceStatus, wire_encoding
from common.service_declarations import (
    AliveWatcher,
    M,
    Publisher,
    Subscription,
    Timer,
    name_of,
)
from common.service_dispatch import Dispatch
from common.service_inbox import PRIORITY_INBOX, Inbox, Item
from common.service_settings import ServiceSettings
from common.service_status import Counters, status_message, worth_logging

log = logging.getLogger("huggiebot.runtime")

EXIT_FAILED: Final = 70  # sysexits' EX_SOFTWARE: the service failed and should be restarted
_POLL_S = 0.05  # the longest the worker sleeps before it looks at the stop flag again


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
        self._subs: list[Subscription] = []
        self._pubs: list[Publisher[Any]] = []
        self._timers: list[Timer] = []
        self._alive_watchers: list[AliveWatcher] = []
        self._on_start: list[Callable[[], None]] = []
        self._on_failure: list[Callable[[str], None]] = []
        self._threads: list[threading.Thread] = []
        self._declared: list[Any] = []
        self._inbox = Inbox(self.settings.runtime.inbox, PRIORITY_INBOX)
        self._stop = threading.Event()
        self._started = time.monotonic()
        self._failure: str | None = None  # set on the worker once the service has failed
        self._pending_failure: str | None = None  # reported by another thread, for the worker
        self._pending_lock = threading.Lock()
        self._faults = FaultInjection()
        self._dispatch = Dispatch(
            self._subs,
            self._alive_watchers,
            self.counters,
            skew_of=self.skew_of if announce else None,
            fail=self._fail,
            failed=lambda: self._failure is not None,
            faults=self._faults,
        )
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
        self._subs.append(Subscription(key, msg_type, handler, msg_type.MAX_BYTES, critical))

    def subscribe_any(
        self, key: str, handler: Callable[[Message, str], None], max_bytes: int = 1 << 22
    ) -> None:
        """Decode any known message kind from ``key`` (tools such as ``bus echo``)."""
        self._subs.append(Subscription(key, None, handler, max_bytes))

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
        pub = Publisher(self.counters, key, msg_type, critical=critical)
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
        self._timers.append(Timer(period_s, fn, critical))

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
        self._alive_watchers.append(AliveWatcher(self.keys.alive(pattern), handler, critical))

    def failpoint(self, name: str) -> None:
        """Raise ``RuntimeError`` once SIGUSR2 armed fault injection; otherwise do nothing.

        Hardware and control threads call it once per loop iteration, so tests can make them
        die on a real process (``HUGGIEBOT_FAULT_INJECTION=1``).
        """
        self._faults.failpoint(name)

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
            if FaultInjection.wanted():
                self._faults.install()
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

    def _declare(self, session: zenoh.Session) -> None:
        for pub in self._pubs:
            self._declared.append(pub.declare(session))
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
            self._timers.append(Timer(period, self._publish_status, injectable=False, due=now))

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

    def _enqueue(self, item: Item, critical: bool = False) -> None:
        """On Zenoh's threads: queue an item for the worker, never blocking."""
        if not self._inbox.put(item, priority=critical):
            self._overflowed(critical)

    def _overflowed(self, critical: bool) -> None:
        """An item the inbox refused: counted; a critical one fails the service."""
        self.counters.dropped_overflow += 1
        if critical:
            self._report_failure("priority inbox overflow")
        elif worth_logging(self.counters.dropped_overflow):
            log.warning(
                "inbox full: %d messages dropped so far (worker too slow)",
                self.counters.dropped_overflow,
            )

    def _report_failure(self, reason: str) -> None:
        """From any thread: the service has failed; the worker runs the safe actions."""
        with self._pending_lock:
            if self._pending_failure is None:
                self._pending_failure = reason
        self._inbox.wake()

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._faults.log_note()
            if self._pending_failure is not None:
                self._fail(self._pending_failure)
                return
            now = time.monotonic()
            next_due = now + _POLL_S
            for timer in self._timers:
                if timer.due <= now:
                    timer.due = max(timer.due + timer.period_s, now)
                    self._dispatch.guard(timer.fn, timer, timer.injectable)
                next_due = min(next_due, timer.due)
            item = self._inbox.get(timeout=max(0.0, next_due - time.monotonic()))
            if item is not None:
                self._dispatch.handle(item)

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
                log.critical("safe action %s failed", name_of(action), exc_info=True)
        if self.announce and self._status_pub.declared:
            try:
                self._publish_status()
            except Exception as exc:  # the bus may be what failed
                log.error("last status not published: %s", exc)
        self._stop.set()

    def _publish_status(self) -> None:
        uptime = time.monotonic() - self._started
        seq = self._status_pub.next_seq()
        self._status_pub.put(
            status_message(seq, self.name, self.state, uptime, self.counters, self.status_detail())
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
        log.info("stopped", extra={"fields": self.counters.fields()})
