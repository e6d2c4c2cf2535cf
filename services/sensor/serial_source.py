"""The chest board's serial port: opened, read line by line, reopened when it goes away."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import serial

log = logging.getLogger("huggiebot.sensor.serial")

BAUD = 115200
READ_TIMEOUT_S = 0.1
BACKOFF_START_S = 0.25
BACKOFF_MAX_S = 2.0  # a re-plugged board is read again within this (the 2 s promise)


class SerialLines:
    """Reads lines from ``port`` until ``stop`` is set, surviving absence and unplugging.

    ``on_line(raw, arrival)`` gets each complete line; ``on_state(connected, why)`` each change;
    ``on_partial()`` a line cut short by a disconnect. ``clock`` stamps arrivals.
    """

    def __init__(
        self,
        port: str,
        on_line: Callable[[bytes, float], None],
        on_state: Callable[[bool, str], None],
        on_partial: Callable[[], None],
        clock: Callable[[], float],
        *,
        baud: int = BAUD,
    ) -> None:
        self.port = port
        self.baud = baud
        self._on_line = on_line
        self._on_state = on_state
        self._on_partial = on_partial
        self._clock = clock

    def run(self, stop: threading.Event) -> None:
        backoff = BACKOFF_START_S
        attempts = 0
        while not stop.is_set():
            try:
                conn = serial.Serial(self.port, self.baud, timeout=READ_TIMEOUT_S)
            except (serial.SerialException, OSError) as exc:
                attempts += 1
                if attempts in (1, 10) or attempts % 100 == 0:
                    log.warning(
                        "chest board not available on %s (%s); retrying every %.2f s",
                        self.port,
                        exc,
                        backoff,
                    )
                stop.wait(backoff)
                backoff = min(backoff * 2, BACKOFF_MAX_S)
                continue
            attempts = 0
            backoff = BACKOFF_START_S
            self._on_state(True, f"opened {self.port} at {self.baud} baud")
            why = self._read(conn, stop)
            conn.close()
            self._on_state(False, why)

    def _read(self, conn: serial.Serial, stop: threading.Event) -> str:
        pending = b""
        conn.reset_input_buffer()
        while not stop.is_set():
            try:
                chunk = conn.read(max(1, conn.in_waiting))
            except (serial.SerialException, OSError) as exc:
                if pending:
                    self._on_partial()
                return f"lost {self.port}: {exc}"
            if not chunk:
                continue
            arrival = self._clock()
            pending += chunk
            *lines, pending = pending.split(b"\n")
            for line in lines:
                self._on_line(line, arrival)
            if len(pending) > 4096:  # no newline for this long: noise, drop it
                self._on_line(pending, arrival)
                pending = b""
        return "stopping"
