"""The launcher's children: started in order, restarted when they die, stopped in reverse.

``huggiebot sim`` plays the part compose plays in a deployment: a service that exits (a worker
died, a fault) is started again after a back-off that doubles from 1 s up to 5 s, so the rest
of the robot sees it come back, as on the robot, and that falls back to 1 s once the child has
run for ``HEALTHY_S`` (a crash an hour after the last one is a first crash again, as compose's
restart policy resets its delay); a child marked ``restart=False`` (the
recorder: one run, one file) stays down and is reported once. Stopping goes in reverse start
order, each child SIGTERM first with its own bound, then SIGKILL (``common.processes``), so
the services that hold the arms end cleanly and the recorder, started first, hears them to
the end. Each exit is logged with its code and log file, and told to ``on_exit`` (the
launcher's narration) with whether the child will be restarted.
"""

from __future__ import annotations

import logging
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from common import processes

log = logging.getLogger("huggiebot.sim")

MAX_BACKOFF_S = 5.0
HEALTHY_S = 60.0
"""A child that ran this long before it died is restarted after the shortest back-off."""


@dataclass
class Child:
    """One process of the simulated robot, its output appended to ``log_path``."""

    name: str
    args: list[str]
    env: dict[str, str]
    log_path: Path
    popen: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    """How often it was restarted, in all."""
    backoff: int = 0
    """Restarts since it last ran for ``HEALTHY_S``: the back-off doubles with each."""
    started_at: float = 0.0
    """When it was last started (time.monotonic(), the clock ``Supervisor.watch`` is given)."""
    next_start: float = 0.0
    restart: bool = True  # False: a child that exits stays down (the recorder: one file)
    stop_timeout_s: float = 4.0  # after SIGTERM, before SIGKILL

    def start(self) -> None:
        self.popen = processes.start(self.args, self.env, self.log_path, append=True)
        self.started_at = time.monotonic()
        log.info("started %s (pid %d)", self.name, self.popen.pid)

    def stop(self) -> None:
        if self.popen is not None:
            processes.stop(self.popen, self.stop_timeout_s)


def backoff_s(nth: int) -> float:
    """The wait before the ``nth`` restart in a row: 1, 2, 4, then 5 s."""
    return min(MAX_BACKOFF_S, 0.5 * 2.0**nth)


class Supervisor:
    """The children in start order; ``watch`` is the restart policy, called every tick."""

    def __init__(
        self, children: list[Child], on_exit: Callable[[Child, int, bool], None] | None = None
    ) -> None:
        """``on_exit(child, code, restarting)`` hears of every exit once."""
        self.children = children
        self.on_exit = on_exit

    def start(self, name: str) -> None:
        """Start one child ahead of the others (the router, the recorder)."""
        for child in self.children:
            if child.name == name and child.popen is None:
                child.start()

    def start_rest(self) -> None:
        """Start every child not started yet, in order."""
        for child in self.children:
            if child.popen is None:
                child.start()

    def watch(self, now: float) -> None:
        """Schedule a restart for each child that exited; start those whose time has come."""
        for child in self.children:
            code = child.popen.poll() if child.popen else None
            if code is not None and not child.restart:
                if child.restarts == 0:  # said once; it stays down
                    child.restarts = 1
                    log.error("%s exited with code %s (log: %s)", child.name, code, child.log_path)
                    if self.on_exit is not None:
                        self.on_exit(child, code, False)
                continue
            if code is not None and child.next_start == 0.0:
                child.restarts += 1
                child.backoff = 1 if now - child.started_at >= HEALTHY_S else child.backoff + 1
                child.next_start = now + backoff_s(child.backoff)
                log.warning(
                    "%s exited with code %s; restarting (log: %s)", child.name, code, child.log_path
                )
                if self.on_exit is not None:
                    self.on_exit(child, code, True)
            if child.next_start and now >= child.next_start:
                child.next_start = 0.0
                child.start()

    def stop_all(self) -> None:
        """Every child, the last started first."""
        for child in reversed(self.children):
            child.stop()

    @property
    def names(self) -> list[str]:
        return [child.name for child in self.children]
