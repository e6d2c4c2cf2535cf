"""The chest board's serial port: opened, read line by line, reopened when it goes away.

The port is a device path (``/dev/ttyACM0``, a pty) or any pyserial URL: ``socket://HOST:PORT``
(a raw TCP stream: the simulated board, a ser2net ``raw`` port) or ``rfc2217://HOST:PORT`` (a
board behind ser2net with telnet/RFC 2217 on another machine).
"""

from __future__ import annotations

import array
import fcntl
import logging
import termios
import threading
import time
from collections.abc import Callable
from urllib.parse import urlsplit

import serial
from serial import rfc2217
from serial.urlhandler import protocol_socket

log = logging.getLogger("huggiebot.sensor.serial")

BAUD = 115200
READ_TIMEOUT_S = 0.1
BACKOFF_START_S = 0.25
BACKOFF_MAX_S = 2.0  # a re-plugged board is read again within this (the 2 s promise)
NETWORK_SCHEMES = ("socket", "rfc2217")
# A network port that says nothing for this long is reconnected: a peer that went away
# without closing (its host rebooted) leaves a connection that never errors.
NETWORK_SILENCE_S = 3.0


def is_network(port: str) -> bool:
    return urlsplit(port).scheme in NETWORK_SCHEMES


def port_problem(port: str) -> str | None:
    """Why ``port`` cannot name a chest board (a malformed URL), or None. An absent device or a
    refused connection is no problem here: those are retried."""
    if "://" not in port:
        return None
    try:
        conn = serial.serial_for_url(port, do_not_open=True)
    except ValueError as exc:  # a scheme pyserial does not know
        return str(exc)
    except serial.SerialException:  # hwgrep:// with nothing matching yet: retried
        return None
    parts = urlsplit(port)
    if parts.scheme not in NETWORK_SCHEMES:
        return None
    try:
        number = parts.port
    except ValueError as exc:
        return f"bad TCP port ({exc})"
    if not parts.hostname or not number:
        return f"expected {parts.scheme}://HOST:PORT, e.g. {parts.scheme}://127.0.0.1:7710"
    if isinstance(conn, (protocol_socket.Serial, rfc2217.Serial)):
        try:
            conn.from_url(port)  # pyserial's own check of the URL's options
        except serial.SerialException as exc:
            return str(exc)
        except (KeyError, ValueError):  # pyserial 3.5's socket:// fails to format its message
            return f"an option pyserial does not take ({parts.query})"
    return None


def waiting(conn: serial.Serial) -> int:
    """Bytes ready to read. pyserial's socket:// says 0 or 1 (a select), which would read a
    line byte by byte; the socket itself knows how many (FIONREAD)."""
    n = int(conn.in_waiting)
    if n and isinstance(conn, protocol_socket.Serial):
        buf = array.array("i", [0])
        fcntl.ioctl(conn.fileno(), termios.FIONREAD, buf)
        n = max(n, buf[0])
    return n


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
        self.network = is_network(port)
        self._on_line = on_line
        self._on_state = on_state
        self._on_partial = on_partial
        self._clock = clock
        self._attempts = 0

    def run(self, stop: threading.Event) -> None:
        backoff = BACKOFF_START_S
        while not stop.is_set():
            conn = self._open(backoff)
            heard = False
            if conn is not None:
                self._on_state(True, f"opened {self.port} at {self.baud} baud")
                why, heard = self._read(conn, stop)
                conn.close()
                self._on_state(False, why)
            if heard:  # a board that spoke and went away: reopen at once
                backoff = BACKOFF_START_S
                continue
            stop.wait(backoff)
            backoff = min(backoff * 2, BACKOFF_MAX_S)

    def _open(self, backoff: float) -> serial.Serial | None:
        try:
            conn = serial.serial_for_url(self.port, baudrate=self.baud, timeout=READ_TIMEOUT_S)
        except (serial.SerialException, OSError) as exc:
            self._attempts += 1
            if self._attempts in (1, 10) or self._attempts % 100 == 0:
                log.warning(
                    "chest board not available on %s (%s); retrying every %.2f s",
                    self.port,
                    exc,
                    backoff,
                )
            return None
        self._attempts = 0
        return conn

    def _read(self, conn: serial.Serial, stop: threading.Event) -> tuple[str, bool]:
        """Lines until the port fails or ``stop``: why it ended, and whether anything came.

        A device's buffer may hold bytes from before it was opened, dropped here; a network
        connection holds none (pyserial's own open drops what came while it connected), and
        its first bytes may be the board's header."""
        pending = b""
        heard = False
        last = time.monotonic()
        if not self.network:
            conn.reset_input_buffer()
        while not stop.is_set():
            try:
                chunk = conn.read(max(1, waiting(conn)))
            except (serial.SerialException, OSError) as exc:
                if pending:
                    self._on_partial()
                return f"lost {self.port}: {exc}", heard
            if not chunk:
                if self.network and time.monotonic() - last > NETWORK_SILENCE_S:
                    if pending:
                        self._on_partial()
                    return f"nothing from {self.port} for {NETWORK_SILENCE_S:g} s", heard
                continue
            heard, last = True, time.monotonic()
            arrival = self._clock()
            pending += chunk
            *lines, pending = pending.split(b"\n")
            for line in lines:
                self._on_line(line, arrival)
            if len(pending) > 4096:  # no newline for this long: noise, drop it
                self._on_line(pending, arrival)
                pending = b""
        return "stopping", heard
