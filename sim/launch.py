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

This module is the command's options and its wiring; the parts live beside it: the world's
story (``sim/world.py``, pure) and its shell on the bus and the board (``sim/world_shell.py``),
the robot's processes and their order (``sim/robot_processes.py``), the supervisor that
restarts and stops them (``sim/supervisor.py``), the summary line and the end report
(``sim/dashboard.py``), the default gesture model (``sim/default_model.py``).
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from common import logs
from common.config import ConfigError, Source
from common.runtime import Service, ServiceSettings
from sim import dashboard, robot_processes
from sim.chestboard import Address
from sim.default_model import ensure_model, model_problem
from sim.supervisor import Supervisor
from sim.touch.script import ONE_GESTURE_CHOICES
from sim.world import LEAN_BACK_CHOICES, Pace, Story
from sim.world_shell import WorldShell

log = logging.getLogger("huggiebot.sim")

WORLD_ONLY_LISTEN: Address = ("127.0.0.1", 7710)  # where --world-only serves the chest board
TICK_S = 0.2  # how often the children and --duration are looked at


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
        "--hug",
        type=choices_in_turn(("natural", *ONE_GESTURE_CHOICES)),
        default=("natural",),
        metavar="WHAT[,WHAT...]",
        help="what the visitors' hands do in the hug, taken in turn: natural (a few gestures of "
        f"any kind; none with --quick) or one of {', '.join(ONE_GESTURE_CHOICES)} (one bout of "
        "it between holds; regrip: the hands leave the back for a moment, which must not "
        "release); e.g. rub,pat,squeeze; default natural",
    )
    parser.add_argument(
        "--lean-back",
        type=choices_in_turn(LEAN_BACK_CHOICES),
        default=("sometimes",),
        metavar="WAY[,WAY...]",
        help="how the visitors end the hug, taken in turn: sometimes (about one in three lean "
        "back against the arms), always, or never (they take their hands off the back); "
        "default sometimes",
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


def choices_in_turn(choices: tuple[str, ...]) -> Callable[[str], tuple[str, ...]]:
    """A comma-separated list of ``choices``, for options taken in turn by the visitors."""

    def parse(text: str) -> tuple[str, ...]:
        given = tuple(part.strip() for part in text.split(","))
        wrong = [g for g in given if g not in choices]
        if wrong or not given:
            raise argparse.ArgumentTypeError(
                f"expected one or more of {', '.join(choices)} separated by commas, not {text!r}"
            )
        return given

    return parse


def board_address(text: str) -> Address:
    """``HOST:PORT`` for --board-listen."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, e.g. 127.0.0.1:7710, not {text!r}")
    return host, int(port)


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    logs.setup("sim", settings.log)
    listen = args.board_listen or (WORLD_ONLY_LISTEN if args.world_only else None)
    if args.world_only:
        return _run_world_only(args, settings, listen)
    if not ensure_model(args.model) and (problem := model_problem(args.model)):
        print(f"huggiebot sim: the gesture model cannot be used: {problem}", file=sys.stderr)
        return 2
    workdir = Path(tempfile.mkdtemp(prefix="huggiebot-sim-"))
    if args.secure:
        settings = robot_processes.secure(settings, workdir / "certs")
    service = Service("sim", settings)
    story = _story(args)
    world = WorldShell(service, story, None if listen else workdir / "huggiechest", listen)
    dash = dashboard.watch(service)
    recording = robot_processes.mcap_name(args.record) if args.record else None
    children = robot_processes.robot_children(
        settings,
        workdir,
        board_port=world.board.port,
        model=args.model,
        only_chest=args.only_chest,
        face=args.face,
        console=args.console,
        recording=recording,
    )
    supervisor = Supervisor(children)
    started = time.monotonic()

    def tick() -> None:
        now = time.monotonic()
        supervisor.watch(now)
        if args.duration and now - started >= args.duration:
            service.stop()

    def start_world() -> None:
        world.board.start()
        supervisor.start_rest()
        log.info(
            "simulation up: %s; chest board on %s; logs in %s",
            ", ".join(supervisor.names),
            world.board.port,
            workdir,
        )

    def summary() -> None:
        print(dash.line(time.monotonic() - started, None if args.only_chest else story), flush=True)

    service.on_start(start_world)
    service.every(TICK_S, tick)
    service.every(args.summary_every, summary)
    try:
        supervisor.start("router")  # the launcher is a client: its router comes first
        supervisor.start("record")  # and the recorder, to hear everything from the start
        return service.run()
    finally:
        supervisor.stop_all()
        world.board.stop()
        dashboard.report_end(story, f"logs kept in {workdir}")
        if recording is not None:
            dashboard.report_recording(recording)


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
    story = _story(args)
    world = WorldShell(service, story, None, listen)
    dash = dashboard.watch(service)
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

    service.every(TICK_S, tick)
    service.every(
        args.summary_every, lambda: print(dash.line(time.monotonic() - started, story), flush=True)
    )
    try:
        return service.run()
    finally:
        world.board.stop()
        dashboard.report_end(story, f"the chest board on {world.board.port} closed")


def _story(args: argparse.Namespace) -> Story:
    if args.quick:
        pace = Pace.quick(hug=args.hug, lean_back=args.lean_back)
    else:
        pace = Pace(hug=args.hug, lean_back=args.lean_back)
    return Story(seed=args.seed, pace=pace)
