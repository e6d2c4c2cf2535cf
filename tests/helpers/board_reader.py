"""A plain TCP reader of the fake chest board served on a socket: what the sensor would read."""

from __future__ import annotations

import socket

READ_TIMEOUT_S = 5.0


def read_lines(conn: socket.socket, n: int) -> list[bytes]:
    """The next ``n`` lines on ``conn`` (with their ``\\r``), each read waited for at most the
    socket's timeout; a closed connection fails the test."""
    data = b""
    while data.count(b"\n") < n:
        chunk = conn.recv(4096)
        assert chunk, "the board closed the connection"
        data += chunk
    return data.split(b"\n")[:n]


def connect(address: tuple[str, int]) -> socket.socket:
    conn = socket.create_connection(address, timeout=READ_TIMEOUT_S)
    conn.settimeout(READ_TIMEOUT_S)
    return conn


def first_lines(address: tuple[str, int], n: int) -> list[bytes]:
    """The first ``n`` lines a new reader of the board at ``address`` gets."""
    with connect(address) as conn:
        return read_lines(conn, n)
