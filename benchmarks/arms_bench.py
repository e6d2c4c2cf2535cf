"""Arm figures: control-loop jitter under load, simulator speed, lean-back → open latency.

    uv run --all-extras python -m benchmarks.arms_bench [--quick]

1. The real `huggiebot arms` process against a real `huggiebot arms-sim` process, hugging the
   simulated person while a busy process takes one core: the service's own figures of its
   100 Hz loop period (|period - 10 ms|, p50 and p99), read from its status.
2. The simulator alone (two arms + torso, contacts) on one core, driven by the controller
   in-process: simulated seconds per wall second, and the same with the controller included.
3. Torque threshold crossing → opening command, over the bus: from the sim's first
   JointFeedback reading above 20 Nm (its timestamp) to the first JointCommand that moves every
   involved joint outward and to the `released` event. Both processes stamp wall time on
   one machine.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._common import begin, bench_parser, pct
from common.keys import Keys
from common.messages import (
    ArmCommand,
    ArmEvent,
    ArmState,
    Heartbeat,
    JointCommand,
    JointFeedback,
    ServiceStatus,
    SimPerson,
)
from services.arms.core import Feedback
from services.arms.poses import INWARD
from services.arms.settings import ArmsSettings
from sim.arms.torso import Torso
from sim.arms.world import ArmsWorld
from tests.helpers.arms_rig import WorldPlant
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_send import Sender
from tests.helpers.fake_arms import Rig
from tests.helpers.procs import free_port, processes, wait_until

KEYS = Keys("huggie")
BURNER = "import time\nend = time.monotonic() + {s}\nwhile time.monotonic() < end: pass\n"


class TimedPlant:
    """The simulated arms as the controller sees them, timing only the simulator's share."""

    def __init__(self, world: ArmsWorld) -> None:
        self.plant = WorldPlant(world)
        self.spent_s = 0.0

    def feedback(self) -> Feedback:
        t = time.perf_counter()
        out = self.plant.feedback()
        self.spent_s += time.perf_counter() - t
        return out

    def move(self, velocities: np.ndarray) -> None:
        t = time.perf_counter()
        self.plant.move(velocities)
        self.spent_s += time.perf_counter() - t


def simulator_speed(hugs: int) -> tuple[float, float]:
    """(simulator alone, simulator + controller) as multiples of real time: whole hugs of
    torsos from small to large (invite, close, a pat, release, back to rest)."""
    world_s = total_s = simulated = 0.0
    for i in range(hugs):
        world = ArmsWorld(Torso(0.7 + 0.3 * (i % 3), 1.66))
        plant = TimedPlant(world)
        start = time.perf_counter()
        rig = Rig(arms=plant)
        rig.embrace(height_m=1.66)
        rig.send("gesture", "g", gesture="pat")
        rig.run(3.0)
        rig.send("release", "r")
        rig.run_until("at_rest", 20)
        total_s += time.perf_counter() - start
        world_s += plant.spent_s
        simulated += world.time_s
    return simulated / world_s, simulated / total_s


class Stand:
    """What the behavior service and the simulated person would send."""

    def __init__(self, port: int) -> None:
        self.tx = Sender(port)
        self.seq = 0

    def command(self, kind: str, cmd_id: str, **params: float | str | None) -> None:
        self.seq += 1
        msg = ArmCommand(
            seq=self.seq, t=time.time(), sender="behavior", id=cmd_id, kind=kind, params=params
        )
        self.tx.put(KEYS.arms_command, msg)

    def heartbeat(self) -> None:
        self.seq += 1
        self.tx.put(
            KEYS.heartbeat("behavior"),
            Heartbeat(seq=self.seq, t=time.time(), service="behavior", handled=self.seq),
        )

    def person(self, lean_n: float) -> None:
        self.seq += 1
        self.tx.put(
            KEYS.sim_person,
            SimPerson(
                seq=self.seq,
                t=time.time(),
                present=True,
                girth_m=1.0,
                height_m=1.70,
                gap_m=0.0,
                lean_n=lean_n,
            ),
        )


def either_arm(key: str) -> str:
    return key.replace("/left/", "/*/")


def opens(command: JointCommand) -> bool:
    """Every involved joint of this arm is commanded outward."""
    arm = 0 if command.arm == "left" else 1
    return bool((command.velocities_dps[1:3] * -INWARD[arm, 1:3] > 0).all())


def wait_event(
    events: Probe[ArmEvent], kind: str, cmd_id: str, stand: Stand, timeout: float
) -> ArmEvent:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        stand.heartbeat()
        for e in events.snapshot():
            if e.kind == kind and e.command_id == cmd_id:
                return e
        time.sleep(0.1)
    seen = [(e.kind, e.command_id, e.detail) for e in events.snapshot()]
    raise TimeoutError(f"no {kind} for {cmd_id} within {timeout} s; events: {seen}")


def bus_figures(trials: int) -> tuple[dict[str, object], list[float], list[float]]:
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("HUGGIEBOT_")}
    env.update(HUGGIEBOT_PORT=str(port), HUGGIEBOT_MULTICAST="false", PYTHONUNBUFFERED="1")
    to_command: list[float] = []
    to_event: list[float] = []
    release = ArmsSettings().release_nm
    with tempfile.TemporaryDirectory() as tmp, processes(Path(tmp), env) as procs:
        procs.huggiebot("arms-sim", "--girth", "1.0", "--height", "1.70", name="arms-sim")
        procs.huggiebot("arms", name="arms")
        burner = subprocess.Popen([sys.executable, "-c", BURNER.format(s=30 + 15 * trials)])
        stand = Stand(port)
        try:
            with (
                Probe(port, KEYS.arms_event, ArmEvent) as events,
                Probe(port, KEYS.status("arms"), ServiceStatus) as status,
                Probe(port, either_arm(KEYS.driver_feedback("left")), JointFeedback) as feedback,
                Probe(port, either_arm(KEYS.driver_command("left")), JointCommand) as commands,
                Probe(port, KEYS.arms_state, ArmState) as states,
            ):
                wait_until(
                    lambda: status.snapshot() and status.snapshot()[-1].detail["feedback"], 30
                )
                for trial in range(trials):
                    stand.person(0.0)
                    stand.command("invite", f"i{trial}")
                    wait_event(events, "invite_reached", f"i{trial}", stand, 30)
                    stand.command("embrace", f"e{trial}", height_m=1.70)
                    wait_event(events, "closed", f"e{trial}", stand, 30)
                    time.sleep(0.5)
                    mark = time.time()
                    stand.person(300.0)
                    released = wait_event(events, "released", f"e{trial}", stand, 5)
                    time.sleep(0.3)
                    over = [
                        m
                        for m in feedback.snapshot()
                        if m.t > mark and np.abs(m.torques_nm).max() > release
                    ]
                    if not over:
                        continue
                    crossing = over[0].t
                    outward = [c for c in commands.snapshot() if c.t > crossing and opens(c)]
                    if outward:
                        to_command.append(outward[0].t - crossing)
                    to_event.append(released.t - crossing)
                    stand.person(0.0)
                    stand.command("rest", f"r{trial}")
                    wait_event(events, "at_rest", f"r{trial}", stand, 30)
                detail: dict[str, object] = dict(status.snapshot()[-1].detail)
                span = states.arrivals[-1] - states.arrivals[0] if states.arrivals else 0.0
                if span > 0:
                    detail["state_rate_hz"] = round((len(states.arrivals) - 1) / span, 1)
        finally:
            burner.kill()
            burner.wait(timeout=5)
            stand.tx.close()
    return detail, to_command, to_event


def main() -> None:
    args = begin(bench_parser(__doc__))
    alone, with_controller = simulator_speed(1 if args.quick else 3)
    print(
        f"simulator (two arms + torso, hugging): {alone:.1f}x real time on one core "
        f"({with_controller:.1f}x with the controller in the loop) (target >= 3x)"
    )
    detail, to_command, to_event = bus_figures(1 if args.quick else 3)
    print(
        "control loop at 100 Hz with one core kept busy, |period - 10 ms|: "
        f"p50 {detail.get('loop_jitter_p50_ms')} ms, p99 {detail.get('loop_jitter_p99_ms')} ms, "
        f"overruns {detail.get('loop_overruns')} (target p99 <= 2 ms)"
    )
    print(f"ArmState received on the bus: {detail.get('state_rate_hz')} Hz (target 100 Hz)")
    if to_command:
        print(
            "torque reading over 20 Nm -> opening JointCommand: "
            f"median {pct(to_command, 50) * 1e3:.1f} ms, max {max(to_command) * 1e3:.1f} ms; "
            f"-> released event: max {max(to_event) * 1e3:.1f} ms over {len(to_command)} "
            "lean-backs (target <= 20 ms)"
        )
    else:
        print("torque reading over 20 Nm -> opening JointCommand: no lean-back measured")


if __name__ == "__main__":
    main()
