"""On the worker: one inbox item → decoded, validated, handed to its handler, guarded.

Anything that fails to decode or validate is dropped as invalid (counted in
``dropped_invalid``, logged rate-limited, never raised), and so is a message stamped too far
from this host's clock. A handler, alive watcher or timer that raises is counted in
``handler_errors``; a non-critical one is logged (rate-limited) and the service goes on, a
critical one fails the service.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from common.codec import DecodeError
from common.fault_injection import FaultInjection
from common.keys import service_of_alive
from common.messages import Message, decode_any
from common.service_declarations import AliveWatcher, Declared, Subscription
from common.service_inbox import Item
from common.service_status import Counters, worth_logging

log = logging.getLogger("huggiebot.runtime")


class Dispatch:
    def __init__(
        self,
        subs: list[Subscription],
        watchers: list[AliveWatcher],
        counters: Counters,
        *,
        skew_of: Callable[[Message], float | None] | None,
        fail: Callable[[str], None],
        failed: Callable[[], bool],
        faults: FaultInjection,
    ) -> None:
        """``skew_of``: how far a message is off the clock (None: no clock window, for
        tools); ``fail``: fail the service with a reason; ``failed``: whether it has."""
        self._subs = subs
        self._watchers = watchers
        self._counters = counters
        self._skew_of = skew_of
        self._fail = fail
        self._failed = failed
        self._faults = faults
        self._invalid_by_key: dict[str, int] = {}
        self._errors_by_handler: dict[str, int] = {}

    def handle(self, item: Item) -> None:
        kind = item[0]
        if kind == "msg":
            _, index, key, payload = item
            sub = self._subs[index]
            self._counters.received += 1
            try:
                msg = sub.msg_type.decode(payload) if sub.msg_type else decode_any(payload)
            except DecodeError as exc:
                self.invalid(key, str(exc))
                return
            except Exception as exc:  # decoding raises only DecodeError; if not, still invalid
                self.invalid(key, f"decoding failed: {type(exc).__name__}: {exc}")
                return
            skew = self._skew_of(msg) if self._skew_of else None
            if skew is not None:
                self.invalid(key, f"t={msg.t:.3f} is {skew:+.1f} s from this host's clock")
                return
            self.guard(lambda: sub.handler(msg, key), sub)
        elif kind == "alive":
            _, index, key, alive = item
            watcher = self._watchers[index]
            self.guard(lambda: watcher.handler(service_of_alive(key), alive), watcher)
        elif kind == "invalid":
            self._counters.received += 1
            self.invalid(item[1], item[2])

    def invalid(self, key: str, why: str) -> None:
        self._counters.dropped_invalid += 1
        count = self._invalid_by_key.get(key, 0) + 1
        self._invalid_by_key[key] = count
        if worth_logging(count):
            log.warning(
                "dropped invalid message on %s (%d so far): %s",
                key,
                count,
                why,
                extra={"fields": {"key": key, "count": count}},
            )

    def guard(self, fn: Callable[[], None], owner: Declared, injectable: bool = True) -> None:
        """Call a handler or timer: if it raises, count it, and log it (non-critical: the
        service goes on) or fail the service (critical). Nothing runs after a failure."""
        if self._failed():
            return
        try:
            if injectable:
                self._faults.handler_fault()
            fn()
        except Exception as exc:
            self._counters.handler_errors += 1
            what = owner.what
            if owner.critical:
                log.critical("critical %s failed", what, exc_info=True)
                self._fail(f"critical {what} failed: {type(exc).__name__}: {exc}")
                return
            count = self._errors_by_handler.get(what, 0) + 1
            self._errors_by_handler[what] = count
            if worth_logging(count):
                log.error(
                    "%s failed (%d so far); the service goes on",
                    what,
                    count,
                    exc_info=True,
                    extra={"fields": {"handler_errors": self._counters.handler_errors}},
                )
