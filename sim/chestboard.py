"""A fake HuggieChest board on a pseudo-terminal, speaking the exact serial protocol.

The real sensor service opens ``link`` (a symlink to the pty, like /dev/ttyACM0 to the USB
device) and cannot tell the difference. Samples come from any source of (pressure_pa, mic)
pairs at the board's rate, in real time. Fault switches reproduce what the real board and its
cable do: garbage bytes, dropped lines, a changed rate, bad checksums, cut lines, a reset
mid-stream, and unplug / re-plug.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import threading
import time
import tty
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from services.sensor.protocol import format_line, header_line

log = logging.getLogger("huggiebot.sim.chestboard")

BOARD_RATE_HZ = 45.0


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


@dataclass
class FakeChestBoard:
    source: Iterator[tuple[float, int]]
    link: Path
    rate_hz: float = BOARD_RATE_HZ
    seed: int = 0
    clock: Callable[[], float] = time.monotonic
    faults: BoardFaults = field(default_factory=BoardFaults)
    sent: list[Sent] = field(default_factory=list)
    unwritten: int = 0  # lines the pty would not take (nobody reading): lost, like on USB

    def __post_init__(self) -> None:
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master: int | None = None
        self._slave: int | None = None
        self._boot = self.clock()
        self._pending_reset = False
        self._rng = np.random.default_rng(self.seed)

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
            self._close_pty()

    def replug(self) -> None:
        with self._lock:
            self._open_pty()
            self._boot = self.clock()
            self._write(header_line())

    @property
    def plugged(self) -> bool:
        return self._master is not None

    # running ------------------------------------------------------------------------------
    def start(self) -> FakeChestBoard:
        with self._lock:
            self._open_pty()
            self._write(header_line())
        self._thread = threading.Thread(target=self._run, name="fake-chest-board", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        with self._lock:
            self._close_pty()

    def __enter__(self) -> FakeChestBoard:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.stop()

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
        if self._pending_reset:
            self._pending_reset = False
            self._boot = self.clock()
            self._write(header_line())
        if self._master is None:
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
        if self._master is None:
            return False
        try:
            os.write(self._master, data)
            return True
        except BlockingIOError:
            self.unwritten += 1
            return False
        except OSError as exc:
            if exc.errno in (errno.EIO, errno.EAGAIN):
                self.unwritten += 1
                return False
            raise

    def _open_pty(self) -> None:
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

    def _close_pty(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self.link.unlink()
        for fd in (self._slave, self._master):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None
