"""The bus tools against a real publisher, in separate processes on 127.0.0.1 only.

One ticker (45 Hz ChestSamples, a status every 0.5 s) and every tool at once, so the whole
test costs a few process start-ups. Timings are only checked loosely.
"""

from __future__ import annotations

import json
import re
import sys

import pytest

from common.keys import Keys
from common.messages import ServiceStatus
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import Proc, Procs, wait_until

pytestmark = pytest.mark.service

TICKER = [sys.executable, "-m", "tests.helpers.ticker_service", "45"]
SAMPLE_KEY = Keys("huggie").chest_sample


def finished(proc: Proc, timeout: float = 60) -> str:
    """Wait for a tool to exit 0 (the bound is for a loaded machine; it takes seconds)."""
    code = proc.wait(timeout=timeout)
    assert code == 0, f"{proc.name} exited {code}\n{proc.stdout()}\n{proc.stderr()}"
    return proc.stdout()


def test_list_keys_hz_and_echo_against_a_running_publisher(procs: Procs, bus_port: int) -> None:
    procs.start(TICKER, name="ticker").wait_for_output("bus open", timeout=30)
    with Probe(bus_port, Keys("huggie").status("ticker"), ServiceStatus) as status:
        wait_until(status.snapshot, timeout=30)  # the ticker is up and has a status out
    echo = ["bus", "echo", "chest/sample", "--json", "--field", "mic", "--field", "seq"]
    # bus options anywhere after the action, between its positionals too
    say = ["bus", "pub", "behavior/say", "--robot", "huggie", "speech", "text=hello"]
    say += ["--count", "200", "--rate", "10"]
    pub = procs.huggiebot(*say, name="pub")  # runs past the end; stopped with the others
    tools = {
        "list": procs.huggiebot("bus", "list", "--robot", "huggie", name="list"),
        "hz": procs.huggiebot("bus", "hz", "chest/sample", "--count", "90", name="hz"),
        "echo": procs.huggiebot(*echo, "--count", "3", name="echo"),
        "typo": procs.huggiebot("bus", "echo", "chest/sampel", "--timeout", "4", name="typo"),
    }
    pub.wait_for_output(" speech ", timeout=30, stream="stdout")
    keys = procs.huggiebot("bus", "keys", "--duration", "3", name="keys")

    check_list(finished(tools["list"]))
    check_hz(finished(tools["hz"]))
    check_echo(finished(tools["echo"]))
    finished(tools["typo"])
    assert f"closest to it: {SAMPLE_KEY}" in tools["typo"].stderr()
    check_keys(finished(keys))


def check_list(out: str) -> None:
    lines = out.splitlines()
    assert lines[0].split() == [
        "ROBOT", "SERVICE", "STATE", "UPTIME", "RECEIVED", "PUBLISHED", "DROPPED", "ERRORS"
    ]  # fmt: skip
    row = next(line.split() for line in lines if " ticker " in line)
    assert row[:3] == ["huggie", "ticker", "running"] and int(row[5]) > 0 and row[6:] == ["0", "0"]


def check_hz(out: str) -> None:
    rates = [float(m) for m in re.findall(r"chest/sample: rate ([\d.]+) Hz", out)]
    assert rates and 10 < rates[-1] < 200  # 45 Hz; only a loose band on a shared machine
    assert re.search(r"gaps \d+ \(\d+ missing", out)


def check_echo(out: str) -> None:
    echoed = [json.loads(line) for line in out.splitlines()]
    assert len(echoed) == 3
    for got in echoed:
        assert (got["key"], got["kind"]) == (SAMPLE_KEY, "chest_sample")
        assert list(got["fields"]) == ["mic", "seq"]
        assert got["fields"]["mic"] == got["fields"]["seq"] % 1024


def check_keys(out: str) -> None:
    table = {line.split()[0]: line.split() for line in out.splitlines()[1:]}
    sample = table[SAMPLE_KEY]
    assert sample[1:5] == ["chest_sample", "v1", "chest_sample", "v1"]  # payload, encoding
    assert sample[-2:] == ["sensor", "-"]  # declared by the access table; no sender field
    speech = table["huggiebot/huggie/behavior/say"]  # from bus pub
    assert speech[1:5] == ["speech", "v1", "speech", "v1"]
    assert table["huggiebot/huggie/status/ticker"][-1] == "ticker"  # its service field


def test_list_says_so_when_no_service_is_alive(procs: Procs) -> None:
    lister = procs.huggiebot("bus", "list", "--timeout", "1", name="list")
    assert lister.wait(timeout=60) == 1
    assert "no live services" in lister.stderr()


def test_wait_returns_once_the_service_is_up(procs: Procs) -> None:
    """Started before the ticker exists. (On its own bus port: the first peer holds the
    rendezvous port, and a tool that leaves takes it away from whoever comes after.)"""
    waiter = procs.huggiebot("bus", "wait", "ticker", "--timeout", "60", name="wait")
    waiter.wait_for_output("bus open", timeout=30)
    procs.start(TICKER, name="ticker").wait_for_output("bus open", timeout=30)
    assert finished(waiter).strip() == "up: ticker"


def test_wait_fails_at_its_timeout_and_says_why(procs: Procs) -> None:
    waiter = procs.huggiebot("bus", "wait", "sensor", "--timeout", "1", "arms", name="wait")
    assert waiter.wait(timeout=60) == 1
    assert "sensor: no liveliness token" in waiter.stderr()
    assert "arms: no liveliness token" in waiter.stderr()
