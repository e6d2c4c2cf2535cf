"""``huggiebot arms-sim``: the simulated JACO arms, served on the bus as the arm driver.

Every 10 ms (wall clock) it applies the latest joint velocity command of each arm (a command
older than 50 ms counts as zero, as the JACO stops when its commands stop; with no command
for 0.3 s the driver opens the arms by itself, ``failsafe``). A command's age is taken from
its own stamp, not from when it arrived: one that is already older than 50 ms when it comes
(queued while this process or the link was frozen, sent before the controller faulted) is
dropped, counted (``stale_commands`` in the status) and logged, never run. It steps the
physics and publishes each arm's JointFeedback on driver/arms/<arm>/feedback. The person
comes from sim/person (SimPerson: torso size and place, lean-back force); a summary of the
contacts (how many, how deep, the total force on the person) goes to sim/truth (label "arms")
50 times a second, for tests and evaluation.

``ArmsSimulator`` attaches all of this to any Service, so the lead's simulator can run the arms
in its own process; ``ArmsWorld`` is the physics alone.
"""

from __future__ import annotations

import argparse
import json
import logging
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from common import logs
from common.config import Source
from common.fields import Scalar
from common.messages import JointCommand, JointFeedback, SimPerson, SimTruth
from common.runtime import Service, ServiceSettings
from sim.arms.failsafe import HOLD_AFTER_S, driver_velocity
from sim.arms.model import ARMS
from sim.arms.torso import Torso
from sim.arms.world import CONTROL_PERIOD_S, ArmsWorld, Touch

log = logging.getLogger("huggiebot.arms-sim")
TRUTH_EVERY = 2


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[1] if __doc__ else ""
    parser.add_argument("--girth", type=float, help="start with a person of this girth, m")
    parser.add_argument("--height", type=float, default=1.70, help="their height, m (1.70)")
    parser.add_argument("--gap", type=float, default=0.0, help="chest-to-torso gap, m (0)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the torque noise")
    parser.add_argument(
        "--contacts",
        type=Path,
        help="append each change of the arms' contact with the person to this file (JSON "
        "lines: t, touches, force_n), written by this process, so that a time to free can be "
        "read without the bus",
    )


class ArmsSimulator:
    """The arm simulator on a service: driver keys in and out, person in, truth out."""

    def __init__(
        self,
        service: Service,
        torso: Torso | None = None,
        seed: int = 0,
        contacts: Path | None = None,
    ) -> None:
        self.service = service
        self.contacts = ContactLog(contacts) if contacts is not None else None
        self.world = ArmsWorld(torso, seed=seed)
        self._lock = threading.Lock()
        self._commands: dict[str, tuple[np.ndarray[Any, Any], float]] = {}
        self._person: SimPerson | None = None
        self.step_s: deque[float] = deque(maxlen=1000)
        self.modes = dict.fromkeys(ARMS, "hold")
        self.failsafe_ticks = 0
        self.stale_commands = 0
        keys = service.keys
        self._feedback = {
            arm: service.publisher(keys.driver_feedback(arm), JointFeedback) for arm in ARMS
        }
        self._truth = service.publisher(keys.sim_truth, SimTruth)
        for arm in ARMS:
            service.subscribe(keys.driver_command(arm), JointCommand, self._on_command)
        service.subscribe(keys.sim_person, SimPerson, self._on_person)
        service.thread(self.run, name="arms-physics")
        service.status_detail = self.detail

    def _on_command(self, msg: JointCommand, _key: str) -> None:
        age_s = time.time() - msg.t
        if age_s > HOLD_AFTER_S:
            self.stale_commands += 1
            if self.stale_commands in (1, 10, 100) or self.stale_commands % 1000 == 0:
                log.warning(
                    "dropped a %s arm command stamped %.3f s ago (over %.2f s; %d dropped so far)",
                    msg.arm,
                    age_s,
                    HOLD_AFTER_S,
                    self.stale_commands,
                )
            return
        with self._lock:
            self._commands[msg.arm] = (msg.velocities_dps, time.monotonic() - max(age_s, 0.0))

    def _on_person(self, msg: SimPerson, _key: str) -> None:
        with self._lock:
            self._person = msg

    def run(self, stop: threading.Event) -> None:
        deadline = time.monotonic()
        ticks = 0
        while not stop.is_set():
            delay = deadline - time.monotonic()
            if delay > 0 and stop.wait(delay):
                break
            self.service.failpoint("arms-physics")
            started = time.monotonic()
            self.tick(started, publish_truth=ticks % TRUTH_EVERY == 0)
            self.step_s.append(time.monotonic() - started)
            ticks += 1
            deadline += CONTROL_PERIOD_S
            if time.monotonic() - deadline > CONTROL_PERIOD_S:
                deadline = time.monotonic()

    def tick(self, now: float, publish_truth: bool = False) -> None:
        with self._lock:
            commands = dict(self._commands)
            person, self._person = self._person, None
        if person is not None:
            self._apply_person(person)
        angles = self.world.joint_state().angles_deg
        for i, arm in enumerate(ARMS):
            velocity, at = commands.get(arm, (None, -float("inf")))
            applied, mode = driver_velocity(i, velocity, now - at, angles[i])
            if mode != self.modes[arm]:
                level = logging.WARNING if mode == "open" else logging.INFO
                log.log(level, "%s arm: %s", arm, _MODE_TEXT[mode])
                self.modes[arm] = mode
            self.failsafe_ticks += mode == "open"
            self.world.command(arm, applied)
        self.world.step()
        stamp = time.time()
        touches = self.world.touches() if publish_truth or self.contacts is not None else []
        if self.contacts is not None:
            self.contacts.note(stamp, touches)
        for arm in ARMS:
            state = self.world.feedback(arm)
            pub = self._feedback[arm]
            pub.put(
                JointFeedback(
                    seq=pub.next_seq(),
                    t=stamp,
                    arm=arm,
                    angles_deg=state.angles_deg,
                    velocities_dps=state.velocities_dps,
                    torques_nm=state.torques_nm,
                )
            )
        if publish_truth:
            fields = self.truth(touches)
            self._truth.put(
                SimTruth(seq=self._truth.next_seq(), t=stamp, label="arms", fields=fields)
            )

    def _apply_person(self, person: SimPerson) -> None:
        torso = Torso(person.girth_m, person.height_m, person.gap_m) if person.present else None
        if torso != self.world.torso:
            log.info("person: %s", torso or "nobody")
        self.world.set_torso(torso)
        self.world.lean(person.lean_n if person.present else 0.0)

    def truth(self, touches: list[Touch]) -> dict[str, Scalar]:
        """What arms-sim says of the person: ``touches``, this tick's contacts, and more."""
        torso = self.world.torso
        return {
            "present": torso is not None,
            "girth_m": torso.girth_m if torso else None,
            "height_m": torso.height_m if torso else None,
            "touches": len(touches),
            "max_depth_m": round(max((t.depth_m for t in touches), default=0.0), 4),
            "force_n": round(sum(max(0.0, t.force_n) for t in touches), 2),
            "torso_offset_m": round(self.world.torso_offset_m(), 4),
            "lean_n": self.world.lean_n,
            "driver": ",".join(f"{arm}:{self.modes[arm]}" for arm in ARMS),
        }

    def detail(self) -> dict[str, Scalar]:
        out: dict[str, Scalar] = {
            "sim_time_s": round(self.world.time_s, 2),
            "failsafe_ticks": self.failsafe_ticks,
            "stale_commands": self.stale_commands,
        }
        if self.step_s:
            mean = float(np.mean(self.step_s))
            out["step_ms"] = round(mean * 1e3, 3)
            out["realtime_factor"] = round(CONTROL_PERIOD_S / mean, 1) if mean > 0 else None
        return out


class ContactLog:
    """Each change between touching the person and not, as a JSON line flushed at once: the
    moment an arm lets go is on disk even if the bus, or this process, dies right after."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file = path.open("a", encoding="utf-8", buffering=1)
        self._touching: bool | None = None

    def note(self, stamp: float, touches: list[Touch]) -> None:
        touching = bool(touches)
        if touching == self._touching:
            return
        self._touching = touching
        force = sum(max(0.0, t.force_n) for t in touches)
        line = {"t": round(stamp, 4), "touches": len(touches), "force_n": round(force, 2)}
        self._file.write(json.dumps(line) + "\n")


def read_contacts(path: Path) -> list[tuple[float, bool]]:
    """(time, touching) for each change a ContactLog wrote; a torn last line is left out."""
    out = []
    for line in path.read_text(encoding="utf-8").splitlines() if path.exists() else []:
        try:
            entry = json.loads(line)
            out.append((float(entry["t"]), int(entry["touches"]) > 0))
        except (ValueError, KeyError, TypeError):
            continue
    return out


_MODE_TEXT = {
    "command": "following the controller's commands",
    "hold": "no command: standing still",
    "open": "no command for a while: opening by itself (driver fail-safe)",
}


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("arms-sim", settings.log)
    torso = Torso(args.girth, args.height, args.gap) if args.girth else None
    service = Service("arms-sim", settings)
    ArmsSimulator(service, torso, seed=args.seed, contacts=args.contacts)
    service.on_start(
        lambda: log.info("simulated JACO arms ready%s", f", person {torso}" if torso else "")
    )
    return service.run()
