"""The fake chest board on TCP → a real `huggiebot sensor --port socket://…` process → the bus.

How the services meet the board when each runs in its own container (host networking)."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from common.keys import Keys
from common.messages import ChestSample, SensorStatus
from sim.chestboard import FakeChestBoard
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import Procs, free_port, wait_until
from tests.integration.test_sensor import match_sent, ramp_source

pytestmark = pytest.mark.service
KEYS = Keys("huggie")


@pytest.fixture
def board() -> Iterator[FakeChestBoard]:
    with FakeChestBoard(ramp_source(), listen=("127.0.0.1", free_port())) as b:
        yield b


def test_samples_over_tcp_and_back_after_the_board_server_closes_and_reopens(
    procs: Procs, board: FakeChestBoard, bus_port: int
) -> None:
    assert board.port.startswith("socket://127.0.0.1:")
    with (
        Probe(bus_port, KEYS.chest_sample, ChestSample) as samples,
        Probe(bus_port, KEYS.chest_status, SensorStatus) as status,
    ):
        sensor = procs.huggiebot("sensor", "--port", board.port, name="sensor")
        sensor.wait_for_output("chest board connected", timeout=15)
        wait_until(lambda: len(samples.snapshot()) >= 45, timeout=10)
        board.unplug()  # the server closes: the connection and the listening socket
        sensor.wait_for_output("chest board disconnected: lost socket://", timeout=5)
        sensor.wait_for_output("chest board not available on socket://", timeout=5)  # retrying
        before = len(samples.snapshot())
        board.replug()
        reopened = time.monotonic()
        wait_until(lambda: len(samples.snapshot()) > before + 5, timeout=5)
        assert time.monotonic() - reopened < 2.0 + 0.5  # the 2 s promise, and 5 lines
        wait_until(lambda: status.snapshot() and status.snapshot()[-1].connected, timeout=3)
        last = status.snapshot()[-1]
        assert last.port == board.port and 40 <= last.rate_hz <= 50, last
    got = samples.snapshot()
    match_sent(got, board.sent)
    assert samples.invalid == 0
    assert sensor.popen.poll() is None
    assert "Traceback" not in sensor.stderr()


def test_a_malformed_url_stops_the_sensor_with_a_clear_error(procs: Procs) -> None:
    sensor = procs.huggiebot("sensor", "--port", "socket://nohost", name="sensor")
    assert sensor.wait(timeout=30) == 2
    err = sensor.stderr()
    assert "configuration error" in err and "socket://HOST:PORT" in err, err
    assert "Traceback" not in err
