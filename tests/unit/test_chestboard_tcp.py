"""The fake chest board served on TCP: the same byte stream as on the pty, one reader at a time."""

from __future__ import annotations

import itertools
import socket
import time
from collections.abc import Iterator

import pytest

from services.sensor.protocol import Header, Reading, parse_line
from sim.chestboard import FakeChestBoard, TcpWire
from tests.helpers import board_reader
from tests.helpers.board_reader import READ_TIMEOUT_S, read_lines
from tests.helpers.procs import wait_until

pytestmark = pytest.mark.unit


def ramp() -> Iterator[tuple[float, int]]:
    for i in itertools.count(1):
        yield 100_000.0 + i * 0.25, i % 1024


@pytest.fixture
def board() -> Iterator[FakeChestBoard]:
    with FakeChestBoard(ramp(), listen=("127.0.0.1", 0)) as b:
        yield b


def address(board: FakeChestBoard) -> tuple[str, int]:
    assert isinstance(board.wire, TcpWire)
    return board.wire.host, board.wire.number


def connect(board: FakeChestBoard) -> socket.socket:
    return board_reader.connect(address(board))


def test_a_reader_gets_the_header_first_then_lines_the_sensor_parses(
    board: FakeChestBoard,
) -> None:
    assert board.port == f"socket://127.0.0.1:{address(board)[1]}"
    with connect(board) as conn:
        first, *rest = read_lines(conn, 20)
    assert isinstance(parse_line(first), Header)
    readings = [parse_line(line) for line in rest]
    assert all(isinstance(r, Reading) for r in readings), readings
    got = [(r.pressure_pa, r.mic) for r in readings if isinstance(r, Reading)]
    wait_until(lambda: len(board.sent) >= len(got), timeout=1)  # booked just after the write
    sent = [(s.pressure_pa, s.mic) for s in board.sent]
    assert got == sent[: len(got)]
    ms = [r.ms for r in readings if isinstance(r, Reading)]
    assert ms == sorted(ms) and ms[0] < 1000  # a fresh boot for this reader


def test_a_reader_who_reconnects_gets_a_fresh_boot_and_the_live_stream(
    board: FakeChestBoard,
) -> None:
    with connect(board) as conn:
        read_lines(conn, 10)
    time.sleep(0.5)  # the board runs on, its lines for nobody
    lost = board.unwritten
    with connect(board) as conn:
        first, *rest = read_lines(conn, 10)
    assert isinstance(parse_line(first), Header)
    readings = [parse_line(line) for line in rest]
    assert all(isinstance(r, Reading) and r.ms < 1000 for r in readings), readings
    assert lost > 5  # the lines while nobody read were lost and counted, as on the pty
    last = readings[-1]
    assert isinstance(last, Reading)
    wait_until(
        lambda: (last.pressure_pa, last.mic) in {(s.pressure_pa, s.mic) for s in board.sent}, 1
    )


def test_lines_nobody_reads_are_lost_and_counted(board: FakeChestBoard) -> None:
    wait_until(lambda: board.unwritten >= 10, timeout=3)
    assert board.sent == []


def test_a_second_reader_is_turned_away_while_the_first_reads(board: FakeChestBoard) -> None:
    assert isinstance(board.wire, TcpWire)
    with connect(board) as first:
        read_lines(first, 3)
        with connect(board) as second:
            assert second.recv(4096) == b""  # closed by the board, nothing sent
        assert board.wire.refused == 1
        assert len(read_lines(first, 10)) == 10  # the first reader's stream goes on


def test_unplug_closes_the_reader_and_replug_listens_on_the_same_port(
    board: FakeChestBoard,
) -> None:
    with connect(board) as conn:
        read_lines(conn, 3)
        board.unplug()
        assert not board.plugged
        deadline = time.monotonic() + READ_TIMEOUT_S
        while conn.recv(4096):  # what was on its way, then the end
            assert time.monotonic() < deadline
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(address(board), timeout=READ_TIMEOUT_S).close()
    board.replug()
    with connect(board) as conn:
        first, second = read_lines(conn, 2)
    assert isinstance(parse_line(first), Header)
    assert isinstance(parse_line(second), Reading)


def test_faults_reach_a_tcp_reader_as_they_reach_the_pty(board: FakeChestBoard) -> None:
    with connect(board) as conn:
        read_lines(conn, 3)
        board.inject(bad_checksum_lines=2)
        kinds = [type(parse_line(line)).__name__ for line in read_lines(conn, 15)]
    assert "Fault" in kinds, kinds


def test_a_board_needs_exactly_one_of_a_pty_and_an_address() -> None:
    with pytest.raises(ValueError, match="or a listen address"):
        FakeChestBoard(ramp())
