"""A real `huggiebot arms` process driving a real `huggiebot arms-sim` process over the bus."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator

import pytest

from common.keys import Keys
from common.messages import ArmEvent, ArmState, Heartbeat, SimPerson, SimTruth
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_send import Sender, behavior_command
from tests.helpers.procs import Procs, wait_until

# the arms' 100 Hz loop and MuJoCo in real time: run alone (scripts/check), like the robots
pytestmark = [pytest.mark.service, pytest.mark.realtime]
KEYS = Keys("huggie")


class Behavior:
    """Stands in for the behavior service: its liveliness token, its heartbeat, and the
    commands it sends."""

    def __init__(self, tx: Sender) -> None:
        self.tx = tx
        self.token = tx.token(KEYS.alive("behavior"))
        self.handled = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._beat, daemon=True)
        self.thread.start()

    def _beat(self) -> None:
        while not self.stop.wait(0.1):
            self.handled += 1
            self.tx.put(
                KEYS.heartbeat("behavior"),
                Heartbeat(
                    seq=self.tx.next_seq(), t=time.time(), service="behavior", handled=self.handled
                ),
            )

    def send(self, kind: str, cmd_id: str, **params: float | str | None) -> None:
        self.tx.put(KEYS.arms_command, behavior_command(kind, cmd_id, **params))

    def vanish(self) -> None:
        self.stop.set()
        self.token.undeclare()


@pytest.fixture
def behavior(bus_port: int) -> Iterator[Behavior]:
    with Sender(bus_port) as tx:
        stand_in = Behavior(tx)
        yield stand_in
        stand_in.stop.set()


MOVE_S = 30.0
"""A whole movement (rest → invitation, closing, back to rest) takes a few seconds of simulated
time; on a loaded 2-core machine MuJoCo falls behind the wall clock, so the waits are generous.
How fast the arms move is measured in benchmarks/arms_bench.py, never here."""


def event(probe: Probe[ArmEvent], kind: str, cmd_id: str, timeout: float) -> ArmEvent:
    def found() -> ArmEvent | None:
        return next(
            (e for e in probe.snapshot() if e.kind == kind and e.command_id == cmd_id), None
        )

    got: ArmEvent = wait_until(found, timeout)
    return got


def test_the_arms_service_hugs_the_simulated_person_over_the_bus(
    procs: Procs, bus_port: int, behavior: Behavior
) -> None:
    with (
        Probe(bus_port, KEYS.arms_event, ArmEvent) as events,
        Probe(bus_port, KEYS.arms_state, ArmState) as states,
        Probe(bus_port, KEYS.sim_truth, SimTruth) as truth,
        Sender(bus_port) as world,
    ):
        sim = procs.huggiebot("arms-sim", "--girth", "1.0", "--height", "1.70", name="arms-sim")
        arms = procs.huggiebot("arms", name="arms", env={"HUGGIEBOT_ARMS_WATCHDOG_S": "2"})
        sim.wait_for_output("simulated JACO arms ready", timeout=20)
        wait_until(lambda: states.snapshot() and states.snapshot()[-1].phase == "rest", 20)
        before = len(states.snapshot())
        wait_until(lambda: len(states.snapshot()) >= before + 50, 10)  # the state keeps coming
        seqs = [m.seq for m in states.snapshot()]
        assert seqs == sorted(set(seqs))  # in order, none twice (its rate: arms_bench.py)

        behavior.send("invite", "i1")
        event(events, "invite_reached", "i1", timeout=MOVE_S)
        behavior.send("embrace", "e1", height_m=1.70)
        closed = event(events, "closed", "e1", timeout=MOVE_S)
        assert all(v for k, v in closed.detail.items() if k.endswith("_stopped"))
        assert states.snapshot()[-1].phase == "embraced"
        touch = wait_until(lambda: [m for m in truth.snapshot()[-3:] if m.fields["touches"]], 5)
        assert 0 < float(touch[-1].fields["max_depth_m"] or 0) < 0.05

        behavior.send("gesture", "g1", gesture="hug")
        refused = event(events, "refused", "g1", timeout=2)
        assert "unknown gesture" in str(refused.detail["reason"])
        behavior.send("gesture", "g2", gesture="rub")
        event(events, "gesture_started", "g2", timeout=2)
        finished = event(events, "gesture_finished", "g2", timeout=4)
        assert finished.detail["duration_s"] == pytest.approx(2.0, abs=0.1)

        lean = SimPerson(
            seq=1, t=time.time(), present=True, girth_m=1.0, height_m=1.70, gap_m=0.0, lean_n=300
        )
        world.put(KEYS.sim_person, lean)
        released = event(events, "released", "e1", timeout=3)
        assert released.detail["reason"] == "torque"
        assert float(released.detail["torque_nm"] or 0) > 20.0

        # hug again, then the behavior service vanishes: the watchdog lets go
        world.put(KEYS.sim_person, SimPerson(**{**lean.to_dict(), "seq": 2, "lean_n": 0.0}))
        behavior.send("invite", "i-early")  # refused while letting go: nobody is re-invited
        assert "wait until the arms are open" in str(
            event(events, "refused", "i-early", timeout=2).detail["reason"]
        )
        event(events, "at_rest", "e1", timeout=MOVE_S)
        behavior.send("invite", "i2")
        event(events, "invite_reached", "i2", timeout=MOVE_S)
        behavior.send("embrace", "e2", height_m=1.70)
        event(events, "closed", "e2", timeout=MOVE_S)
        behavior.vanish()
        gone = event(events, "released", "e2", timeout=3)
        assert gone.detail["reason"] == "watchdog"
        wait_until(lambda: states.snapshot()[-1].phase == "releasing", 1)

        assert events.invalid == 0 and states.invalid == 0
        arms.signal(signal.SIGTERM)
        assert arms.wait(timeout=5) == 0
        assert "Traceback" not in arms.stderr() + sim.stderr()
