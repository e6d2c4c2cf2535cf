"""``huggiebot sim``: the whole robot in simulation on this machine.

The simulated world stands where the hardware stands: a fake chest board on a pseudo-terminal
(the touch model), a depth camera on camera/depth (simulated people), two JACO arms in MuJoCo
serving the arm driver keys (``huggiebot arms-sim``), and visitors who walk in, are invited,
hug and leave (``sim/world.py``). The real services run unchanged against it as separate
processes: sensor, perception, vision, behavior, arms, and the face with the robot's voice
(``huggiebot face``; ``--console`` adds the operator's web page). The launcher supervises them
(restarting one that dies, as compose would), prints a summary line every few seconds, and
stops everything cleanly on Ctrl-C or after ``--duration``. With ``--world-only`` it runs the
world alone, starting no service and needing no model, for a deployment whose services run in
their own containers: the board then serves its serial stream on TCP (``--board-listen``,
127.0.0.1:7710 unless told), which ``huggiebot sensor --port socket://HOST:PORT`` reads.

On sim/truth the world says what really happens: who is there (label ``visitor``) and what
the visitor's hands do (label ``touch``: each change stamped with its moment on the chest
samples' clock, and again every second). ``--record FILE`` runs ``huggiebot record -o FILE``
as the first child and stops it last, so the file holds the whole run, finished.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common import logs
from common.config import ConfigError, Source
from common.fields import Scalar
from common.messages import (
    ArmEvent,
    BehaviorState,
    DepthFrame,
    GestureEstimate,
    SensorStatus,
    ServiceStatus,
    SimPerson,
    SimTruth,
    Speech,
)
from common.runtime import Service, ServiceSettings
from sim.camera.camera import CameraSim
from sim.camera.noise import NoiseModel
from sim.camera.scenario import Scenario
from sim.chestboard import Address, FakeChestBoard
from sim.default_model import ensure_model
from sim.world import Pace, Story, TouchTruth

log = logging.getLogger("huggiebot.sim")

CAMERA_HZ = 15.0
TOUCH_CHECK_S = 0.05  # how often the touch truth is checked for a change (publishing latency)
TOUCH_REFRESH_S = 1.0  # the current touch truth again, for a listener who joined late
RECORDER_STOP_S = 30.0  # time for the recorder to write what it holds and finish the file
RESTING_PA = 100_800.0  # the untouched chamber: room pressure plus its inflation
WORLD_ONLY_LISTEN: Address = ("127.0.0.1", 7710)  # where --world-only serves the chest board
FACE_PORT, CONSOLE_PORT = 8470, 8471  # the pages' ports, or the next free ones


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[1] if __doc__ else ""
    parser.add_argument(
        "--duration", type=float, default=0.0, help="stop after S seconds (0: run until Ctrl-C)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated visitors")
    parser.add_argument(
        "--summary-every", type=float, default=2.0, help="seconds between summary lines"
    )
    parser.add_argument(
        "--model",
        type=Path,
        default=Path("models/gesture.onnx"),
        help="gesture model; trained on a simulated corpus first if missing",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a quicker world: faster walking, short gaps, short hugs (tests, demos)",
    )
    parser.add_argument(
        "--only-chest",
        action="store_true",
        help="only the chest: fake board, sensor and perception",
    )
    parser.add_argument(
        "--world-only",
        action="store_true",
        help="only the simulated world (chest board, camera frames on camera/depth, sim/person, "
        "sim/truth, the visitors): no service started or supervised, no model needed; the "
        "services run elsewhere (their own containers). The board serves on TCP, "
        f"--board-listen, default {WORLD_ONLY_LISTEN[0]}:{WORLD_ONLY_LISTEN[1]}",
    )
    parser.add_argument(
        "--board-listen",
        type=board_address,
        metavar="HOST:PORT",
        help="serve the chest board's serial stream on TCP at HOST:PORT instead of a pty, for "
        "'huggiebot sensor --port socket://HOST:PORT' (one reader at a time); default with "
        f"--world-only: {WORLD_ONLY_LISTEN[0]}:{WORLD_ONLY_LISTEN[1]}, else a pty",
    )
    parser.add_argument(
        "--no-face",
        dest="face",
        action="store_false",
        help="do not start the face (its web page and the robot's voice, 'huggiebot face')",
    )
    parser.add_argument(
        "--console",
        action="store_true",
        help="also start the operator's web page ('huggiebot console'); release works from it "
        "in any mode",
    )
    parser.add_argument(
        "--secure",
        action="store_true",
        help="the secure bus: a router with mutual TLS and the access table (huggiebot config "
        "acl), development certificates made in the run's folder, every service its client",
    )
    parser.add_argument(
        "--record",
        type=Path,
        metavar="FILE",
        help="record the whole bus to FILE.mcap ('huggiebot record -o FILE'), started first and "
        "stopped last so the file is complete; 'huggiebot export FILE OUT/' makes it a corpus",
    )


def page_port(preferred: int, tries: int = 20) -> int:
    """``preferred`` if nobody listens on it on loopback, else the next free port after it
    (another simulation may be running)."""
    for port in range(preferred, preferred + tries):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise ConfigError(f"no free port for a web page in {preferred}-{preferred + tries - 1}")


def board_address(text: str) -> Address:
    """``HOST:PORT`` for --board-listen."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, e.g. 127.0.0.1:7710, not {text!r}")
    return host, int(port)


@dataclass
class Child:
    name: str
    args: list[str]
    env: dict[str, str]
    log_path: Path
    popen: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    next_start: float = 0.0
    restart: bool = True  # False: a child that exits stays down (the recorder: one file)
    stop_timeout_s: float = 4.0  # after SIGTERM, before SIGKILL

    def start(self) -> None:
        with open(self.log_path, "ab") as out:
            self.popen = subprocess.Popen(
                self.args, env=self.env, stdout=out, stderr=out, stdin=subprocess.DEVNULL
            )
        log.info("started %s (pid %d)", self.name, self.popen.pid)

    def stop(self) -> None:
        if self.popen is not None and self.popen.poll() is None:
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout=self.stop_timeout_s)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(timeout=3)


@dataclass
class Dashboard:
    sensor: SensorStatus | None = None
    behavior: BehaviorState | None = None
    gesture: str = "-"
    services: dict[str, ServiceStatus] = field(default_factory=dict)

    def line(self, elapsed: float, story: Story | None) -> str:
        parts = [f"{elapsed:5.0f} s"]
        if story is not None:
            parts.append(f"visitor: {story.stage.value}")
        if self.behavior is not None:
            parts.append(f"robot: {self.behavior.state}")
        if self.sensor is not None:
            low = " LOW" if self.sensor.rate_low else " HIGH" if self.sensor.rate_high else ""
            parts.append(f"chest {self.sensor.rate_hz:4.1f} Hz{low}")
        else:
            parts.append("chest: -")
        parts.append(f"felt: {self.gesture}")
        running = sorted(n for n, s in self.services.items() if s.state == "running")
        parts.append(f"up: {','.join(running) or '-'}")
        return " | ".join(parts)


class World:
    """Runs the story in the launcher: the chest board's signal, the camera, the torso."""

    def __init__(
        self, service: Service, story: Story, link: Path | None, listen: Address | None = None
    ) -> None:
        """The board on a pty at ``link`` or on TCP at ``listen``: one of them."""
        self.service = service
        self.story = story
        self.lock = threading.Lock()
        self.started = time.monotonic()
        self.board = FakeChestBoard(self._touch(), link, listen=listen)
        self.camera = CameraSim(
            Scenario("nobody", (), float("inf")),
            CAMERA_HZ,
            noise=NoiseModel(),
            seed=story.seed,
            start_time=time.time(),
        )
        self._shown: tuple[int, int] = (-1, -1)
        self._logged = 0
        self._touch_sent = -float("inf")  # monotonic time of the last touch truth
        self._touch_since = time.time()  # Unix time of the current touch state's change
        keys = service.keys
        self.frames = service.publisher(keys.camera_depth, DepthFrame)
        self.person = service.publisher(keys.sim_person, SimPerson)
        self.truth = service.publisher(keys.sim_truth, SimTruth)
        service.subscribe(keys.behavior_say, Speech, self.on_speech)
        service.subscribe(keys.arms_event, ArmEvent, self.on_arm_event)
        service.subscribe(keys.sim_truth, SimTruth, self.on_truth)
        service.every(0.1, self.tick)
        service.every(TOUCH_CHECK_S, self.publish_touch)
        service.thread(self.film, name="camera")

    def now(self) -> float:
        return time.monotonic() - self.started

    def unix(self, story_t: float) -> float:
        """A story time as Unix time: the mapping the sensor makes of the board's clock (both
        count from the same monotonic clock), so it lines up with the chest samples' t."""
        return time.time() + story_t - self.now()

    def _touch(self) -> Iterator[tuple[float, int]]:
        rng = np.random.default_rng(self.story.seed)
        while True:
            with self.lock:
                felt = self.story.touch_sample(self.now())
            noise = float(rng.normal(0.0, 3.2))
            if felt is None:
                yield RESTING_PA + noise, int(rng.integers(3, 9))
            else:
                yield RESTING_PA + felt[0] + noise, felt[1]

    def on_speech(self, msg: Speech, _key: str) -> None:
        with self.lock:
            self.story.heard(self.now(), msg.text)

    def on_arm_event(self, msg: ArmEvent, _key: str) -> None:
        with self.lock:
            reason = msg.detail.get("reason")
            self.story.arm_event(self.now(), msg.kind, reason if isinstance(reason, str) else "")

    def on_truth(self, msg: SimTruth, _key: str) -> None:
        if msg.label == "arms":
            with self.lock:
                self.story.touch(self.now(), bool(msg.fields.get("touches")))

    def tick(self) -> None:
        with self.lock:
            self.story.advance(self.now())
            for line in self.story.log[self._logged :]:
                log.info("world: %s", line.strip())
            self._logged = len(self.story.log)
            guest = self.story.guest
            present = self.story.torso_present and guest is not None
            lean = self.story.lean_n(self.now())
            height = guest.body.height_m if guest else 1.7
            girth = guest.girth_m if guest else 1.0
            path_version = (
                guest.number if guest else -1,
                len(guest.visitor.waypoints) if guest else 0,
            )
            visitor = self._visitor_truth()
            if path_version != self._shown:
                self._shown = path_version
                self.camera.scenario = (
                    guest.visitor.scenario() if guest else Scenario("nobody", (), float("inf"))
                )
        self.person.put(
            SimPerson(
                seq=self.person.next_seq(),
                t=time.time(),
                present=present,
                girth_m=girth,
                height_m=float(np.clip(height, 1.0, 2.3)),
                gap_m=0.0,
                lean_n=lean,
            )
        )
        self.truth.put(
            SimTruth(seq=self.truth.next_seq(), t=time.time(), label="visitor", fields=visitor)
        )

    def publish_touch(self) -> None:
        """What the visitor's hands do: each change stamped with its moment, and the current
        state again every TOUCH_REFRESH_S (t = now, ``since`` = the change)."""
        with self.lock:
            changes = self.story.touch_changes(self.now())
            current = self.story.touch_now
        for change in changes:
            self._touch_since = self.unix(change.at)
            self._put_touch(change, self._touch_since)
        if not changes and time.monotonic() - self._touch_sent >= TOUCH_REFRESH_S:
            self._put_touch(current, time.time())

    def _put_touch(self, touch: TouchTruth, t: float) -> None:
        fields: dict[str, Scalar] = {
            "action": touch.action,
            "contact": touch.contact,
            "visitor": touch.visitor,
            "hug": touch.hug,
            "since": self._touch_since,
        }
        self.truth.put(SimTruth(seq=self.truth.next_seq(), t=t, label="touch", fields=fields))
        self._touch_sent = time.monotonic()

    def _visitor_truth(self) -> dict[str, Scalar]:
        """Who is there and, once hugging, when they want out (Unix time), for tests."""
        story, guest = self.story, self.story.guest
        wish = guest.wish_at if guest is not None else float("inf")
        return {
            "visitor": guest.number if guest else 0,
            "stage": story.stage.value,
            "hugs": story.hugs,
            "leans_back": bool(guest and guest.leans_back),
            "wish_t": time.time() + wish - self.now() if wish != float("inf") else None,
        }

    def film(self, stop: threading.Event) -> None:
        period = 1.0 / CAMERA_HZ
        next_t = time.monotonic()
        while not stop.is_set():
            next_t += period
            with self.lock:
                t = self.now()
            frame = self.camera.frame(t, seq=self.frames.next_seq())
            self.frames.put(frame)
            delay = next_t - time.monotonic()
            if delay > 0:
                stop.wait(delay)
            else:
                next_t = time.monotonic()


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("sim", settings.log)
    listen = args.board_listen or (WORLD_ONLY_LISTEN if args.world_only else None)
    if args.world_only:
        return _run_world_only(args, settings, listen)
    ensure_model(args.model)
    workdir = Path(tempfile.mkdtemp(prefix="huggiebot-sim-"))
    if args.secure:
        settings = _secure(settings, workdir / "certs")
    service = Service("sim", settings)
    story = Story(seed=args.seed, pace=Pace.quick() if args.quick else Pace())
    world = World(service, story, None if listen else workdir / "huggiechest", listen)
    dash = _dashboard(service)

    env = {**os.environ, **_bus_env(settings)}
    cli = [sys.executable, "-m", "common.cli"]
    wanted = [
        ("sensor", ["sensor", "--port", world.board.port]),
        ("perception", ["perception", "--model", str(args.model)]),
    ]
    if not args.only_chest:
        wanted += [
            ("vision", ["vision", "bus"]),
            ("arms-sim", ["arms-sim"]),
            ("arms", ["arms"]),
            ("behavior", ["behavior"]),
        ]
        pages = [("face", FACE_PORT, args.face), ("console", CONSOLE_PORT, args.console)]
        for name, preferred, wanted_page in pages:
            if wanted_page:
                address = f"127.0.0.1:{page_port(preferred)}"
                wanted.append((name, [name, "--http", address]))
                log.info("%s page: http://%s/", name, address)
    if settings.bus.secure:
        wanted.insert(0, ("router", ["router"]))
    children = [Child(name, [*cli, *argv], env, workdir / f"{name}.log") for name, argv in wanted]
    recording = _mcap_name(args.record) if args.record else None
    if recording is not None:  # after the router, before everything else: stopped last
        recorder = Child(
            "record",
            [*cli, "record", "-o", str(recording)],
            env,
            workdir / "record.log",
            restart=False,
            stop_timeout_s=RECORDER_STOP_S,
        )
        children.insert(1 if settings.bus.secure else 0, recorder)
    started = time.monotonic()

    def supervise() -> None:
        now = time.monotonic()
        for child in children:
            code = child.popen.poll() if child.popen else None
            if code is not None and not child.restart:
                if child.restarts == 0:  # said once; it stays down
                    child.restarts = 1
                    log.error("%s exited with code %s (log: %s)", child.name, code, child.log_path)
                continue
            if code is not None and child.next_start == 0.0:
                child.restarts += 1
                child.next_start = now + min(5.0, 0.5 * 2**child.restarts)
                log.warning(
                    "%s exited with code %s; restarting (log: %s)", child.name, code, child.log_path
                )
            if child.next_start and now >= child.next_start:
                child.next_start = 0.0
                child.start()
        if args.duration and now - started >= args.duration:
            service.stop()

    if settings.bus.secure:  # the launcher is a client: its router comes first
        children[0].start()
    if recording is not None:  # and the recorder, to hear everything from the start
        children[1 if settings.bus.secure else 0].start()

    def start_world() -> None:
        world.board.start()
        for child in children:
            if child.popen is None:
                child.start()
        log.info(
            "simulation up: %s; chest board on %s; logs in %s",
            ", ".join(c.name for c in children),
            world.board.port,
            workdir,
        )

    def summary() -> None:
        print(dash.line(time.monotonic() - started, None if args.only_chest else story), flush=True)

    service.on_start(start_world)
    service.every(0.2, supervise)
    service.every(args.summary_every, summary)
    try:
        return service.run()
    finally:
        for child in reversed(children):
            child.stop()
        world.board.stop()
        _report_end(story, f"logs kept in {workdir}")
        if recording is not None:
            _report_recording(recording)


def _run_world_only(
    args: argparse.Namespace, settings: ServiceSettings, listen: Address | None
) -> int:
    """The world alone: the board on TCP, the camera and the visitors; the services run
    elsewhere and meet it on the bus and on the board's socket."""
    options = (
        ("--secure", args.secure),
        ("--record", args.record),
        ("--only-chest", args.only_chest),
    )
    given = [flag for flag, on in options if on]
    if given:
        raise ConfigError(
            f"--world-only starts no process, so {' and '.join(given)} cannot apply: run the "
            "router, the recorder and the services in their own containers"
        )
    service = Service("sim", settings)
    story = Story(seed=args.seed, pace=Pace.quick() if args.quick else Pace())
    world = World(service, story, None, listen)
    dash = _dashboard(service)
    try:
        world.board.start()
    except OSError as exc:
        raise ConfigError(f"cannot serve the chest board on {world.board.port}: {exc}") from exc
    started = time.monotonic()
    log.info(
        "world only (no services started): chest board served on %s (huggiebot sensor --port "
        "%s); depth frames on %s",
        world.board.port,
        world.board.port,
        service.keys.camera_depth,
    )

    def tick() -> None:
        if args.duration and time.monotonic() - started >= args.duration:
            service.stop()

    service.every(0.2, tick)
    service.every(
        args.summary_every, lambda: print(dash.line(time.monotonic() - started, story), flush=True)
    )
    try:
        return service.run()
    finally:
        world.board.stop()
        _report_end(story, f"the chest board on {world.board.port} closed")


def _dashboard(service: Service) -> Dashboard:
    """The summary line's state, from what the services say on the bus."""
    dash = Dashboard()
    keys = service.keys
    service.subscribe(keys.chest_status, SensorStatus, lambda m, _k: setattr(dash, "sensor", m))
    service.subscribe(
        keys.behavior_state, BehaviorState, lambda m, _k: setattr(dash, "behavior", m)
    )
    service.subscribe(
        keys.perception_gesture, GestureEstimate, lambda m, _k: setattr(dash, "gesture", m.label)
    )
    service.subscribe(
        keys.status("*"), ServiceStatus, lambda m, _k: dash.services.__setitem__(m.service, m)
    )
    return dash


def _report_end(story: Story, where: str) -> None:
    log.info(
        "simulation stopped after %d visitor(s) and %d hug(s); %s",
        story.visitors,
        story.hugs,
        where,
    )


def _mcap_name(path: Path) -> Path:
    """Where ``huggiebot record -o`` writes: the name with .mcap added if missing."""
    path = path.resolve()
    return path if path.suffix == ".mcap" else path.with_name(path.name + ".mcap")


def _report_recording(path: Path) -> None:
    if path.exists():
        log.info(
            "recording: %s (%.1f MB); 'huggiebot export %s OUT/' makes it a corpus",
            path,
            path.stat().st_size / 1e6,
            path,
        )
    else:
        log.error("no recording at %s: see the recorder's log", path)


def _bus_env(settings: ServiceSettings) -> dict[str, str]:
    """The children meet the launcher on the same bus, whatever layer configured it."""
    bus = settings.bus
    env = {
        "HUGGIEBOT_ROBOT": bus.robot,
        "HUGGIEBOT_MODE": bus.mode,
        "HUGGIEBOT_PORT": str(bus.port),
    }
    if bus.connect is not None:
        env["HUGGIEBOT_CONNECT"] = ",".join(bus.connect)
    if bus.certs is not None:
        env["HUGGIEBOT_CERTS"] = str(bus.certs)
    return env


def _secure(settings: ServiceSettings, folder: Path) -> ServiceSettings:
    """Development certificates for every identity, and every process a client of the router."""
    from common import access, certs

    certs.make_folder(folder, access.IDENTITIES)
    bus = dataclasses.replace(settings.bus, mode="client", certs=folder, connect=None)
    log.info("secure bus: mutual TLS and the access table; certificates in %s", folder)
    return dataclasses.replace(settings, bus=bus)
