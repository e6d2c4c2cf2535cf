"""A fake HuggieChest board speaking the exact serial protocol, on a pty or on TCP.

On a pseudo-terminal, the real sensor service opens ``link`` (a symlink to the pty, like
/dev/ttyACM0 to the USB device) and cannot tell the difference. Given ``listen`` instead, the
board serves the same byte stream on a TCP socket (``socket://HOST:PORT`` for the sensor, as a
ser2net raw port would): one reader at a time, each new reader greeted with the header from a
fresh boot, as a USB board says it when its port is opened. Samples come from any source of
(pressure_pa, mic) pairs at the board's rate, in real time. Fault switches reproduce what the
real board and its cable do: garbage bytes, dropped lines, a changed rate, bad checksums, cut
lines, a reset mid-stream, and unplug / re-plug (on TCP: the server closes and listens again).
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import socket
import threading
import time
import tty
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from services.sensor.protocol import format_line, header_line

log = logging.getLogger("huggiebot.sim.chestboard")

BOARD_RATE_HZ = 45.0
Address = tuple[str, int]


@dataclass
class Sent:
    """What the board wrote, as the sensor should read it back (pressure to 2 decimals)."""

    ms: int
    pressure_pa: float
    mic: int
    wall: float  # time.time() just after the line went into the pty


@dataclass
class BoardFaults:
    drop_fraction: float = 0.0
    garbage_lines: int = 0
    bad_checksum_lines: int = 0
    truncated_lines: int = 0
    out_of_range_lines: int = 0


class Wire(Protocol):
    """Where the board's bytes go. Called with the board's lock held."""

    port: str  # what the sensor's --port says to read it

    @property
    def plugged(self) -> bool: ...

    def open(self) -> None: ...

    def close(self) -> None: ...

    def fresh(self) -> bool:
        """True once for each reader that has just arrived: it should hear a boot first."""
        ...

    def write(self, data: bytes) -> bool:
        """Whether ``data`` went out whole; False when nobody takes it (lost, like on USB)."""
        ...


class PtyWire:
    """A pseudo-terminal with ``link`` pointing at its slave end, like /dev/ttyACM0."""

    def __init__(self, link: Path) -> None:
        self.link = link
        self.port = str(link)
        self._master: int | None = None
        self._slave: int | None = None
        self._fresh = False

    @property
    def plugged(self) -> bool:
        return self._master is not None

    def open(self) -> None:
        if self._master is not None:
            return
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        tmp = self.link.with_name(self.link.name + ".new")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        tmp.symlink_to(os.ttyname(slave))
        tmp.replace(self.link)
        self._fresh = True

    def close(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self.link.unlink()
        for fd in (self._slave, self._master):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None

    def fresh(self) -> bool:
        fresh, self._fresh = self._fresh, False
        return fresh

    def write(self, data: bytes) -> bool:
        if self._master is None:
            return False
        try:
            os.write(self._master, data)
            return True
        except BlockingIOError:
            return False
        except OSError as exc:
            if exc.errno in (errno.EIO, errno.EAGAIN):
                return False
            raise


class TcpWire:
    """A listening TCP socket serving one reader at a time; others are turned away (as
    ser2net does). Port 0 picks a free port, kept across unplug / re-plug."""

    def __init__(self, address: Address) -> None:
        self.host, self.number = address
        self.port = f"socket://{self.host}:{self.number}"
        self.refused = 0  # readers turned away while another was reading
        self._server: socket.socket | None = None
        self._reader: socket.socket | None = None

    @property
    def plugged(self) -> bool:
        return self._server is not None

    def open(self) -> None:
        if self._server is not None:
            return
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            server.bind((self.host, self.number))
        except OSError:
            server.close()
            raise
        server.listen(4)
        server.setblocking(False)
        self.number = int(server.getsockname()[1])
        self.port = f"socket://{self.host}:{self.number}"
        self._server = server

    def close(self) -> None:
        self._drop("the board was unplugged")
        if self._server is not None:
            self._server.close()
            self._server = None

    def fresh(self) -> bool:
        if self._reader is not None and _hung_up(self._reader):
            self._drop("the reader hung up")
        arrived = False
        while self._server is not None:
            try:
                conn, peer = self._server.accept()
            except OSError:  # none waiting (BlockingIOError), or one gone before it was taken
                break
            if self._reader is None:
                conn.setblocking(False)
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # a line at once
                self._reader, arrived = conn, True
                log.info("chest board on %s: a reader from %s:%d", self.port, *peer[:2])
            else:
                self.refused += 1  # counted before the reader can see its connection close
                conn.close()
                log.warning(
                    "chest board on %s: already read; turned %s:%d away", self.port, *peer[:2]
                )
        return arrived

    def write(self, data: bytes) -> bool:
        if self._reader is None:
            return False
        try:
            return self._reader.send(data) == len(data)
        except BlockingIOError:
            return False
        except OSError as exc:  # the reader went away between two lines
            self._drop(f"the reader is gone ({exc})")
            return False

    def _drop(self, why: str) -> None:
        if self._reader is not None:
            log.info("chest board on %s: %s", self.port, why)
            with contextlib.suppress(OSError):
                self._reader.close()
            self._reader = None


def _hung_up(conn: socket.socket) -> bool:
    """Whether the peer closed (an empty read); whatever a reader sends is dropped."""
    try:
        data = conn.recv(4096)
    except (BlockingIOError, InterruptedError):
        return False
    except OSError:
        return True
    return not data


@dataclass
class FakeChestBoard:
    """The board on a pty at ``link`` or, given ``listen`` (host, port), on TCP."""

    source: Iterator[tuple[float, int]]
    link: Path | None = None
    rate_hz: float = BOARD_RATE_HZ
    seed: int = 0
    clock: Callable[[], float] = time.monotonic
    faults: BoardFaults = field(default_factory=BoardFaults)
    sent: list[Sent] = field(default_factory=list)
    unwritten: int = 0  # lines nobody took (nobody reading): lost, like on USB
    listen: Address | None = None

    def __post_init__(self) -> None:
        self.wire: Wire
        if self.link is not None and self.listen is None:
            self.wire = PtyWire(self.link)
        elif self.listen is not None and self.link is None:
            self.wire = TcpWire(self.listen)
        else:
            raise ValueError("a fake chest board needs a link (pty) or a listen address (TCP)")
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._boot = self.clock()
        self._pending_reset = False
        self._rng = np.random.default_rng(self.seed)

    @property
    def port(self) -> str:
        """What the sensor's --port says: the pty's link or socket://HOST:PORT."""
        return self.wire.port

    # the switches -------------------------------------------------------------------------
    def set_rate(self, hz: float) -> None:
        with self._lock:
            self.rate_hz = hz

    def inject(self, **counts: int) -> None:
        """Queue faulty lines: garbage_lines, bad_checksum_lines, truncated_lines, ..."""
        with self._lock:
            for name, n in counts.items():
                setattr(self.faults, name, getattr(self.faults, name) + n)

    def set_drop_fraction(self, fraction: float) -> None:
        with self._lock:
            self.faults.drop_fraction = fraction

    def reset(self) -> None:
        """The board reboots: millis() restarts at 0 and the header is sent again."""
        with self._lock:
            self._pending_reset = True

    def unplug(self) -> None:
        with self._lock:
            self.wire.close()

    def replug(self) -> None:
        with self._lock:
            self._plug()

    @property
    def plugged(self) -> bool:
        return self.wire.plugged

    # running ------------------------------------------------------------------------------
    def start(self) -> FakeChestBoard:
        with self._lock:
            self._plug()
        self._thread = threading.Thread(target=self._run, name="fake-chest-board", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        with self._lock:
            self.wire.close()

    def __enter__(self) -> FakeChestBoard:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.stop()

    def _plug(self) -> None:
        self.wire.open()
        if self.wire.fresh():
            self._boot_now()

    def _boot_now(self) -> None:
        """millis() from 0 and the header, as the board says at power-up."""
        self._boot = self.clock()
        self._write(header_line())

    def _run(self) -> None:
        next_t = self.clock()
        while not self._stop.is_set():
            with self._lock:
                period = 1.0 / self.rate_hz
            next_t += period
            delay = next_t - self.clock()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_t = self.clock()  # fell behind (a loaded machine): do not burst
            pressure, mic = next(self.source)
            with self._lock:
                self._emit(pressure, mic)

    def _emit(self, pressure: float, mic: int) -> None:
        fresh = self.wire.fresh()  # a reader just arrived: it hears a boot, as on USB
        if self._pending_reset or fresh:
            self._pending_reset = False
            self._boot_now()
        if not self.wire.plugged:
            return
        ms = int((self.clock() - self._boot) * 1000) % 2**32
        f = self.faults
        if f.garbage_lines:
            f.garbage_lines -= 1
            self._write(bytes(self._rng.integers(0, 256, 24, dtype=np.uint8)) + b"\r\n")
        if f.bad_checksum_lines:
            f.bad_checksum_lines -= 1
            line = bytearray(format_line(ms, pressure, mic))
            line[0] = ord("9") if line[0] != ord("9") else ord("8")
            self._write(bytes(line))
        if f.truncated_lines:
            f.truncated_lines -= 1
            self._write(format_line(ms, pressure, mic)[:-7] + b"\r\n")
        if f.out_of_range_lines:
            f.out_of_range_lines -= 1
            self._write(format_line(ms, 150_000.0, mic))
        if f.drop_fraction and self._rng.random() < f.drop_fraction:
            return
        if self._write(format_line(ms, pressure, mic)):
            self.sent.append(Sent(ms, round(pressure, 2), mic, time.time()))

    def _write(self, data: bytes) -> bool:
        if not self.wire.plugged:
            return False
        if self.wire.write(data):
            return True
        self.unwritten += 1
        return False
