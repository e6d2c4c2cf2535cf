"""`huggiebot sim --world-only`: the simulated world alone, its board on TCP, no services."""

from __future__ import annotations

import socket

import pytest

from common.keys import Keys
from common.messages import DepthFrame, SimTruth
from services.sensor.protocol import Header, Reading, parse_line
from tests.helpers.board_reader import first_lines
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import Proc, Procs, free_port, wait_until

pytestmark = pytest.mark.service
KEYS = Keys("huggie")
DURATION_S = 10


def start_world(procs: Procs, board_port: int) -> Proc:
    return procs.huggiebot(
        "sim",
        "--world-only",
        "--board-listen",
        f"127.0.0.1:{board_port}",
        "--quick",
        "--duration",
        str(DURATION_S),
        "--summary-every",
        "1",
        name="sim",
    )


def test_the_world_alone_films_and_serves_its_board(procs: Procs, bus_port: int) -> None:
    board_port = free_port()
    with (
        Probe(bus_port, KEYS.camera_depth, DepthFrame) as frames,
        Probe(bus_port, KEYS.sim_truth, SimTruth) as truth,
    ):
        sim = start_world(procs, board_port)
        sim.wait_for_output(f"chest board served on socket://127.0.0.1:{board_port}", timeout=20)
        wait_until(lambda: len(frames.snapshot()) >= 10, timeout=10)
        first, *rest = first_lines(("127.0.0.1", board_port), 20)
        assert isinstance(parse_line(first), Header)
        assert all(isinstance(parse_line(line), Reading) for line in rest)
        wait_until(lambda: {m.label for m in truth.snapshot()} >= {"visitor", "touch"}, 5)
        assert sim.wait(timeout=DURATION_S + 20) == 0
    err = sim.stderr()
    assert "no services started" in err and "started sensor" not in err, err[-2000:]
    assert "no gesture model" not in sim.stdout()
    assert "simulation stopped after" in err and "Traceback" not in err
    assert "up: sim" in sim.stdout(), sim.stdout()[-2000:]
    assert frames.invalid == 0


def test_a_board_port_in_use_is_a_clear_error(procs: Procs) -> None:
    with socket.create_server(("127.0.0.1", 0)) as taken:
        sim = start_world(procs, int(taken.getsockname()[1]))
        assert sim.wait(timeout=30) == 2
    err = sim.stderr()
    assert "cannot serve the chest board on socket://127.0.0.1:" in err, err[-2000:]
    assert "Traceback" not in err


def test_world_only_refuses_options_that_need_its_children(procs: Procs) -> None:
    sim = procs.huggiebot("sim", "--world-only", "--secure", name="sim")
    assert sim.wait(timeout=30) == 2
    assert "--world-only starts no process, so --secure" in sim.stderr()
