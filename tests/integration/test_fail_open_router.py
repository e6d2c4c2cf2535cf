"""The router killed mid-hug on the secure bus: every message goes through it, the simulator's
contacts included, so the time to free is read from arms-sim's own contact file in the run
folder (sim/robot_processes.py, CONTACTS_FILE), written by the simulator's process.

With the router gone the arms hear neither behavior nor their driver's feedback, and the
driver hears no command: its fail-safe opens the arms after 0.3 s. The sim's supervisor then
restarts the router, and the robot hugs the next visitor.
"""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest

from sim.arms.service import read_contacts
from sim.robot_processes import CONTACTS_FILE
from tests.helpers.procs import Proc, Procs, free_port, loopback_env, processes, wait_until
from tests.helpers.sim_rig import free_in_contacts

pytestmark = pytest.mark.robot

FREE_BOUND_S = 3.0
"""As the fault suite's: "freed at once" on a loaded machine; the target, 1.5 s, and the
measured figures are in docs/arms.md."""
HELD_S = 1.0
"""The arms touch the visitor this long before the router is killed: a hug, not a brush."""


def touching_since(path: Path, after_t: float) -> float | None:
    """When the arms began touching someone, for at least HELD_S by now, after ``after_t``."""
    changes = [(t, s) for t, s in read_contacts(path) if t > after_t]
    if changes and changes[-1][1] and time.time() - changes[-1][0] >= HELD_S:
        return changes[-1][0]
    return None


def pid_of(sim: Proc, child: str) -> int:
    found = re.findall(rf"started {re.escape(child)} \(pid (\d+)\)", sim.stderr())
    assert found, f"{child} never started:\n{sim.stderr()[-3000:]}"
    return int(found[-1])


def test_a_router_killed_mid_hug_frees_the_person_and_the_robot_hugs_again(
    tmp_path: Path, gesture_model: Path
) -> None:
    port = free_port()
    runs = tmp_path / "runs"
    with processes(tmp_path, loopback_env(port)) as procs:
        sim = start(procs, gesture_model, runs)
        folder = Path(wait_until(lambda: re.findall(r"run folder: (\S+)", sim.stderr()), 60)[0])
        contacts = folder / CONTACTS_FILE
        hugged = wait_until(lambda: touching_since(contacts, 0.0), 120)
        at = time.time()
        router = pid_of(sim, "router")
        os.kill(router, signal.SIGKILL)
        free_s = wait_until(lambda: free_in_contacts(read_contacts(contacts), at, time.time()), 20)
        assert free_s <= FREE_BOUND_S, f"held {free_s:.2f} s after the router died"
        wait_until(lambda: pid_of(sim, "router") != router, 20)
        again = wait_until(lambda: touching_since(contacts, at + free_s), 150)
        assert again > hugged
        print(f"router killed: free after {free_s:.3f} s; hugged again {again - at:.1f} s later")


def start(procs: Procs, model: Path, runs: Path) -> Proc:
    return procs.huggiebot(
        "sim",
        "--secure",
        "--quick",
        "--no-camera",
        "--no-face",
        "--seed",
        "2",
        "--model",
        str(model),
        "--runs-dir",
        str(runs),
        name="sim",
    )
