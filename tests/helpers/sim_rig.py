"""The whole simulated robot under fault injection, watched from the bus.

``SimRig`` runs ``huggiebot sim --quick --no-camera`` with ``HUGGIEBOT_FAULT_INJECTION=1``
(SIGUSR1 makes a service's handlers raise, SIGUSR2 its threads' failpoints) and watches
``sim/truth``: the arm simulator's contacts (50 Hz) and the visitor (when they are hugged, when
they want out). The time a person stays held is read from the simulator's contact forces, not
from any service's own report: "free" is the first moment after which no arm link touches the
torso for ``FREE_HOLD_S``. No depth frames are rendered: its ``vision`` child is vision's stand-in
(sim/camera/stand_in.py), a real process under vision's name that behavior waits for and
loses as it does vision, at a fraction of the CPU (benchmarks/sim_cpu.py).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from common.keys import Keys
from common.messages import ArmCommand, ArmEvent, ServiceStatus, SimTruth
from sim.arms.service import read_contacts
from sim.robot_processes import CONTACTS_FILE
from tests.helpers.bus_probe import Probe
from tests.helpers.bus_send import Sender, behavior_command
from tests.helpers.procs import HUGGIEBOT, Proc, Procs, loopback_env, wait_until

KEYS = Keys("huggie")
FREE_HOLD_S = 0.3
"""No touch for this long counts as free (a single contact-free reading may be a bounce)."""


@dataclass
class Outcome:
    case: str
    free_s: float
    """From the fault (or the visitor's wish to leave) to no arm touching them, s."""
    since: str
    """'fault' or 'wish': what free_s is measured from."""
    visitor: int
    next_hugged_s: float | None = None
    """From free to the next visitor's arms closing, s."""
    notes: dict[str, Any] = field(default_factory=dict)


class WorldWatch:
    """The simulated world seen from the bus: who is there, and whether an arm touches them.

    ``tail`` gives the log text to show when a wait fails (the launcher's, or the containers').
    """

    def __init__(self, truth: Probe[SimTruth], tail: Callable[[], str]) -> None:
        self.truth = truth
        self.tail = tail
        self.last_visitor = 0

    # what the world says ----------------------------------------------------------------
    def visitor(self) -> dict[str, Any]:
        for msg in reversed(self.truth.snapshot()):
            if msg.label == "visitor":
                return dict(msg.fields)
        return {}

    def arms_truth(self, after_t: float) -> list[SimTruth]:
        return [m for m in self.truth.snapshot() if m.label == "arms" and m.t > after_t]

    # waiting ------------------------------------------------------------------------------
    def wait_hugged(self, timeout: float = 90.0) -> int:
        """Wait for a visitor after the last one to be held: their stage is hugging and an arm
        touches them. Returns their number."""

        def held() -> int | None:
            v = self.visitor()
            number = int(v.get("visitor") or 0)
            if number <= self.last_visitor or v.get("stage") != "hugging":
                return None
            recent = self.arms_truth(time.time() - 0.2)
            if not any(int(m.fields.get("touches") or 0) > 0 for m in recent):
                return None
            return number

        try:
            number = int(wait_until(held, timeout))
        except AssertionError:
            raise AssertionError(
                f"no new visitor hugged within {timeout} s; world says {self.visitor()}\n"
                f"{self.tail()[-4000:]}"
            ) from None
        self.last_visitor = number
        return number

    def wait_free(self, since_t: float, timeout: float = 20.0) -> float:
        """Seconds from ``since_t`` (Unix time) to the first moment no arm touches the person
        for ``FREE_HOLD_S``, from the simulator's contacts (``free_since``)."""
        try:
            return float(wait_until(lambda: self.free_since(since_t), timeout))
        except AssertionError:
            raise AssertionError(
                f"the person was still held {timeout} s after {since_t:.2f}; "
                f"world says {self.visitor()}\n{self.tail()[-4000:]}"
            ) from None

    def free_since(self, since_t: float) -> float | None:
        """``wait_free``'s answer so far, from the contacts in arms-sim's truth on the bus."""
        run_start: float | None = None
        for msg in self.arms_truth(since_t):
            touching = int(msg.fields.get("touches") or 0) > 0
            if touching:
                run_start = None
            elif run_start is None:
                run_start = msg.t
            elif msg.t - run_start >= FREE_HOLD_S:
                return max(0.0, run_start - since_t)
        return None

    def wait_wish(self, timeout: float = 60.0) -> float:
        """The visitor's wish to leave (Unix time), once the world has said it."""
        wish = wait_until(lambda: self.visitor().get("wish_t"), timeout)
        remaining = float(wish) - time.time()
        if remaining > 0:
            time.sleep(min(remaining, timeout))
        return float(wish)


def free_in_contacts(changes: list[tuple[float, bool]], since_t: float, now: float) -> float | None:
    """Seconds from ``since_t`` to the first moment no arm touched the person for
    ``FREE_HOLD_S``, from arms-sim's own contact file (its (time, touching) changes), or None."""
    touching = True
    for t, state in changes:
        if t <= since_t:
            touching = state
    moments = [(since_t, touching)] + [(t, s) for t, s in changes if t > since_t]
    for i, (t, state) in enumerate(moments):
        if state:
            continue
        until = moments[i + 1][0] if i + 1 < len(moments) else now
        if until - t >= FREE_HOLD_S:
            return max(0.0, t - since_t)
    return None


class SimRig(WorldWatch):
    """``huggiebot sim --quick --no-camera`` with fault injection; ``args`` adds options
    (``--secure``). Times to free are read from arms-sim's own contact file in the run folder,
    so they are measured even when the bus is down."""

    def __init__(
        self, procs: Procs, port: int, model: Path, seed: int = 1, args: tuple[str, ...] = ()
    ) -> None:
        self.port = port
        self.runs = procs.workdir / f"runs-{port}"
        self.events: Probe[ArmEvent] = Probe(port, KEYS.arms_event, ArmEvent)
        self.status: Probe[ServiceStatus] = Probe(port, KEYS.status("*"), ServiceStatus)
        self.tx = Sender(port)
        self.sim: Proc = procs.huggiebot(
            "sim",
            "--quick",
            "--no-camera",
            "--seed",
            str(seed),
            "--model",
            str(model),
            "--summary-every",
            "5",
            "--no-face",
            "--runs-dir",
            str(self.runs),
            *args,
            name="sim",
            env={"HUGGIEBOT_FAULT_INJECTION": "1"},
        )
        super().__init__(Probe(port, KEYS.sim_truth, SimTruth), self.sim.stderr)

    def contacts_file(self) -> Path:
        found = re.findall(r"run folder: (\S+)", self.sim.stderr())
        assert found, f"the sim named no run folder:\n{self.sim.stderr()[-2000:]}"
        return Path(found[0]) / CONTACTS_FILE

    def free_since(self, since_t: float) -> float | None:
        """From arms-sim's own contact file, which needs no bus."""
        return free_in_contacts(read_contacts(self.contacts_file()), since_t, time.time())

    def close(self) -> None:
        for probe in (self.truth, self.events, self.status):
            probe.close()
        self.tx.close()

    def pid(self, child: str) -> int:
        found = re.findall(rf"started {re.escape(child)} \(pid (\d+)\)", self.sim.stderr())
        assert found, f"{child} never started:\n{self.sim.stderr()[-3000:]}"
        return int(found[-1])

    def restarts(self, child: str) -> int:
        return len(re.findall(rf"started {re.escape(child)} \(pid", self.sim.stderr())) - 1

    # faults -------------------------------------------------------------------------------
    def signal(self, child: str, sig: int) -> float:
        at = time.time()
        os.kill(self.pid(child), sig)
        return at

    def freeze(self, child: str, seconds: float) -> float:
        """SIGSTOP for ``seconds`` (less than the 3 s lease: its token stays), then SIGCONT."""
        pid = self.pid(child)
        at = time.time()
        os.kill(pid, signal.SIGSTOP)
        try:
            time.sleep(seconds)
        finally:
            os.kill(pid, signal.SIGCONT)
        return at

    def command(self, kind: str, **params: float | str | None) -> float:
        at = time.time()
        self.tx.put(KEYS.arms_command, behavior_command(kind, f"test-{kind}-{int(at)}", **params))
        return at

    def operator_estop(self) -> float:
        """An operator's e-stop on arms/operator, as the console sends it."""
        at = time.time()
        stop = behavior_command("estop", f"test-estop-{int(at)}").to_dict()
        self.tx.put(KEYS.arms_operator, ArmCommand(**{**stop, "sender": "console"}))
        return at

    def operator(self, action: str) -> subprocess.CompletedProcess[str]:
        """``huggiebot operator ACTION``, the operator's own command, on this robot's bus."""
        return subprocess.run(
            [*HUGGIEBOT, "operator", action, "--timeout", "10"],
            env=loopback_env(self.port),
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )

    def arms_phase(self) -> str:
        latest = [m for m in self.status.snapshot() if m.service == "arms"]
        return str(latest[-1].detail.get("phase")) if latest else "unknown"
