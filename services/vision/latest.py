"""A one-frame mailbox between the camera and the processing thread.

A camera does not wait: if processing falls behind, the newest frame replaces the waiting one
and the replaced one is counted as skipped, so the robot always looks at the present. A
recording played faster than real time can wait, and does (``lossless``): nothing is skipped.
"""

from __future__ import annotations

import threading
import time
from typing import Generic, TypeVar

T = TypeVar("T")


class LatestFrame(Generic[T]):
    def __init__(self, lossless: bool = False) -> None:
        self.lossless = lossless
        self.skipped = 0
        self._cond = threading.Condition()
        self._item: tuple[T, float] | None = None
        self._busy = False

    def put(self, item: T, stop: threading.Event | None = None) -> None:
        """Leave ``item`` for the consumer (arrival noted on the monotonic clock)."""
        with self._cond:
            if self.lossless:
                while self._item is not None and not (stop is not None and stop.is_set()):
                    self._cond.wait(0.05)
            if self._item is not None:
                self.skipped += 1
            self._item = (item, time.monotonic())
            self._cond.notify_all()

    def take(self, timeout: float) -> tuple[T, float] | None:
        """The newest item and its arrival time, or None after ``timeout`` seconds."""
        with self._cond:
            if self._item is None:
                self._cond.wait(timeout)
            item, self._item = self._item, None
            self._busy = item is not None
            self._cond.notify_all()
            return item

    def done(self) -> None:
        """The consumer finished the item it took."""
        with self._cond:
            self._busy = False
            self._cond.notify_all()

    def drain(self, timeout: float) -> bool:
        """Wait until nothing waits and nothing is being processed; False on timeout."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._item is not None or self._busy:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True
