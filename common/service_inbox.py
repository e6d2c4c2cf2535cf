"""The bounded inbox between Zenoh's threads and a service's one worker.

Zenoh's callbacks only copy a payload into it; the worker takes items out in arrival order,
the priority queue (critical subscriptions and alive watchers) always first, so a command
never waits behind sensor traffic. What does not fit is refused (drop-newest), never waited
for: ``put`` runs on Zenoh's threads. The caller counts what was refused.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Any, Final

PRIORITY_INBOX: Final = 1024  # critical samples waiting; more means the worker is stuck

Item = tuple[Any, ...]
"""("msg", subscription index, key, payload) | ("alive", watcher index, key, alive) |
("invalid", key, why)"""


class Inbox:
    """Two bounded FIFOs under one lock; ``get`` always takes from the priority one first.

    The lock is reentrant so that a signal handler on the worker may ``wake`` it.
    """

    def __init__(self, size: int, priority_size: int = PRIORITY_INBOX) -> None:
        self._ready = threading.Condition(threading.RLock())
        self._normal: deque[Item] = deque()
        self._priority: deque[Item] = deque()
        self._size = size
        self._priority_size = priority_size

    def put(self, item: Item, priority: bool) -> bool:
        """Queue ``item``; False when its queue is full (the item is not queued)."""
        queue, limit = (
            (self._priority, self._priority_size) if priority else (self._normal, self._size)
        )
        with self._ready:
            if len(queue) >= limit:
                return False
            queue.append(item)
            self._ready.notify()
        return True

    def get(self, timeout: float) -> Item | None:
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
        """Let a waiting ``get`` return at once (to look at the stop flag or a failure)."""
        with self._ready:
            self._ready.notify()
