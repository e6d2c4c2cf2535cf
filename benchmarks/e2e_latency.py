"""End-to-end latency of the simulated robot, across its processes.

    uv run python -m benchmarks.e2e_latency [--quick] [--visitors N] [--model PATH] [--seed S]

The simulated world of ``huggiebot sim --quick --hug rub,pat,squeeze,hold`` runs in this
process, built from the launcher's own parts (sim/world_shell.py: the fake chest board on a
pty, the depth camera, the visitors; sim/robot_processes.py and sim/supervisor.py: the
services), so that the board's record of when it wrote each line is at hand; the robot's
services run as separate processes, unchanged (sensor reading the pty, perception, vision,
behavior, arms, the MuJoCo arm simulator), on a bus of their own on 127.0.0.1. A second bus
session in this process listens.

1. chest sample -> ArmCommand: for every window the robot answered with an arm command
   (gesture, squeeze_start, squeeze_stop: the command carries the estimate's message time),
   from the moment the board wrote that window's last sample into the pty (the estimate's
   window_end_seq, the sensor's ChestSample of that seq, the board's line with its reading)
   to the ArmCommand's arrival at a subscriber on arms/command in this process: the arms
   service publishes no receive time, and the subscriber is one bus hop from behavior, as the
   arms service is. p50 / p99 / max (target p99 <= 5 ms), and the hops in between.
2. gesture onset -> the arms start the answer: from the truth's moment (sim/truth ``touch``
   ``since``, on the chest samples' clock) a visitor's rub, pat or squeeze begins (for a
   hold visitor: their hands landing) to the arms' gesture_started of the robot's answer.
   Strict: the answer was drawn for the true gesture (the decision's trigger; for hold, a
   proactive decision); lenient: any arm answer commanded during the bout (or 0.8 s after,
   perception's window). Eq. 3 may draw hold for a gesture (keep still): counted, no time.
   Median and p90 per gesture, with how many of the visitors' bouts were answered.
"""

from __future__ import annotations

import os
import socket
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from benchmarks._common import begin, bench_parser, pct
from common.bus import open_session
from common.codec import DecodeError
from common.config import Source
from common.keys import Keys
from common.messages import (
    ArmCommand,
    ArmEvent,
    BehaviorDecision,
    ChestSample,
    GestureEstimate,
    Message,
    SimTruth,
)
from common.runtime import Service, ServiceSettings
from sim import robot_processes
from sim.chestboard import Sent
from sim.default_model import ensure_model, model_problem
from sim.supervisor import Supervisor
from sim.world import Pace, Stage, Story
from sim.world_shell import WorldShell

HUGS = ("rub", "pat", "squeeze", "hold")
ANSWER_COMMANDS = ("gesture", "squeeze_start", "squeeze_stop")
SAME_EVENT_S = 0.05
WINDOW_S = 0.8
VISITOR_S = 45.0
"""The most one quick visitor takes, arrival to leaving (a slow closing included)."""


@dataclass(frozen=True)
class Heard:
    arrived: float  # time.time() in the listener's callback
    msg: Any


class Listener:
    """Every message of a few keys, with its arrival time, on a session of its own."""

    def __init__(self, settings: ServiceSettings, keys: Keys) -> None:
        self.lock = threading.Lock()
        self.got: dict[str, list[Heard]] = {}
        self.session = open_session(settings.bus, identity="e2e-latency")
        self.subs = [
            self._listen(name, key, kind)
            for name, key, kind in (
                ("sample", keys.chest_sample, ChestSample),
                ("estimate", keys.perception_gesture, GestureEstimate),
                ("decision", keys.behavior_decision, BehaviorDecision),
                ("command", keys.arms_command, ArmCommand),
                ("event", keys.arms_event, ArmEvent),
                ("truth", keys.sim_truth, SimTruth),
            )
        ]

    def _listen(self, name: str, key: str, kind: type[Message]) -> Any:
        self.got[name] = []

        def heard(sample: zenoh.Sample) -> None:
            arrived = time.time()
            try:
                msg = kind.decode(sample.payload.to_bytes())
            except DecodeError:
                return
            with self.lock:
                self.got[name].append(Heard(arrived, msg))

        return self.session.declare_subscriber(key, heard)

    def all(self, name: str) -> list[Heard]:
        with self.lock:
            return list(self.got[name])

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()
        self.session.close()


def _loopback_env() -> dict[str, str]:
    """A bus of its own: a free loopback port, no multicast scouting, defaults otherwise."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    return {"HUGGIEBOT_PORT": str(port), "HUGGIEBOT_MULTICAST": "false"}


def run_world(model: Path, visitors: int, seed: int, workdir: Path) -> tuple[Listener, list[Sent]]:
    """The simulated robot until ``visitors`` visitors have come and gone."""
    settings = ServiceSettings.load(Source(env=_loopback_env()))
    service = Service("sim", settings)
    story = Story(seed=seed, pace=Pace.quick(hug=HUGS, lean_back=("never",)))
    world = WorldShell(service, story, workdir / "huggiechest")
    listener = Listener(settings, service.keys)
    children = robot_processes.robot_children(
        settings,
        workdir,
        board_port=world.board.port,
        model=model,
        only_chest=False,
        face=False,
        console=False,
        recording=None,
    )
    supervisor = Supervisor(children)
    deadline = time.monotonic() + 60.0 + VISITOR_S * visitors

    def tick() -> None:
        supervisor.watch(time.monotonic())
        done = story.visitors > visitors or (
            story.visitors == visitors and story.stage is Stage.AWAY
        )
        if done or time.monotonic() > deadline:
            service.stop()

    def start() -> None:
        world.board.start()
        supervisor.start_rest()

    service.on_start(start)
    service.every(0.2, tick)
    try:
        service.run()
    finally:
        supervisor.stop_all()
        world.board.stop()
    print(f"visitors: {story.visitors} came, {story.hugs} hugged (seed {seed})")
    return listener, list(world.board.sent)


# ---------------------------------------------------------------------- 1. sample -> command


def _board_line(sent: list[Sent], sample: ChestSample) -> Sent | None:
    """The board's line the sensor read as ``sample``: same reading, written just before."""
    pressure = round(sample.pressure_pa, 2)
    fits = [
        s
        for s in sent
        if s.mic == sample.mic
        and abs(s.pressure_pa - pressure) < 0.005
        and -0.005 <= sample.t - s.wall < 0.5
    ]
    return fits[-1] if fits else None


def sample_to_command(heard: Listener, sent: list[Sent]) -> None:
    samples = {h.msg.seq: h for h in heard.all("sample")}
    estimates = heard.all("estimate")
    hops: dict[str, list[float]] = {"total": [], "sensor": [], "perception": [], "behavior": []}
    unmatched = 0
    for cmd in heard.all("command"):
        if cmd.msg.kind not in ANSWER_COMMANDS:
            continue
        cause = [e for e in estimates if 0 <= cmd.msg.t - e.msg.t < SAME_EVENT_S]
        sample = samples.get(cause[-1].msg.window_end_seq) if cause else None
        line = _board_line(sent, sample.msg) if sample else None
        if not cause or sample is None or line is None:
            unmatched += 1
            continue
        hops["total"].append(cmd.arrived - line.wall)
        hops["sensor"].append(sample.arrived - line.wall)
        hops["perception"].append(cause[-1].arrived - sample.arrived)
        hops["behavior"].append(cmd.arrived - cause[-1].arrived)
    n = len(hops["total"])
    print(
        f"\n1. chest sample -> ArmCommand ({n} answered windows, {unmatched} not traced; "
        "received by a subscriber on arms/command)"
    )
    if not n:
        return
    total = hops["total"]
    verdict = "met" if pct(total, 99) <= 5e-3 else "NOT met"
    print(
        f"   board wrote the window's last sample -> ArmCommand received: "
        f"p50 {pct(total, 50) * 1e3:.2f} ms, p99 {pct(total, 99) * 1e3:.2f} ms, "
        f"max {max(total) * 1e3:.2f} ms (target p99 <= 5 ms: {verdict})"
    )
    for name, what in (
        ("sensor", "board -> ChestSample received (pty, sensor, bus)"),
        ("perception", "ChestSample -> GestureEstimate received (window, features, forest, bus)"),
        ("behavior", "GestureEstimate -> ArmCommand received (behavior, bus)"),
    ):
        v = hops[name]
        print(f"   {what}: p50 {pct(v, 50) * 1e3:.2f} ms, p99 {pct(v, 99) * 1e3:.2f} ms")


# ------------------------------------------------------------------ 2. onset -> arms start


@dataclass
class Bout:
    visitor: int
    action: str
    onset: float
    end: float


def bouts(heard: Listener) -> list[Bout]:
    """Each visitor's bout of their one gesture (for hold: their hands landing, to hands off)."""
    changes: dict[int, list[tuple[float, str]]] = {}
    for h in heard.all("truth"):
        m = h.msg
        if m.label != "touch" or not m.fields.get("visitor"):
            continue
        mine = changes.setdefault(int(m.fields["visitor"]), [])
        change = (float(m.fields["since"]), str(m.fields["action"]))
        if change not in mine:
            mine.append(change)
    out = []
    for visitor, seen in sorted(changes.items()):
        seen.sort()
        acts = [a for _, a in seen]
        if any(a in ("rub", "pat", "squeeze") for a in acts):
            i = next(i for i, a in enumerate(acts) if a in ("rub", "pat", "squeeze"))
            end = seen[i + 1][0] if i + 1 < len(seen) else seen[i][0] + 5.0
        elif "hold" in acts:
            i = acts.index("hold")
            end = next((t for t, a in seen[i:] if a == "idle"), seen[i][0] + 10.0)
        else:
            continue
        out.append(Bout(visitor, acts[i], seen[i][0], end))
    return out


@dataclass
class Row:
    """One gesture's bouts: onset-to-start times, strict and lenient."""

    bouts: int = 0
    strict: list[float] = field(default_factory=list)
    lenient: list[float] = field(default_factory=list)
    kept_still: int = 0


def onset_to_start(heard: Listener) -> None:
    decisions = [h.msg for h in heard.all("decision")]
    commands = [h.msg for h in heard.all("command") if h.msg.kind in ("gesture", "squeeze_start")]
    started = {
        h.msg.command_id: h.msg.t for h in heard.all("event") if h.msg.kind == "gesture_started"
    }
    rows: dict[str, Row] = {}
    for b in bouts(heard):
        row = rows.setdefault(b.action, Row())
        row.bouts += 1
        lo, hi = b.onset, b.end + WINDOW_S
        mine = [d for d in decisions if lo <= d.t <= hi]
        if b.action == "hold":
            drawn = [d for d in mine if d.mode == "proactive"]
        else:
            drawn = [d for d in mine if d.trigger == b.action and d.mode in ("discrete", "modal")]
        moving = [d for d in drawn if d.chosen != "hold"]
        if drawn and not moving:
            row.kept_still += 1
        if moving:
            cmd = next((c for c in commands if 0 <= c.t - moving[0].t < SAME_EVENT_S), None)
            if cmd is not None and cmd.id in started:
                row.strict.append(started[cmd.id] - b.onset)
        answers = [c for c in commands if lo <= c.t <= hi and c.id in started]
        if answers:
            row.lenient.append(started[answers[0].id] - b.onset)
    print("\n2. gesture onset (truth) -> the arms start the robot's answer (gesture_started)")
    for action in HUGS:
        row = rows.get(action, Row())
        for kind, v in (("strict", row.strict), ("lenient", row.lenient)):
            figures = f"median {pct(v, 50):.2f} s, p90 {pct(v, 90):.2f} s" if v else "none"
            print(f"   {action:8s} {kind:8s} {len(v):2d}/{row.bouts} bouts answered: {figures}")
        if row.kept_still:
            print(f"   {action:8s} Eq. 3 drew hold (kept still) for {row.kept_still}/{row.bouts}")


def main() -> None:
    parser = bench_parser(__doc__, "6 visitors instead of 20")
    parser.add_argument("--visitors", type=int, default=0, help="how many visitors (default 20)")
    parser.add_argument("--model", type=Path, default=Path("models/gesture.onnx"))
    parser.add_argument("--seed", type=int, default=4, help="seed of the simulated visitors")
    args = begin(parser)
    visitors = args.visitors or (6 if args.quick else 20)
    if not ensure_model(args.model) and (problem := model_problem(args.model)):
        raise SystemExit(f"the gesture model cannot be used: {problem}")
    with tempfile.TemporaryDirectory(prefix="e2e-latency-") as folder:
        started, load = time.monotonic(), os.getloadavg()[0]
        heard, sent = run_world(args.model, visitors, args.seed, Path(folder))
        try:
            print(
                f"run: {time.monotonic() - started:.0f} s, {len(sent)} chest lines written; "
                f"load average {load:.1f} at the start, {os.getloadavg()[0]:.1f} at the end "
                f"({os.cpu_count()} cores: above that, the services wait for a core)"
            )
            sample_to_command(heard, sent)
            onset_to_start(heard)
        finally:
            heard.close()


if __name__ == "__main__":
    main()
