"""Fault injection for tests on real processes (``HUGGIEBOT_FAULT_INJECTION=1``).

With the variable set, a service's ``run()`` installs two signal handlers: after SIGUSR1 every
handler, alive watcher and timer of the service raises ``RuntimeError("injected fault")`` (the
runtime's status timer excepted); after SIGUSR2 ``failpoint(name)``, which hardware and control
threads call once per loop iteration, raises. Without it neither signal is touched and
``failpoint`` does nothing.
"""

from __future__ import annotations

import logging
import os
import signal
from typing import Final

FAULT_INJECTION_ENV: Final = "HUGGIEBOT_FAULT_INJECTION"
log = logging.getLogger("huggiebot.runtime")


class FaultInjection:
    """The two switches the signals turn on, and the note the worker logs about it."""

    def __init__(self) -> None:
        self.handlers = False  # SIGUSR1: every handler and timer raises
        self.failpoints = False  # SIGUSR2: every failpoint raises
        self._note: str | None = None  # logged by the worker, not by the signal handler

    @staticmethod
    def wanted() -> bool:
        return os.environ.get(FAULT_INJECTION_ENV) == "1"

    def install(self) -> None:
        """On the main thread: let SIGUSR1 and SIGUSR2 turn the switches on."""

        def handlers_raise(*_: object) -> None:
            self.handlers = True
            self._note = "fault injection: SIGUSR1, every handler and timer now raises"

        def failpoints_raise(*_: object) -> None:
            self.failpoints = True
            self._note = "fault injection: SIGUSR2, every failpoint now raises"

        signal.signal(signal.SIGUSR1, handlers_raise)
        signal.signal(signal.SIGUSR2, failpoints_raise)
        log.warning(
            "fault injection enabled (%s=1): SIGUSR1 makes every handler and timer raise, "
            "SIGUSR2 makes every failpoint raise",
            FAULT_INJECTION_ENV,
        )

    def log_note(self) -> None:
        """On the worker: log a signal that came (a signal handler must not log)."""
        note, self._note = self._note, None
        if note is not None:
            log.warning("%s", note)

    def failpoint(self, name: str) -> None:
        if self.failpoints:
            raise RuntimeError(f"injected fault at {name}")

    def handler_fault(self) -> None:
        """Called before each injectable handler or timer."""
        if self.handlers:
            self.log_note()
            raise RuntimeError("injected fault")
