"""``huggiebot sim``: the whole robot in simulation on this machine.

The simulated world stands where the hardware stands: a fake chest board on a pseudo-terminal
(the touch model), a depth camera on camera/depth (simulated people), two JACO arms in MuJoCo
serving the arm driver keys (``huggiebot arms-sim``), and visitors who walk in, are invited,
hug and leave (``sim/world.py``). The real services run unchanged against it as separate
processes: sensor, perception, vision, behavior, arms, and the face with the robot's voice
(``huggiebot face``; ``--console`` adds the operator's web page). The launcher supervises them
(restarting one that dies, as compose would), tells on the console what happens, one line per
event that matters, prints a summary line every few seconds, and stops everything cleanly on
Ctrl-C or after ``--duration`` with an end summary, also written as ``summary.json`` in the
run's folder (``--runs-dir``). With ``--world-only`` it runs the world alone, starting no
service and needing no model, for a deployment whose services run in their own containers:
the board then serves its serial stream on TCP (``--board-listen``, 127.0.0.1:7710 unless
told), which ``huggiebot sensor --port socket://HOST:PORT`` reads.

The event lines (``sim/narration.py``): each visitor's true gesture next to what perception
felt and what the robot did, each release with its reason and the time from the visitor's
wish to free, each fault with its cause (an arm fault's reason, a child's exit code and log),
invalid messages dropped. The end summary: visitors and hugs, detection per true gesture
(lenient and strict), the robot's answers, release reasons with their median and longest
times, faults, drops per service, the run folder. Each run keeps its logs in a folder of its
own under ``--runs-dir``, named by its start time; the newest ``--keep-runs`` are kept.
``--wizard`` runs the behavior in Wizard-of-Oz mode, for ``huggiebot wizard`` (or the
console's page) to drive the simulated robot. ``--only-chest`` runs the chest alone (board,
sensor, perception), and its visitors hug the chest on their own.

On sim/truth the world says what really happens: who is there (label ``visitor``) and what
the visitor's hands do (label ``touch``: each change stamped with its moment on the chest
samples' clock, and again every second). ``--record FILE`` runs ``huggiebot record -o FILE``
as the first child and stops it last, so the file holds the whole run, finished.

``--scenario FILE|FOLDER`` plays scenario files (docs/scenarios.md) instead of the drawn
visitors: the file, or each ``*.toml`` of the folder in name order, one after another in one
robot start. The run ends when the last one is over (or at ``--duration``); each scenario's
expected outcome is then checked and told on the console and in ``summary.json``
(``scenarios``), and the exit status is 1 when an expectation failed.

This module is the command's options and its wiring; the parts live beside it: the world's
story (``sim/world.py``, pure) and its shell on the bus and the board (``sim/world_shell.py``),
the robot's processes and their order (``sim/robot_processes.py``), the supervisor that
restarts and stops them (``sim/supervisor.py``), the event lines and the end summary
(``sim/narration.py``, pure), the summary line and the end report (``sim/dashboard.py``), the
run folders (``sim/run_folder.py``), the default gesture model (``sim/default_model.py``).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

from common import logs
from common.config import ConfigError, Source
from common.messages import (
    ArmCommand,
    ArmEvent,
    BehaviorDecision,
    BehaviorState,
    GestureEstimate,
    Message,
    ServiceStatus,
    SimTruth,
    WizardReply,
)
from common.runtime import Service, ServiceSettings
from sim import dashboard, robot_processes, run_folder
from sim.chestboard import Address
from sim.default_model import ensure_model, model_problem
from sim.narration import ChildExit, Narrator, VisitorLeft, summary_lines
from sim.scenario import ScenarioError, ScenarioSpec, load_all
from sim.scenario.outcome import Facts, check
from sim.supervisor import Child, Supervisor
from sim.touch.script import ONE_GESTURE_CHOICES
from sim.world import LEAN_BACK_CHOICES, Pace, Stage, Story
from sim.world_shell import WorldShell

log = logging.getLogger("huggiebot.sim")

WORLD_ONLY_LISTEN: Address = ("127.0.0.1", 7710)  # where --world-only serves the chest board
TICK_S = 0.2  # how often the children and --duration are looked at
SCENARIOS_OVER_S = 2.0
"""After the last scenario is over, the bus this long more: the last truth and statuses."""
SCENARIO_FAILED = 1  # the exit status when a scenario's expectation failed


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
        "--scenario",
        type=Path,
        metavar="FILE|FOLDER",
        help="play scenario files (docs/scenarios.md) instead of the drawn visitors: FILE, or "
        "each *.toml of FOLDER in name order, in one robot start; the run ends when the last "
        "is over, each expected outcome is checked (console, summary.json) and the exit "
        "status is 1 when one failed",
    )
    parser.add_argument(
        "--only-chest",
        action="store_true",
        help="only the chest: fake board, sensor and perception; the visitors walk up and hug "
        "the chest on their own (no invitation, no arms, no depth frames), so the event lines "
        "show what the hands really do next to what perception felt",
    )
    parser.add_argument(
        "--wizard",
        action="store_true",
        help="Wizard-of-Oz: the behavior answers no gesture by itself ('huggiebot behavior "
        "--wizard'); an operator drives the simulated robot with 'huggiebot wizard' in another "
        "terminal (same bus settings) or the console's page (--console)",
    )
    parser.add_argument(
        "--runs-dir",
        type=Path,
        default=run_folder.default_runs_dir(),
        metavar="DIR",
        help="where each run's folder goes (logs, summary.json), one folder per run named by "
        f"its start time; default {run_folder.default_runs_dir()}",
    )
    parser.add_argument(
        "--keep-runs",
        type=int,
        default=run_folder.DEFAULT_KEEP,
        metavar="N",
        help="keep the newest N run folders in --runs-dir, this one included, and delete older "
        f"ones (only folders a run made); 0 keeps all; default {run_folder.DEFAULT_KEEP}",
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
        "--no-camera",
        dest="camera",
        action="store_false",
        help="no depth camera and no vision service, for tests and slow machines: the world "
        "says where its people stand (sim/truth) and vision's stand-in, a light child named "
        "vision, publishes vision's UserObservation on vision/user from that truth, through "
        "vision's own tracker and attention. Lost: Eq. 1's measurement of height (the true "
        "crown is used) and the segmentation of depth images (their noise, misses and "
        "merges); no camera/depth frames (16 MB/s) are rendered, published or recorded",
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
    args.scenarios = _scenarios(args.scenario)  # a wrong file stops the run before it starts
    if args.world_only:
        return _run_world_only(args, settings, listen)
    if not ensure_model(args.model) and (problem := model_problem(args.model)):
        print(f"huggiebot sim: the gesture model cannot be used: {problem}", file=sys.stderr)
        return 2
    if args.only_chest and args.wizard:
        raise ConfigError("--only-chest starts no behavior, so --wizard cannot apply")
    if args.only_chest and args.scenario:
        raise ConfigError("--only-chest has no robot to invite or hug, so --scenario cannot apply")
    if args.keep_runs < 0:
        raise ConfigError(f"--keep-runs: expected 0 (keep all) or more, not {args.keep_runs}")
    try:
        workdir = run_folder.create(args.runs_dir, datetime.now(), args.keep_runs)
    except OSError as exc:
        raise ConfigError(f"cannot make a run folder in {args.runs_dir}: {exc}") from exc
    log.info("run folder: %s", workdir)
    if args.secure:
        settings = robot_processes.secure(settings, workdir / "certs")
    service = Service("sim", settings)
    story = _story(args, alone=args.only_chest)
    link = None if listen else workdir / "huggiechest"
    camera = args.camera and not args.only_chest  # the chest alone has no vision to watch
    world = WorldShell(service, story, link, listen, camera=camera)
    dash = dashboard.watch(service)
    tell = narrate(service)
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
        wizard=args.wizard,
        camera=args.camera,
    )

    def exited(child: Child, code: int, restarting: bool) -> None:
        tell(ChildExit(time.time(), child.name, code, str(child.log_path), restarting))

    supervisor = Supervisor(children, on_exit=exited)
    started = time.monotonic()

    told = 0
    over_at: float | None = None

    def tick() -> None:
        nonlocal told, over_at
        now = time.monotonic()
        supervisor.watch(now)
        with world.lock:
            notes, told = story.log[told:], len(story.log)
            done = story.done
        for at, why in departures(notes):
            tell(VisitorLeft(world.unix(at), why))
        if done and over_at is None:
            over_at = now
            log.info("every scenario has been played")
        if args.duration and now - started >= args.duration:
            service.stop()
        if over_at is not None and now - over_at >= SCENARIOS_OVER_S:
            service.stop()

    def start_world() -> None:
        world.board.start()
        supervisor.start_rest()
        log.info(
            "simulation up: %s; chest board on %s; logs in %s%s",
            ", ".join(supervisor.names),
            world.board.port,
            workdir,
            WIZARD_NOTE if args.wizard else "",
        )

    def summary() -> None:
        print(dash.line(time.monotonic() - started, story), flush=True)

    service.on_start(start_world)
    service.every(TICK_S, tick)
    service.every(args.summary_every, summary)
    passed = True
    try:
        supervisor.start("router")  # the launcher is a client: its router comes first
        supervisor.start("record")  # and the recorder, to hear everything from the start
        code = service.run()
    finally:
        supervisor.stop_all()
        world.board.stop()
        passed = end_summary(tell.narrator, workdir, story.scenarios)
        dashboard.report_end(story, f"logs kept in {workdir}")
        if recording is not None:
            dashboard.report_recording(recording)
    return code if code or passed else SCENARIO_FAILED


WIZARD_NOTE = (
    "; Wizard-of-Oz: the robot answers only its operator: run 'huggiebot wizard' in another "
    "terminal with this simulation's bus settings (keys r p s S x q), or open the console's "
    "page (--console)"
)


class Teller:
    """The narration's shell: every message it hears goes to the pure ``Narrator`` (under a
    lock: the bus calls from its own threads), and the lines it makes are printed."""

    def __init__(self) -> None:
        self.narrator = Narrator(start_t=time.time())
        self.lock = threading.Lock()

    def __call__(self, event: Message | ChildExit | VisitorLeft) -> None:
        with self.lock:
            lines = self.narrator.hear(event)
        for line in lines:
            print(line, flush=True)


def departures(notes: list[str]) -> list[tuple[float, str]]:
    """The story's log entries of visitors turning to leave (``  51.8 s  leaving: why``), as
    (story time, why)."""
    out: list[tuple[float, str]] = []
    for note in notes:
        at, _, rest = note.strip().partition(" s  ")
        stage, _, why = rest.partition(": ")
        if stage == Stage.LEAVING.value:
            out.append((float(at), why))
    return out


def narrate(service: Service) -> Teller:
    """Subscribe the narration to what it tells of."""
    tell = Teller()
    keys = service.keys
    heard: list[tuple[str, type[Message]]] = [
        (keys.sim_truth, SimTruth),
        (keys.perception_gesture, GestureEstimate),
        (keys.behavior_decision, BehaviorDecision),
        (keys.behavior_state, BehaviorState),
        (keys.arms_event, ArmEvent),
        (keys.arms_command, ArmCommand),
        (keys.status("*"), ServiceStatus),
        (keys.behavior_wizard_reply, WizardReply),
    ]
    for key, kind in heard:
        service.subscribe(key, kind, lambda m, _k: tell(m))
    return tell


def end_summary(narrator: Narrator, folder: Path, scenarios: tuple[ScenarioSpec, ...] = ()) -> bool:
    """Print the end summary and write it as ``summary.json`` in the run folder, with each
    scenario's verdict; whether every scenario's expectation held."""
    summary = {**narrator.summary(), "run_folder": str(folder)}
    facts = narrator.scenario_facts()
    verdicts = [check(spec, facts.get(i, Facts())) for i, spec in enumerate(scenarios, 1)]
    if verdicts:
        summary["scenarios"] = [v.to_dict() for v in verdicts]
    path = folder / "summary.json"
    try:
        path.write_text(json.dumps(summary, indent=2) + "\n")
    except OSError as exc:
        log.error("cannot write %s: %s", path, exc)
    for line in summary_lines(summary):
        print(line, flush=True)
    for verdict in verdicts:
        for line in verdict.lines():
            print(line, flush=True)
    if verdicts:
        failed = [v.name for v in verdicts if not v.passed]
        held = len(verdicts) - len(failed)
        tail = f"; failed: {', '.join(failed)}" if failed else ""
        print(f"== scenarios: {held} of {len(verdicts)} as expected{tail}", flush=True)
    return all(v.passed for v in verdicts)


def _run_world_only(
    args: argparse.Namespace, settings: ServiceSettings, listen: Address | None
) -> int:
    """The world alone: the board on TCP, the camera and the visitors; the services run
    elsewhere and meet it on the bus and on the board's socket."""
    options = (
        ("--secure", args.secure),
        ("--record", args.record),
        ("--only-chest", args.only_chest),
        ("--wizard", args.wizard),
        ("--no-camera", not args.camera),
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


def _scenarios(path: Path | None) -> tuple[ScenarioSpec, ...]:
    if path is None:
        return ()
    try:
        return load_all(path)
    except ScenarioError as exc:
        raise ConfigError(str(exc)) from exc


def _story(args: argparse.Namespace, alone: bool = False) -> Story:
    if args.scenarios:
        return Story(seed=args.seed, scenarios=args.scenarios, wait_for_robot=True)
    if args.quick:
        pace = Pace.quick(hug=args.hug, lean_back=args.lean_back)
    else:
        pace = Pace(hug=args.hug, lean_back=args.lean_back)
    return Story(seed=args.seed, pace=pace, alone=alone, wait_for_robot=not alone)
