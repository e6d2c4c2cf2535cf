"""The foundation over a real bus: separate OS processes on 127.0.0.1 only."""

from __future__ import annotations

import signal
import sys
import threading
import time

import pytest
import zenoh

from common.bus import open_session
from common.config import BusSettings
from common.keys import Keys
from common.messages import ServiceStatus
from tests.helpers.bus_ready import wait_matched
from tests.helpers.procs import Procs, wait_until

pytestmark = pytest.mark.service

LEASE_MS = 3000  # BusSettings.lease_ms default; what a vanished token is bounded by
TICKER = [sys.executable, "-m", "tests.helpers.ticker_service", "45"]


def echoed_samples(text: str) -> list[tuple[int, int]]:
    out = []
    for line in text.splitlines():
        if " chest_sample " in line:
            fields = dict(part.split("=", 1) for part in line.split() if "=" in part)
            out.append((int(fields["seq"]), int(fields["mic"])))
    return out


def test_two_processes_exchange_chest_samples_peer_to_peer(procs: Procs) -> None:
    echo = procs.huggiebot("bus", "echo", "chest/sample", "--count", "20", name="echo")
    echo.wait_for_output("bus open", timeout=10)
    procs.start(TICKER, name="ticker")
    assert echo.wait(timeout=15) == 0
    got = echoed_samples(echo.stdout())
    assert len(got) == 20
    seqs = [s for s, _ in got]
    assert seqs == sorted(seqs) and len(set(seqs)) == 20
    assert all(mic == seq % 1024 for seq, mic in got)


def test_two_processes_exchange_chest_samples_through_the_router(procs: Procs) -> None:
    client = {"HUGGIEBOT_MODE": "client"}
    router = procs.huggiebot("router", name="router")
    router.wait_for_output("router up", timeout=10)
    echo = procs.huggiebot("bus", "echo", "chest/sample", "--count", "20", name="echo", env=client)
    echo.wait_for_output("bus open", timeout=10)
    procs.start(TICKER, name="ticker", env=client)
    assert echo.wait(timeout=15) == 0
    assert len(echoed_samples(echo.stdout())) == 20


def test_bus_list_shows_live_services(procs: Procs) -> None:
    procs.start(TICKER, name="ticker")

    def listed() -> bool:
        lister = procs.huggiebot("bus", "list", name=f"list{time.monotonic_ns()}")
        lister.wait(timeout=15)
        return any(line.split()[:2] == ["huggie", "ticker"] for line in lister.lines())

    wait_until(listed, timeout=20, poll=0.2)


def _watch_tokens(port: int) -> tuple[zenoh.Session, dict[str, list[tuple[bool, float]]], object]:
    settings = BusSettings(port=port)
    session = open_session(settings)
    seen: dict[str, list[tuple[bool, float]]] = {}
    lock = threading.Lock()

    def on_token(sample: zenoh.Sample) -> None:
        with lock:
            name = str(sample.key_expr).rsplit("/", 1)[-1]
            seen.setdefault(name, []).append(
                (sample.kind == zenoh.SampleKind.PUT, time.monotonic())
            )

    sub = session.liveliness().declare_subscriber(Keys("huggie").alive("*"), on_token, history=True)
    return session, seen, sub


def test_sigkill_withdraws_the_token_within_the_lease(procs: Procs, bus_port: int) -> None:
    session, seen, sub = _watch_tokens(bus_port)
    try:
        ticker = procs.start(TICKER, name="ticker")
        wait_until(lambda: seen.get("ticker"), timeout=15)
        killed_at = time.monotonic()
        ticker.signal(signal.SIGKILL)
        gone = wait_until(
            lambda: [t for alive, t in seen["ticker"] if not alive], timeout=LEASE_MS / 1000 + 2
        )
        assert gone[0] - killed_at <= LEASE_MS / 1000 + 1.0
    finally:
        sub.undeclare()  # type: ignore[attr-defined]
        session.close()


def test_sigterm_exits_zero_within_two_seconds_and_withdraws_the_token(
    procs: Procs, bus_port: int
) -> None:
    session, seen, sub = _watch_tokens(bus_port)
    statuses: list[ServiceStatus] = []
    status_sub = session.declare_subscriber(
        Keys("huggie").status("ticker"),
        lambda s: statuses.append(ServiceStatus.decode(s.payload.to_bytes())),
    )
    try:
        ticker = procs.start(TICKER, name="ticker")
        wait_until(lambda: seen.get("ticker"), timeout=15)
        wait_until(lambda: any(s.published > 10 for s in statuses), timeout=10)
        sent = time.monotonic()
        ticker.signal(signal.SIGTERM)
        assert ticker.wait(timeout=2.0) == 0
        assert time.monotonic() - sent <= 2.0
        wait_until(lambda: any(not alive for alive, _ in seen["ticker"]), timeout=2.0)
        last = statuses[-1]
        assert last.service == "ticker" and last.state == "running"
        assert last.dropped_invalid == 0
    finally:
        status_sub.undeclare()
        sub.undeclare()  # type: ignore[attr-defined]
        session.close()


def test_garbage_on_the_bus_is_counted_not_passed_on(procs: Procs, bus_port: int) -> None:
    echo = procs.huggiebot("bus", "echo", "chest/sample", "--timeout", "4", name="echo")
    echo.wait_for_output("bus open", timeout=10)
    session = open_session(BusSettings(port=bus_port))
    try:
        pub = session.declare_publisher(Keys("huggie").chest_sample)
        wait_matched(pub)  # the echo's subscription has reached this session
        for payload in (b"garbage", b"\x93\x01\x02", b"\xc1" * 10, b"x" * 5000):
            pub.put(payload)
        pub.undeclare()
    finally:
        session.close()
    assert echo.wait(timeout=10) == 0
    assert "4 invalid message(s) dropped" in echo.stderr()
    assert "chest_sample" not in echo.stdout()
    assert "dropped invalid message on huggiebot/huggie/chest/sample (1 so far)" in echo.stderr()


def test_typed_subscriber_refuses_oversize_payloads_before_decoding(bus_port: int) -> None:
    """A service in this process, on the real bus: oversize, garbage and good samples."""
    from common.messages import ChestSample
    from common.runtime import Service, ServiceSettings

    service = Service("probe", ServiceSettings(bus=BusSettings(port=bus_port)))
    got: list[ChestSample] = []
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: got.append(m))
    runner = threading.Thread(target=service.run, kwargs={"install_signals": False})
    runner.start()
    try:
        wait_until(lambda: service.state == "running", timeout=10)
        session = open_session(BusSettings(port=bus_port))
        pub = session.declare_publisher(service.keys.chest_sample)
        wait_matched(pub)
        pub.put(b"\x95" + b"x" * 500)
        pub.put(b"garbage")
        pub.put(ChestSample(seq=1, t=time.time(), pressure_pa=100_000.0, mic=3).encode())
        wait_until(lambda: got, timeout=5)
        wait_until(lambda: service.counters.dropped_invalid == 2, timeout=5)
        pub.undeclare()
        session.close()
    finally:
        service.stop()
        runner.join(timeout=5)
    assert [m.seq for m in got] == [1]
    assert service.counters.received == 3


def test_client_without_router_says_so_and_retries(procs: Procs) -> None:
    env = {"HUGGIEBOT_MODE": "client", "HUGGIEBOT_RETRY_S": "0.5"}
    ticker = procs.start(TICKER, name="ticker", env=env)
    ticker.wait_for_output(r"no Zenoh router reachable at tcp/127\.0\.0\.1:\d+ \(attempt 2\)", 15)
    assert ticker.popen.poll() is None
    router = procs.huggiebot("router", name="router")
    router.wait_for_output("router up", timeout=10)
    ticker.wait_for_output("bus open: client mode", timeout=10)


def test_client_without_router_can_exit_with_a_clear_message(procs: Procs) -> None:
    env = {"HUGGIEBOT_MODE": "client", "HUGGIEBOT_NO_ROUTER": "exit", "HUGGIEBOT_RETRY_S": "0.5"}
    lister = procs.huggiebot("bus", "list", name="list", env=env)
    assert lister.wait(timeout=10) != 0
    assert "no Zenoh router reachable" in lister.stderr()
    assert "Traceback" not in lister.stderr()


def test_peer_keeps_running_alone_and_connects_when_a_peer_appears(procs: Procs) -> None:
    ticker = procs.start(TICKER, name="ticker")
    ticker.wait_for_output("bus open: peer mode", timeout=10)
    time.sleep(1.0)  # the test: a second alone on the bus, with nobody to talk to
    assert ticker.popen.poll() is None
    echo = procs.huggiebot("bus", "echo", "chest/sample", "--count", "5", name="echo")
    assert echo.wait(timeout=15) == 0
    assert len(echoed_samples(echo.stdout())) == 5


def test_bad_config_fails_at_start_with_the_setting_named(procs: Procs) -> None:
    bad = procs.huggiebot("router", name="router", env={"HUGGIEBOT_ROBOT": "No Such/Robot"})
    assert bad.wait(timeout=10) == 2
    assert "HUGGIEBOT_ROBOT" in bad.stderr() and "Traceback" not in bad.stderr()


def test_wait_for_services_by_liveliness_with_a_timeout(procs: Procs, bus_port: int) -> None:
    from common.runtime import wait_for_services

    session = open_session(BusSettings(port=bus_port))
    try:
        keys = Keys("huggie")
        started = time.monotonic()
        assert wait_for_services(session, keys, ["ticker"], timeout_s=1.0) == {"ticker"}
        assert time.monotonic() - started < 4.0
        procs.start(TICKER, name="ticker")
        assert wait_for_services(session, keys, ["ticker"], timeout_s=15.0) == set()
    finally:
        session.close()
