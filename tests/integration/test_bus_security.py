"""The secure bus over a real router on loopback: mutual TLS, the access table, and the arms'
own checks on who commands them."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np
import pytest
import zenoh

from common import access, certs
from common.bus import BusUnavailableError, open_session
from common.config import BusSettings
from common.keys import Keys
from common.messages import ArmCommand, ArmEvent, Heartbeat, JointCommand, Message
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_ready import send_until
from tests.helpers.bus_send import Sender
from tests.helpers.procs import Proc, Procs, free_port, loopback_env, processes, wait_until

pytestmark = pytest.mark.service
KEYS = Keys("huggie")
M = TypeVar("M", bound=Message)
QUIET_S = 1.5
"""How long a message that the router drops is given to show up anyway."""


@dataclass(frozen=True)
class SecureBus:
    port: int
    folder: Path
    router: Proc

    def settings(self, **changes: object) -> BusSettings:
        base: dict[str, object] = {
            "port": self.port,
            "mode": "client",
            "certs": self.folder,
            "no_router": "exit",
            "retry_s": 3.0,
        }
        return BusSettings(**{**base, **changes})  # type: ignore[arg-type]

    def sender(self, identity: str) -> Sender:
        return Sender(self.port, self.settings(), identity)

    def start_arms(self, procs: Procs) -> Proc:
        """The real arms service, a client of the secure router with the arms' certificate."""
        env = {"HUGGIEBOT_CERTS": str(self.folder), "HUGGIEBOT_MODE": "client"}
        arms = procs.huggiebot("arms", name="arms", env=env)
        arms.wait_for_output("bus open: client mode.*mutual TLS as arms", timeout=20)
        return arms

    def probe(self, key: str, msg_type: type[M], identity: str) -> Probe[M]:
        return Probe(self.port, key, msg_type, self.settings(), identity)


@pytest.fixture(scope="module")
def secure(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SecureBus]:
    """One certificate folder and one router for the module: each test's own processes and
    sessions come and go on it (the arms are started anew by each test that needs them)."""
    workdir = tmp_path_factory.mktemp("secure-bus")
    folder = workdir / "certs"
    certs.make_folder(folder, access.IDENTITIES)
    port = free_port()
    with processes(workdir, loopback_env(port)) as procs:
        router = procs.huggiebot("router", name="router", env={"HUGGIEBOT_CERTS": str(folder)})
        router.wait_for_output("access control: deny by default", timeout=15)
        yield SecureBus(port, folder, router)


@pytest.fixture
def bus_port(secure: SecureBus) -> int:
    """Each test's processes (the ``procs`` fixture) are clients of the module's router."""
    return secure.port


def command(sender: str, seq: int, kind: str = "invite", age_s: float = 0.0) -> ArmCommand:
    return ArmCommand(
        seq=seq, t=time.time() - age_s, sender=sender, id=f"c{seq}", kind=kind, params={}
    )


def heard_invites(behavior: Sender, events: Probe[ArmEvent]) -> list[ArmCommand]:
    """Invitations, each a new number, sent until the arms' answer to one is heard, then until
    the answer to the last: every later event answers a later command."""
    base = int(time.time() * 1e6)
    sent: list[ArmCommand] = []

    def invite(n: int) -> None:
        sent.append(command("behavior", base + n))
        behavior.put(KEYS.arms_command, sent[-1])

    send_until(invite, events.snapshot, timeout=10)
    wait_until(lambda: [e for e in events.snapshot() if e.command_id == sent[-1].id], 5)
    return sent


def _open_with_tls(port: int, tls: dict[str, str]) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([f"tls/127.0.0.1:{port}"]))
    conf.insert_json5("connect/timeout_ms", "3000")
    conf.insert_json5("scouting/multicast/enabled", "false")
    for name, value in tls.items():
        conf.insert_json5(f"transport/link/tls/{name}", json.dumps(value))
    return zenoh.open(conf)


def test_a_client_without_a_certificate_of_ours_cannot_connect(
    secure: SecureBus, tmp_path: Path
) -> None:
    ca = str(secure.folder / "ca.pem")
    with pytest.raises(zenoh.ZError):  # trusts our CA, presents no certificate
        _open_with_tls(secure.port, {"root_ca_certificate": ca})
    other = tmp_path / "other-ca"
    certs.make_folder(other, ["behavior"])  # a certificate named right, from another CA
    with pytest.raises(zenoh.ZError):
        _open_with_tls(
            secure.port,
            {
                "root_ca_certificate": ca,
                "enable_mtls": "true",
                "connect_certificate": str(other / "behavior.pem"),
                "connect_private_key": str(other / "behavior.key"),
            },
        )
    with pytest.raises(BusUnavailableError):  # plain TCP: the router listens on TLS only
        open_session(BusSettings(port=secure.port, mode="client", no_router="exit", retry_s=3))
    with secure.sender("behavior"):  # the control: our own certificate connects
        pass


def test_only_behavior_may_command_the_arms_and_only_the_arms_may_drive(
    procs: Procs, secure: SecureBus
) -> None:
    arms = secure.start_arms(procs)
    with (
        secure.probe(KEYS.arms_event, ArmEvent, "observer") as events,
        secure.probe(KEYS.driver_command("left"), JointCommand, "arms-sim") as driver,
        secure.sender("perception") as perception,
        secure.sender("behavior") as behavior,
        secure.sender("arms") as arms_cert,
    ):
        # The allowed first, sent again until heard: the listeners are then known to be
        # subscribed, so silence after the forbidden ones is the router's doing.
        invites = heard_invites(behavior, events)
        assert all(
            e.kind == "refused" and "waiting for joint feedback" in str(e.detail["reason"])
            for e in events.snapshot()
        )
        moves: list[int] = []

        def move(n: int) -> None:
            moves.append(100 + n)
            arms_cert.put(KEYS.driver_command("left"), _velocities(seq=moves[-1]))

        send_until(move, driver.snapshot, timeout=5)
        wait_until(lambda: moves[-1] in [m.seq for m in driver.snapshot()], 5)
        heard, answered = len(driver.snapshot()), len(events.snapshot())
        perception.put(KEYS.arms_command, command("behavior", invites[-1].seq + 1))
        perception.put(KEYS.driver_command("left"), _velocities(seq=1))
        time.sleep(QUIET_S)  # the test: nothing arrives
        assert len(events.snapshot()) == answered, "the arms answered a command the router drops"
        assert all(m.seq >= 100 for m in driver.snapshot()), "perception reached the driver"
        assert len(driver.snapshot()) == heard
    assert "not among" not in arms.stderr(), "the arms use a key the access table lacks"


def _velocities(seq: int) -> JointCommand:
    return JointCommand(seq=seq, t=time.time(), arm="left", velocities_dps=np.zeros(6))


def test_a_forged_heartbeat_never_reaches_the_watchdog(secure: SecureBus) -> None:
    with (
        secure.probe(KEYS.heartbeat("behavior"), Heartbeat, "arms") as watchdog,
        secure.sender("perception") as forger,
        secure.sender("behavior") as behavior,
    ):

        def beat(seq: int) -> Heartbeat:
            return Heartbeat(seq=seq, t=time.time(), service="behavior", handled=seq)

        send_until(
            lambda n: behavior.put(KEYS.heartbeat("behavior"), beat(1 + n)), watchdog.snapshot, 5
        )
        heard = len(watchdog.snapshot())
        forger.put(KEYS.heartbeat("behavior"), beat(1000))
        time.sleep(QUIET_S)  # the test: nothing arrives
        assert len(watchdog.snapshot()) == heard
        assert all(b.seq < 1000 for b in watchdog.snapshot())


def test_the_arms_refuse_replayed_and_foreign_commands_but_always_release(
    procs: Procs, secure: SecureBus
) -> None:
    arms = secure.start_arms(procs)
    with (
        secure.probe(KEYS.arms_event, ArmEvent, "observer") as events,
        secure.sender("behavior") as behavior,
    ):
        invites = heard_invites(behavior, events)
        assert all(
            "waiting for joint feedback" in str(e.detail["reason"]) for e in events.snapshot()
        )  # taken, then judged
        first, base = invites[-1], invites[-1].seq

        def answer(cmd: ArmCommand) -> ArmEvent:
            before = len(events.snapshot())
            behavior.put(KEYS.arms_command, cmd)
            found: list[ArmEvent] = wait_until(lambda: events.snapshot()[before:], 10)
            return found[0]

        cases = {
            "duplicate": first,  # a recent command replayed
            "stale": command("behavior", invites[0].seq - 5, age_s=10.0),  # an old one replayed
            "may not command": command("wizard", base + 30),
        }
        for why, cmd in cases.items():
            got = answer(cmd)
            assert got.kind == "refused" and why in str(got.detail["reason"]), (why, got)
        replayed_release = command("behavior", base + 40, kind="release")
        assert answer(replayed_release).kind in ("accepted", "released")
        again = answer(replayed_release)  # a duplicate, but a release: taken all the same
        assert again.kind in ("accepted", "released"), again
    arms.wait_for_output("release taken although duplicate", timeout=5)
    refusals = arms.stderr().count("event refused")
    seen = sum(e.kind == "refused" for e in events.snapshot())
    # each refusal is a log line: the invites' too, though the first may have gone unseen
    assert seen <= refusals <= len(cases) + len(invites), (seen, refusals, len(invites))
