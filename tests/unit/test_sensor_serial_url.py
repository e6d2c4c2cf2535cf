"""The sensor's port as a pyserial URL: checked up front, read over TCP, reopened when lost."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import pytest

from common.config import ConfigError
from services.sensor import serial_source
from services.sensor.protocol import format_line, header_line
from services.sensor.serial_source import SerialLines, port_problem, waiting
from services.sensor.settings import SensorSettings
from tests.helpers.procs import wait_until

pytestmark = pytest.mark.unit


@pytest.mark.parametrize(
    "port",
    [
        "/dev/ttyACM0",
        "/tmp/huggiechest",
        "socket://127.0.0.1:7710",
        "rfc2217://10.0.0.5:2217",
        "rfc2217://board.local:2217?timeout=3",
        "loop://",
    ],
)
def test_devices_and_well_formed_urls_are_accepted(port: str) -> None:
    assert port_problem(port) is None
    assert SensorSettings(port=port).port == port


@pytest.mark.parametrize(
    ("port", "says"),
    [
        ("socket://nohost", "socket://HOST:PORT"),
        ("socket://:7710", "socket://HOST:PORT"),
        ("rfc2217://board.local", "rfc2217://HOST:PORT"),
        ("socket://127.0.0.1:99999", "bad TCP port"),
        ("socket://127.0.0.1:77x", "bad TCP port"),
        ("socket://127.0.0.1:7710?bogus=1", "option"),
        ("tcp://127.0.0.1:7710", "not known"),
    ],
)
def test_a_malformed_url_is_a_configuration_error_naming_the_port(port: str, says: str) -> None:
    problem = port_problem(port)
    assert problem is not None and says in problem, problem
    with pytest.raises(ConfigError, match="not a usable URL"):
        SensorSettings(port=port)


@dataclass
class Heard:
    lines: list[bytes] = field(default_factory=list)
    states: list[tuple[bool, str]] = field(default_factory=list)
    partials: int = 0
    chunks: int = 0

    def line(self, raw: bytes, _arrival: float) -> None:
        self.lines.append(raw)

    def state(self, connected: bool, why: str) -> None:
        self.states.append((connected, why))

    def partial(self) -> None:
        self.partials += 1

    def connections(self) -> int:
        return sum(1 for up, _ in self.states if up)


class Server:
    """A one-connection TCP server the test drives by hand: accept, send, hang up."""

    def __init__(self) -> None:
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.listener.settimeout(5.0)
        self.port = int(self.listener.getsockname()[1])
        self.url = f"socket://127.0.0.1:{self.port}"

    def accept(self, heard: Heard, nth: int = 1) -> socket.socket:
        """The reader's ``nth`` connection, once pyserial has opened it: its open drops what
        came before (a reset_input_buffer of its own)."""
        conn, _ = self.listener.accept()
        wait_until(lambda: heard.connections() >= nth, timeout=5)
        return conn

    def close(self) -> None:
        self.listener.close()


@pytest.fixture
def server() -> Iterator[Server]:
    s = Server()
    yield s
    s.close()


@contextmanager
def reading(url: str) -> Iterator[Heard]:
    """SerialLines on ``url`` in a thread, stopped (within a bound) at the end."""
    heard = Heard()
    lines = SerialLines(url, heard.line, heard.state, heard.partial, time.monotonic)
    stop = threading.Event()
    thread = threading.Thread(target=lines.run, args=(stop,), daemon=True)
    thread.start()
    try:
        yield heard
    finally:
        stop.set()
        thread.join(timeout=5)
    assert not thread.is_alive()


@pytest.fixture
def heard(server: Server) -> Iterator[Heard]:
    with reading(server.url) as h:
        yield h


def test_lines_over_tcp_arrive_whole_with_the_header(server: Server, heard: Heard) -> None:
    with server.accept(heard) as conn:
        conn.sendall(header_line() + b"".join(format_line(ms, 100_000.0, 5) for ms in range(50)))
        wait_until(lambda: len(heard.lines) >= 51, timeout=5)
    assert heard.lines[0] == header_line()[:-1]
    assert heard.lines[1:51] == [format_line(ms, 100_000.0, 5)[:-1] for ms in range(50)]


def test_waiting_counts_every_byte_on_a_socket(server: Server) -> None:
    conn = serial_source.serial.serial_for_url(server.url, timeout=0.1)
    try:
        peer, _ = server.listener.accept()
        with peer:
            peer.sendall(b"x" * 100)
            wait_until(lambda: waiting(conn) == 100, timeout=2)
            assert conn.read(waiting(conn)) == b"x" * 100
    finally:
        conn.close()


def test_a_closed_connection_is_reported_counted_and_reopened(server: Server, heard: Heard) -> None:
    conn = server.accept(heard)
    conn.sendall(format_line(1, 100_000.0, 5) + b"12,100000.0")  # the second line cut short
    wait_until(lambda: heard.lines, timeout=5)
    conn.close()
    wait_until(lambda: len(heard.states) >= 2, timeout=5)
    assert heard.states[1][0] is False and "lost socket://" in heard.states[1][1]
    assert heard.partials == 1
    closed = time.monotonic()
    with server.accept(heard, 2) as again:
        again.sendall(format_line(2, 100_000.0, 5))
        wait_until(lambda: len(heard.lines) >= 2, timeout=5)
    assert time.monotonic() - closed < serial_source.BACKOFF_MAX_S + 1.0
    assert heard.connections() == 2


def test_an_absent_server_is_retried_until_it_listens() -> None:
    with socket.socket() as probe:  # a port nobody listens on, for now
        probe.bind(("127.0.0.1", 0))
        port = int(probe.getsockname()[1])
    with reading(f"socket://127.0.0.1:{port}") as heard:
        time.sleep(0.6)  # the test: retries while nobody listens are not reported as states
        assert heard.states == []
        with socket.create_server(("127.0.0.1", port)) as listener:
            listener.settimeout(5.0)
            conn, _ = listener.accept()
            wait_until(lambda: heard.states, timeout=5)
            with conn:
                conn.sendall(format_line(1, 100_000.0, 5))
                wait_until(lambda: heard.lines, timeout=5)


def test_a_silent_network_port_is_reconnected(
    server: Server, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A peer gone without closing (its host rebooted) leaves a connection that never errors."""
    monkeypatch.setattr(serial_source, "NETWORK_SILENCE_S", 0.5)
    with reading(server.url) as heard, server.accept(heard) as first:
        first.sendall(format_line(1, 100_000.0, 5))
        wait_until(lambda: heard.lines, timeout=5)
        with server.accept(heard, 2) as second:  # the first is left open and silent
            assert "nothing from socket://" in heard.states[1][1]
            second.sendall(format_line(2, 100_000.0, 5))
            wait_until(lambda: len(heard.lines) >= 2, timeout=5)
