"""No message and no handler can kill a service or pass unnoticed.

Decoding garbage raises only DecodeError; encoding is thread-safe; and the runtime, run on a
fake Zenoh session (no network), counts invalid messages, handler errors and what a full
inbox drops, refuses messages far from its clock, drains critical samples first, and on a
failure (a critical handler, a dying thread, a stuck worker) runs its safe actions once and
returns EXIT_FAILED.

One file for decoding and the runtime because tests/unit/test_safety_rules_are_tested.py
runs the runtime's tests here with this file's fake session.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import msgpack
import numpy as np
import pytest
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from common import codec, runtime
from common import service as service_module
from common.codec import ARRAY_EXT, DecodeError
from common.config import RuntimeSettings
from common.fields import Array, Check, Real
from common.keys import InvalidKeyError, Keys
from common.messages import (
    ArmCommand,
    ChestSample,
    Heartbeat,
    JointFeedback,
    Message,
    ServiceStatus,
    decode_any,
    message_types,
    wire_encoding,
)
from common.runtime import EXIT_FAILED, PRIORITY_INBOX, Inbox, Service, ServiceSettings
from tests.helpers.procs import wait_until
from tests.unit.test_messages import strategy

pytestmark = pytest.mark.unit

TYPES = sorted(message_types().items())
NOW = time.time()


# decoding ------------------------------------------------------------------------------------
def feedback_wire(angles: Any) -> list[Any]:
    return ["joint_feedback", 1, 1, NOW, "left", angles, [0.0] * 6, [0.0] * 6]


def depth_wire(rows: Any) -> list[Any]:
    return ["depth_frame", 1, 1, NOW, rows, 600.0, 600.0, 2.0, 1.5]


GARBAGE = {
    "strings in a joint vector": feedback_wire(["x"] * 6),
    "numeric strings in a joint vector": feedback_wire(["1"] * 6),
    "bools in a joint vector": feedback_wire([True] * 6),
    "ragged joint vector": feedback_wire([[1.0]] * 6),
    "nested list of -1 as a depth frame": depth_wire([[-1] * 4] * 3),
    "nested list of 0 as a depth frame": depth_wire([[0] * 4] * 3),
    "huge int as a number": ["chest_sample", 1, 1, NOW, 2**64 - 1, 3],
    "map in a joint vector": ["joint_command", 1, 1, NOW, "left", [{}] * 6],
}


@pytest.mark.parametrize("wire", GARBAGE.values(), ids=GARBAGE.keys())
def test_garbage_fields_raise_decode_error(wire: list[Any]) -> None:
    payload = msgpack.packb(wire)
    with pytest.raises(DecodeError):
        decode_any(payload)


def test_plain_lists_stay_accepted_for_small_fixed_arrays() -> None:
    wire = ["joint_feedback", 1, 1, NOW, "left", [1, 2, 3, 4, 5, 6], [0.5] * 6, [0] * 6]
    msg = decode_any(msgpack.packb(wire))
    assert isinstance(msg, JointFeedback)
    assert msg.angles_deg.dtype == np.float64
    assert msg.angles_deg.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]


def test_variable_shape_arrays_must_travel_as_arrays() -> None:
    with pytest.raises(DecodeError, match="must travel as an array"):
        decode_any(msgpack.packb(GARBAGE["nested list of 0 as a depth frame"]))


def test_constructors_raise_only_decode_error() -> None:
    with pytest.raises(DecodeError):
        ChestSample(seq=1, t=NOW, pressure_pa=10**400, mic=3)
    with pytest.raises(DecodeError):
        JointFeedback(
            seq=1,
            t=NOW,
            arm="left",
            angles_deg=["x"] * 6,  # type: ignore[arg-type]
            velocities_dps=np.zeros(6),
            torques_nm=np.zeros(6),
        )


class _Buggy(Check):
    def __call__(self, value: Any) -> Any:
        raise KeyError("a bug in a check")


def test_a_check_with_a_bug_still_gives_decode_error(monkeypatch: pytest.MonkeyPatch) -> None:
    checks = ChestSample._checks
    monkeypatch.setattr(ChestSample, "_checks", (*checks[:-1], ("mic", _Buggy())))
    payload = msgpack.packb(["chest_sample", 1, 1, NOW, 100_000.0, 3])
    with pytest.raises(DecodeError, match="KeyError"):
        ChestSample.decode(payload)


def test_real_refuses_an_integer_too_large_for_a_float() -> None:
    with pytest.raises(DecodeError):
        Real()(10**400)


def test_array_list_of_floats_for_an_integer_array_is_refused() -> None:
    check = Array(("<u2",), (2,))
    assert check([1, 65535]).tolist() == [1, 65535]
    for bad in ([1.5, 2], [-1, 2], [65536, 0], [True, 1]):
        with pytest.raises(DecodeError):
            check(bad)


def _array_ext(arr: np.ndarray[Any, Any]) -> msgpack.ExtType:
    return codec._pack_array(arr)


_DTYPES = st.sampled_from(["<u1", "<u2", "<i2", "<i4", "<f4", "<f8"])
ARRAYS = st.builds(
    _array_ext,
    _DTYPES.flatmap(
        lambda dt: hnp.arrays(np.dtype(dt), hnp.array_shapes(min_dims=0, max_dims=3, max_side=7))
    ),
)
EXTS = st.builds(msgpack.ExtType, st.integers(0, 127), st.binary(max_size=40)) | st.builds(
    msgpack.ExtType,
    st.just(ARRAY_EXT),
    st.binary(min_size=2, max_size=40).map(lambda b: bytes([b[0] % 8, b[1] % 6]) + b[2:]),
)
NUMBERS = st.integers(-(2**63), 2**64 - 1) | st.floats() | st.booleans()
LEAVES = st.none() | NUMBERS | st.text(max_size=12) | st.binary(max_size=12) | ARRAYS | EXTS
VALUES = st.recursive(
    LEAVES,
    lambda inner: (
        st.lists(inner, max_size=8)
        | st.dictionaries(st.text(max_size=8) | st.binary(max_size=4), inner, max_size=4)
        | st.lists(st.lists(NUMBERS, min_size=2, max_size=3), min_size=2, max_size=6)
    ),
    max_leaves=24,
)
SIX = st.lists(NUMBERS | st.text(max_size=2) | st.none(), min_size=6, max_size=6)
TWO_BY_SIX = st.lists(SIX, min_size=2, max_size=2)


@st.composite
def envelopes(draw: st.DrawFn, cls: type[Message]) -> bytes:
    """``[kind, version, seq, t, values...]``: well-formed around arbitrary field values.

    Each field is a valid value or an arbitrary one, so the checks of later fields are
    reached too (a wrong ``arm`` would otherwise stop every draw before the joint vectors).
    """
    checks = [check for _, check in cls._checks[2:]]
    count = draw(st.sampled_from([len(checks)] * 4 + [0, len(checks) - 1, len(checks) + 1]))
    arbitrary = VALUES | SIX | TWO_BY_SIX
    values = [
        draw(strategy(checks[i]) | arbitrary if i < len(checks) else arbitrary)
        for i in range(count)
    ]
    seq = draw(st.integers(0, 2**63 - 1) | VALUES)
    t = draw(st.floats(NOW - 10, NOW + 10) | VALUES)
    return codec.pack([cls.KIND, cls.VERSION, seq, t, *values])


@pytest.mark.parametrize(("kind", "cls"), TYPES)
@settings(max_examples=120, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_well_formed_envelopes_raise_only_decode_error(
    kind: str, cls: type[Message], data: st.DataObject
) -> None:
    payload = data.draw(envelopes(cls))
    with contextlib.suppress(DecodeError):
        decode_any(payload)
    with contextlib.suppress(DecodeError):
        cls.decode(payload)


# encoding ------------------------------------------------------------------------------------
def test_encoding_from_four_threads_keeps_every_payload_intact() -> None:
    rounds = 4000
    failures: list[str] = []
    start = threading.Barrier(4)

    def work(worker: int) -> None:
        start.wait()
        for k in range(rounds):
            if worker % 2:
                msg: Message = ChestSample(
                    seq=k, t=NOW + k, pressure_pa=100_000.0 + worker, mic=worker
                )
            else:
                msg = JointFeedback(
                    seq=k,
                    t=NOW,
                    arm="left",
                    angles_deg=np.full(6, float(worker)),
                    velocities_dps=np.zeros(6),
                    torques_nm=np.full(6, float(k)),
                )
            try:
                back = decode_any(msg.encode())
            except Exception as exc:
                failures.append(f"{worker}/{k}: {exc!r}")
                continue
            same = type(back) is type(msg) and all(
                np.array_equal(getattr(back, n), getattr(msg, n)) for n in msg._names
            )
            if not same:
                failures.append(f"{worker}/{k}: {back} != {msg}")

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert not failures, f"{len(failures)} of {4 * rounds} corrupted, e.g. {failures[:3]}"


# messages and keys ---------------------------------------------------------------------------
def test_heartbeat_key_and_message() -> None:
    keys = Keys("huggie")
    assert keys.heartbeat("behavior") == "huggiebot/huggie/heartbeat/behavior"
    assert keys.heartbeat() == "huggiebot/huggie/heartbeat/*"
    with pytest.raises(InvalidKeyError):
        keys.heartbeat("No/Such")
    beat = Heartbeat(seq=1, t=NOW, service="behavior", handled=12)
    assert len(beat.encode()) <= Heartbeat.MAX_BYTES
    assert Heartbeat.decode(beat.encode()) == beat


def test_service_status_carries_handler_errors_in_version_2() -> None:
    assert ServiceStatus.VERSION == 2
    names = ServiceStatus._names
    assert names.index("handler_errors") == names.index("dropped_overflow") + 1
    wire = msgpack.unpackb(status_of(handler_errors=0).encode())
    wire[1] = 1
    with pytest.raises(DecodeError, match="version"):
        ServiceStatus.decode(msgpack.packb(wire))


def status_of(**fields: Any) -> ServiceStatus:
    base: dict[str, Any] = {
        "seq": 1,
        "t": NOW,
        "service": "x",
        "state": "running",
        "uptime_s": 1.0,
        "received": 0,
        "published": 0,
        "dropped_invalid": 0,
        "dropped_overflow": 0,
        "handler_errors": 0,
        "detail": {},
    }
    return ServiceStatus(**{**base, **fields})


def test_max_skew_setting_comes_from_the_environment() -> None:
    from common.config import Source, load

    env = {"HUGGIEBOT_RUNTIME_MAX_SKEW_S": "0"}
    assert load(RuntimeSettings, "runtime", Source(env=env)).max_skew_s == 0.0
    assert load(RuntimeSettings, "runtime", Source(env={})).max_skew_s == 30.0


# the runtime on a fake session ---------------------------------------------------------------
class FakeEntity:
    def __init__(
        self, key: str, qos: dict[str, Any] | None = None, encoding: str | None = None
    ) -> None:
        self.key = key
        self.qos = qos or {}
        self.encoding = encoding
        self.sent: list[bytes] = []

    def put(self, payload: bytes) -> None:
        self.sent.append(payload)

    def undeclare(self) -> None:
        pass


class FakeSample:
    def __init__(self, key: str, payload: Any, kind: zenoh.SampleKind) -> None:
        self.key_expr = key
        self.payload = payload
        self.kind = kind


class FakeLiveliness:
    def __init__(self, session: FakeSession) -> None:
        self.session = session

    def declare_subscriber(
        self, pattern: str, callback: Callable[[Any], None], history: bool = False
    ) -> FakeEntity:
        self.session.alive_callbacks[pattern] = callback
        return FakeEntity(pattern)

    def declare_token(self, key: str) -> FakeEntity:
        return FakeEntity(key)


class FakeSession:
    """What the runtime uses of a zenoh.Session; ``deliver`` plays one of Zenoh's threads."""

    def __init__(self) -> None:
        self.callbacks: dict[str, Callable[[Any], None]] = {}
        self.alive_callbacks: dict[str, Callable[[Any], None]] = {}
        self.publishers: dict[str, FakeEntity] = {}

    def declare_publisher(self, key: str, encoding: str | None = None, **qos: Any) -> FakeEntity:
        self.publishers[key] = FakeEntity(key, qos, encoding)
        return self.publishers[key]

    def declare_subscriber(self, key: str, callback: Callable[[Any], None]) -> FakeEntity:
        self.callbacks[key] = callback
        return FakeEntity(key)

    def liveliness(self) -> FakeLiveliness:
        return FakeLiveliness(self)

    def put(self, key: str, payload: bytes, encoding: str | None = None) -> None:
        pass

    def close(self) -> None:
        pass

    def deliver(self, key: str, payload: Any) -> None:
        if isinstance(payload, Message):
            payload = payload.encode()
        if isinstance(payload, bytes):
            payload = zenoh.ZBytes(payload)
        self.callbacks[key](FakeSample(key, payload, zenoh.SampleKind.PUT))

    def token(self, pattern: str, key: str, alive: bool) -> None:
        kind = zenoh.SampleKind.PUT if alive else zenoh.SampleKind.DELETE
        self.alive_callbacks[pattern](FakeSample(key, zenoh.ZBytes(b""), kind))

    def statuses(self, service: Service) -> list[ServiceStatus]:
        pub = self.publishers[service.keys.status(service.name)]
        return [ServiceStatus.decode(p) for p in pub.sent]


def last_status(fake: FakeSession, service: Service) -> ServiceStatus:
    got = fake.statuses(service)
    return got[-1] if got else status_of(handler_errors=0, state="none")


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> FakeSession:
    session = FakeSession()
    monkeypatch.setattr(service_module, "open_session", lambda *_a, **_k: session)
    return session


class Runner:
    """``service.run()`` in a thread, the way a service's main thread runs it."""

    def __init__(self, service: Service) -> None:
        self.service = service
        self.code: int | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        self.code = self.service.run(install_signals=False)

    def start(self) -> Runner:
        self.thread.start()
        wait_until(lambda: self.service.state != "starting", timeout=5)
        return self

    def join(self, timeout: float = 5.0) -> int:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "run() did not return"
        assert self.code is not None
        return self.code


def make(max_skew_s: float = 30.0, announce: bool = True) -> Service:
    settings = ServiceSettings(runtime=RuntimeSettings(status_period_s=0.05, max_skew_s=max_skew_s))
    return Service("probe", settings, announce=announce)


def sample(seq: int, mic: int = 3, t: float | None = None) -> ChestSample:
    return ChestSample(seq=seq, t=time.time() if t is None else t, pressure_pa=1e5, mic=mic)


def command(cmd_id: str) -> ArmCommand:
    return ArmCommand(seq=1, t=time.time(), sender="behavior", id=cmd_id, kind="rest", params={})


@contextlib.contextmanager
def running(service: Service) -> Iterator[Runner]:
    runner = Runner(service).start()
    try:
        yield runner
    finally:
        service.stop()
        runner.thread.join(5)


def test_malformed_messages_are_counted_and_the_worker_keeps_serving(fake: FakeSession) -> None:
    service = make()
    got: list[int] = []
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: got.append(m.seq))
    key = service.keys.chest_sample
    with running(service) as runner:
        for wire in GARBAGE.values():
            fake.deliver(key, msgpack.packb(wire))
        fake.deliver(key, sample(7))
        wait_until(lambda: got, timeout=5)
        service.stop()
        assert runner.join() == 0
    assert got == [7]
    assert service.counters.dropped_invalid == len(GARBAGE)
    assert service.counters.handler_errors == 0


def test_a_decoder_raising_anything_is_an_invalid_message(
    fake: FakeSession, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    def broken(payload: bytes) -> ChestSample:
        raise IndexError("decoder bug")

    monkeypatch.setattr(ChestSample, "decode", broken)
    service = make()
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: None)
    with caplog.at_level(logging.WARNING), running(service):
        fake.deliver(service.keys.chest_sample, sample(1))
        wait_until(lambda: service.counters.dropped_invalid == 1, timeout=5)
    assert "decoding failed: IndexError: decoder bug" in caplog.text


class CountingPayload:
    """A payload that says how long it is and records whether it was copied."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.copied = False

    def __len__(self) -> int:
        return self.size

    def to_bytes(self) -> bytes:
        self.copied = True
        return b"\x00" * self.size


def test_oversize_payloads_are_refused_before_any_copy(fake: FakeSession) -> None:
    assert len(zenoh.ZBytes(b"12345")) == 5  # zenoh-python 1.x: ZBytes has a length
    service = make()
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: None)
    big = CountingPayload(ChestSample.MAX_BYTES + 1)
    with running(service):
        fake.deliver(service.keys.chest_sample, big)
        wait_until(lambda: service.counters.dropped_invalid == 1, timeout=5)
    assert not big.copied


def test_messages_far_from_the_clock_are_refused(
    fake: FakeSession, caplog: pytest.LogCaptureFixture
) -> None:
    service = make()
    got: list[int] = []
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: got.append(m.seq))
    with caplog.at_level(logging.WARNING), running(service):
        fake.deliver(service.keys.chest_sample, sample(1, t=1e10))
        fake.deliver(service.keys.chest_sample, sample(2, t=time.time() - 100))
        fake.deliver(service.keys.chest_sample, sample(3))
        wait_until(lambda: got, timeout=5)
    assert got == [3]
    assert service.counters.dropped_invalid == 2
    assert "s from this host's clock" in caplog.text
    assert "t=10000000000.000 is +" in caplog.text


@pytest.mark.parametrize(("max_skew_s", "announce"), [(0.0, True), (30.0, False)])
def test_the_clock_window_is_off_at_zero_and_for_tools(
    fake: FakeSession, max_skew_s: float, announce: bool
) -> None:
    service = make(max_skew_s=max_skew_s, announce=announce)
    got: list[float] = []
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: got.append(m.t))
    with running(service):
        fake.deliver(service.keys.chest_sample, sample(1, t=1.0))
        wait_until(lambda: got, timeout=5)
    assert got == [1.0]
    assert service.counters.dropped_invalid == 0
    assert (service.skew_of(sample(1, t=1.0)) is not None) == bool(max_skew_s)


def test_a_handler_that_raises_is_counted_logged_and_the_service_goes_on(
    fake: FakeSession, caplog: pytest.LogCaptureFixture
) -> None:
    service = make()
    got: list[int] = []

    def handler(msg: ChestSample, _key: str) -> None:
        if msg.mic == 666:
            raise ValueError("handler bug")
        got.append(msg.seq)

    service.subscribe(service.keys.chest_sample, ChestSample, handler)
    with caplog.at_level(logging.ERROR), running(service) as runner:
        for seq in range(1, 21):
            fake.deliver(service.keys.chest_sample, sample(seq, mic=666))
        fake.deliver(service.keys.chest_sample, sample(99))
        wait_until(lambda: got, timeout=5)
        wait_until(lambda: last_status(fake, service).handler_errors == 20, timeout=5)
        service.stop()
        assert runner.join() == 0
    assert got == [99]
    assert service.counters.handler_errors == 20
    assert service.failure is None
    failed = [r for r in caplog.records if "failed (" in r.getMessage()]
    assert len(failed) == 2  # at 1 and 10 of 20: rate-limited
    assert failed[0].exc_info is not None and "handler bug" in caplog.text


def divide_by_zero() -> None:
    print(1 / 0)


def test_a_timer_that_raises_is_counted(fake: FakeSession) -> None:
    service = make()
    service.every(0.01, divide_by_zero)
    with running(service):
        wait_until(lambda: service.counters.handler_errors >= 3, timeout=5)
        assert service.failure is None


class SafeActions:
    def __init__(self) -> None:
        self.calls: list[tuple[str, str]] = []

    def broken(self, reason: str) -> None:
        self.calls.append(("broken", reason))
        raise RuntimeError("the safe action itself failed")

    def record(self, reason: str) -> None:
        self.calls.append((threading.current_thread().name, reason))


def test_a_critical_handler_that_raises_runs_every_safe_action_and_exits_70(
    fake: FakeSession, caplog: pytest.LogCaptureFixture
) -> None:
    service = make()
    actions = SafeActions()
    service.on_failure(actions.broken)
    service.on_failure(actions.record)
    later: list[int] = []
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: later.append(m.seq))

    def on_command(cmd: ArmCommand, _key: str) -> None:
        raise RuntimeError("command bug")

    service.subscribe(service.keys.arms_command, ArmCommand, on_command, critical=True)
    runner = Runner(service).start()
    with caplog.at_level(logging.ERROR):
        fake.deliver(service.keys.arms_command, command("c1"))
        assert runner.join() == EXIT_FAILED
    fake.deliver(service.keys.chest_sample, sample(1))
    assert [name for name, _ in actions.calls] == ["broken", runner.thread.name]
    reason = actions.calls[1][1]
    assert "critical handler" in reason and "RuntimeError: command bug" in reason
    assert "the safe action itself failed" in caplog.text
    assert service.counters.handler_errors == 1
    assert service.state == "failed" and service.failure == reason
    assert last_status(fake, service).state == "failed"
    assert later == []


def test_a_critical_timer_that_raises_fails_the_service(fake: FakeSession) -> None:
    service = make()
    actions = SafeActions()
    service.on_failure(actions.record)
    service.every(0.01, divide_by_zero, critical=True)
    assert Runner(service).start().join() == EXIT_FAILED
    assert "ZeroDivisionError" in actions.calls[0][1]


def test_a_critical_alive_watcher_that_raises_fails_the_service(fake: FakeSession) -> None:
    service = make()
    actions = SafeActions()
    service.on_failure(actions.record)

    def watcher(name: str, alive: bool) -> None:
        raise RuntimeError(f"{name} gone")

    service.watch_alive(watcher, "behavior", critical=True)
    runner = Runner(service).start()
    fake.token(service.keys.alive("behavior"), service.keys.alive("behavior"), alive=False)
    assert runner.join() == EXIT_FAILED
    assert "behavior gone" in actions.calls[0][1]


def test_critical_samples_are_handled_before_queued_sensor_traffic(fake: FakeSession) -> None:
    service = make()
    order: list[str] = []
    service.subscribe(
        service.keys.chest_sample, ChestSample, lambda m, _k: order.append(f"sample{m.seq}")
    )
    service.subscribe(
        service.keys.arms_command, ArmCommand, lambda m, _k: order.append(m.id), critical=True
    )

    def flood() -> None:  # on the worker, before its loop: everything is queued at once
        for seq in range(50):
            fake.deliver(service.keys.chest_sample, sample(seq))
        fake.deliver(service.keys.arms_command, command("stop"))

    service.on_start(flood)
    with running(service):
        wait_until(lambda: len(order) == 51, timeout=5)
    assert order[0] == "stop"


def test_the_inbox_refuses_what_does_not_fit_and_gives_priority_first() -> None:
    inbox = Inbox(2, priority_size=1)
    assert inbox.put(("n", 1), priority=False) and inbox.put(("n", 2), priority=False)
    assert not inbox.put(("n", 3), priority=False)  # drop-newest: the queued ones stay
    assert inbox.put(("p", 1), priority=True)
    assert not inbox.put(("p", 2), priority=True)
    got = [inbox.get(timeout=0.0) for _ in range(4)]
    assert got == [("p", 1), ("n", 1), ("n", 2), None]


def test_an_empty_inbox_waits_at_most_its_timeout_and_wakes_early() -> None:
    inbox = Inbox(1)
    started = time.monotonic()
    assert inbox.get(timeout=0.05) is None
    assert 0.04 <= time.monotonic() - started < 2.0
    waker = threading.Timer(0.05, inbox.wake)
    waker.start()
    started = time.monotonic()
    assert inbox.get(timeout=30.0) is None  # woken, not timed out
    assert time.monotonic() - started < 10.0
    waker.join()


def test_a_full_inbox_counts_what_it_drops_and_never_drops_a_critical_sample(
    fake: FakeSession, caplog: pytest.LogCaptureFixture
) -> None:
    """What the full inbox refuses is counted in the status, and logged; the queued samples
    and the critical command are handled, and the service goes on."""
    settings = ServiceSettings(runtime=RuntimeSettings(inbox=4, status_period_s=0.05))
    service = Service("probe", settings)
    samples: list[int] = []
    commands: list[str] = []
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: samples.append(m.seq))
    service.subscribe(
        service.keys.arms_command, ArmCommand, lambda m, _k: commands.append(m.id), critical=True
    )

    def flood() -> None:  # on the worker, before its loop: nothing is taken out meanwhile
        for seq in range(10):
            fake.deliver(service.keys.chest_sample, sample(seq))
        fake.deliver(service.keys.arms_command, command("stop"))

    service.on_start(flood)
    with caplog.at_level(logging.WARNING), running(service) as runner:
        wait_until(lambda: last_status(fake, service).dropped_overflow == 6, timeout=5)
        wait_until(lambda: len(samples) == 4, timeout=5)
        assert service.failure is None
        service.stop()
        assert runner.join() == 0
    assert commands == ["stop"] and samples == [0, 1, 2, 3]
    assert service.counters.dropped_overflow == 6
    assert service.counters.received == 5  # what was refused never reached the worker
    assert "inbox full: 1 messages dropped so far" in caplog.text
    assert "inbox full: 10 messages dropped" not in caplog.text


def test_a_priority_inbox_overflow_fails_the_service(fake: FakeSession) -> None:
    service = make()
    actions = SafeActions()
    service.on_failure(actions.record)
    service.subscribe(service.keys.arms_command, ArmCommand, lambda m, _k: None, critical=True)

    def flood() -> None:
        for _ in range(PRIORITY_INBOX + 1):
            fake.deliver(service.keys.arms_command, command("c"))

    service.on_start(flood)
    assert Runner(service).start().join() == EXIT_FAILED
    assert actions.calls == [(actions.calls[0][0], "priority inbox overflow")]
    assert service.counters.dropped_overflow == 1


def test_a_thread_that_raises_fails_the_service_on_the_worker(fake: FakeSession) -> None:
    service = make()
    actions = SafeActions()
    service.on_failure(actions.record)

    def hardware(stop: threading.Event) -> None:
        stop.wait(0.05)
        raise OSError("serial port gone")

    service.thread(hardware, name="serial")
    runner = Runner(service).start()
    assert runner.join() == EXIT_FAILED
    assert actions.calls == [
        (runner.thread.name, "thread serial failed: OSError: serial port gone")
    ]


def test_a_thread_that_dies_while_the_service_stops_still_fails_it(fake: FakeSession) -> None:
    service = make()
    actions = SafeActions()
    service.on_failure(actions.record)

    def hardware(stop: threading.Event) -> None:
        stop.wait()
        raise OSError("port closed badly")

    service.thread(hardware, name="serial")
    runner = Runner(service).start()
    service.stop()
    assert runner.join() == EXIT_FAILED
    assert actions.calls == [
        (runner.thread.name, "thread serial failed: OSError: port closed badly")
    ]
    assert service.state == "failed"


@pytest.mark.parametrize("exc", [SystemExit(3), KeyboardInterrupt()], ids=["exit", "interrupt"])
def test_a_thread_ended_by_any_exception_fails_the_service(
    fake: FakeSession, exc: BaseException
) -> None:
    service = make()
    actions = SafeActions()
    service.on_failure(actions.record)

    def hardware(stop: threading.Event) -> None:
        raise exc

    service.thread(hardware, name="control")
    assert Runner(service).start().join() == EXIT_FAILED
    assert actions.calls[0][1].startswith(f"thread control failed: {type(exc).__name__}")


def test_a_failure_runs_the_safe_actions_once_and_nothing_after(fake: FakeSession) -> None:
    """A critical timer failing again, and a thread failing too, after the first failure:
    the safe actions ran once, with the first reason; no handler runs after it."""
    service = make()
    actions = SafeActions()
    service.on_failure(actions.record)
    handled: list[int] = []
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: handled.append(m.seq))

    def on_command(cmd: ArmCommand, _key: str) -> None:
        raise RuntimeError(f"bug {cmd.id}")

    service.subscribe(service.keys.arms_command, ArmCommand, on_command, critical=True)

    def flood() -> None:
        fake.deliver(service.keys.arms_command, command("first"))
        fake.deliver(service.keys.arms_command, command("second"))
        fake.deliver(service.keys.chest_sample, sample(1))

    def late(stop: threading.Event) -> None:
        stop.wait()
        divide_by_zero()

    service.on_start(flood)
    service.thread(late, name="late")
    assert Runner(service).start().join() == EXIT_FAILED
    assert len(actions.calls) == 1 and "RuntimeError: bug first" in actions.calls[0][1]
    assert handled == [] and service.counters.handler_errors == 1


def test_a_thread_that_returns_is_not_a_failure(fake: FakeSession) -> None:
    service = make()
    service.thread(lambda stop: None, name="done")
    with running(service) as runner:
        time.sleep(0.2)
        assert service.failure is None
        service.stop()
        assert runner.join() == 0


def test_an_exception_escaping_the_worker_fails_the_service(
    fake: FakeSession, monkeypatch: pytest.MonkeyPatch
) -> None:
    service = make()
    actions = SafeActions()
    service.on_failure(actions.record)
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: None)

    def broken(item: tuple[Any, ...]) -> None:
        raise MemoryError("worker bug")

    monkeypatch.setattr(service._dispatch, "handle", broken)
    runner = Runner(service).start()
    fake.deliver(service.keys.chest_sample, sample(1))
    assert runner.join() == EXIT_FAILED
    assert "worker failed: MemoryError: worker bug" in actions.calls[0][1]


def test_critical_publishers_are_declared_with_command_qos(fake: FakeSession) -> None:
    service = make()
    service.publisher(service.keys.arms_command, ArmCommand, critical=True)
    service.publisher(service.keys.chest_sample, ChestSample)
    with running(service):
        pass
    assert fake.publishers[service.keys.arms_command].qos == {
        "congestion_control": zenoh.CongestionControl.BLOCK,
        "priority": zenoh.Priority.INTERACTIVE_HIGH,
        "express": True,
        "reliability": zenoh.Reliability.RELIABLE,
    }
    assert fake.publishers[service.keys.chest_sample].qos == {}
    assert fake.publishers[service.keys.arms_command].encoding == wire_encoding(ArmCommand)
    assert fake.publishers[service.keys.chest_sample].encoding == wire_encoding(ChestSample)


# fault injection -----------------------------------------------------------------------------
@pytest.fixture
def saved_signals() -> Iterator[None]:
    sigs = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2)
    saved = {sig: signal.getsignal(sig) for sig in sigs}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


def run_in_main_thread(service: Service, then: Callable[[], None]) -> int:
    """Run the service here (signals need the main thread); ``then`` drives it from a thread."""
    errors: list[BaseException] = []

    def drive() -> None:
        try:
            wait_until(lambda: service.state == "running", timeout=5)
            then()
        except BaseException as exc:
            errors.append(exc)
            service.stop()

    driver = threading.Thread(target=drive, daemon=True)
    driver.start()
    code = service.run(install_signals=True)
    driver.join(5)
    if errors:
        raise errors[0]
    return code


def test_without_the_variable_the_fault_signals_are_untouched(
    fake: FakeSession, saved_signals: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(runtime.FAULT_INJECTION_ENV, raising=False)
    before = signal.getsignal(signal.SIGUSR1), signal.getsignal(signal.SIGUSR2)
    service = make()
    assert run_in_main_thread(service, service.stop) == 0
    assert (signal.getsignal(signal.SIGUSR1), signal.getsignal(signal.SIGUSR2)) == before
    service.failpoint("anywhere")


def test_sigusr1_makes_handlers_raise_but_not_the_status_timer(
    fake: FakeSession,
    saved_signals: None,
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
) -> None:
    monkeypatch.setenv(runtime.FAULT_INJECTION_ENV, "1")
    service = make()
    actions = SafeActions()
    service.on_failure(actions.record)
    got: list[int] = []
    service.subscribe(service.keys.chest_sample, ChestSample, lambda m, _k: got.append(m.seq))
    service.subscribe(service.keys.arms_command, ArmCommand, lambda m, _k: None, critical=True)

    def then() -> None:
        fake.deliver(service.keys.chest_sample, sample(1))
        wait_until(lambda: got == [1], timeout=5)
        os.kill(os.getpid(), signal.SIGUSR1)
        wait_until(lambda: service._faults.handlers, timeout=5)
        fake.deliver(service.keys.chest_sample, sample(2))
        wait_until(lambda: service.counters.handler_errors == 1, timeout=5)
        published = len(fake.statuses(service))
        wait_until(lambda: len(fake.statuses(service)) > published + 2, timeout=5)
        fake.deliver(service.keys.arms_command, command("c"))

    with caplog.at_level(logging.WARNING):
        assert run_in_main_thread(service, then) == EXIT_FAILED
    assert got == [1]
    assert "RuntimeError: injected fault" in actions.calls[0][1]
    assert "fault injection enabled" in caplog.text


def test_sigusr2_arms_the_failpoints(
    fake: FakeSession, saved_signals: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(runtime.FAULT_INJECTION_ENV, "1")
    service = make()
    actions = SafeActions()
    service.on_failure(actions.record)

    def control(stop: threading.Event) -> None:
        while not stop.wait(0.005):
            service.failpoint("control loop")

    service.thread(control, name="control")
    code = run_in_main_thread(service, lambda: os.kill(os.getpid(), signal.SIGUSR2))
    assert code == EXIT_FAILED
    assert actions.calls[0][1] == (
        "thread control failed: RuntimeError: injected fault at control loop"
    )
