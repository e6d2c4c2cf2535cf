"""The deployment on a real Docker Engine: images, every compose profile, a hug, two faults, a
replay. Run by ``scripts/docker-test`` (root; CI runs it), not by the plain test command.

In order, on one compose project:

- every profile validates (``docker-compose config``);
- the images build from the lock file on a locally made Debian base, run as a non-root user in
  ``dialout``, and their sizes are printed;
- the ``sim`` profile (with ``record``) comes up healthy on the secure bus, and from the host,
  as the observer identity with a certificate from the deployment's own volume, a visitor is
  seen hugged and let go;
- ``docker restart`` of perception mid-hug, ``docker kill`` of behavior mid-hug, and a crash
  of the arms service (its process killed from the host): the person is free (from the
  simulator's contact forces) within the fail-open bound, compose's restart policy brings the
  crashed service back, and the next visitor is hugged;
- the ``replay`` profile plays the recording just made: the replayed chest board and camera
  pass the router's access table under the sensor's and vision's own certificates, and live
  perception and behavior act on them.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import docker
import pytest

from common.config import BusSettings
from common.keys import Keys
from common.messages import (
    BehaviorState,
    ChestSample,
    ContactEvent,
    GestureEstimate,
    SimTruth,
    UserObservation,
)
from tests.docker.engine import REPO, Engine, ensure_base_image, folder_from, say, wait_for
from tests.helpers.bus_probe import Probe
from tests.helpers.procs import free_port
from tests.helpers.sim_rig import WorldWatch

pytestmark = [pytest.mark.docker, pytest.mark.timeout(1500)]

KEYS = Keys("huggie")
PROJECT = f"huggiebot-test-{os.getpid()}"
PROFILES = ("robot", "sim", "replay", "record", "pages")
IMAGES = ("core", "sensor", "perception", "vision", "sim", "tools", "face")
FREE_BOUND_S = 3.0
"""The fail-open suite's bound for "freed at once" on a loaded machine (tests/integration)."""
HEALTHY_S = 300.0
HUG_S = 180.0
RECORDING = "hug.mcap"
HOLDING = {"closing", "embraced", "hugging", "robot_gesture", "squeezing"}
REPLAY_LEAD_S = 40.0
"""The replay starts this long before the recording's first hug (its visitor's walk-up)."""


@dataclass
class Stack:
    engine: Engine
    client: docker.DockerClient
    env: dict[str, str]
    port: int
    log: Path
    marks: dict[str, float] = field(default_factory=dict)  # when things happened (Unix time)
    faulted: set[int] = field(default_factory=set)  # visitors whose hug had a fault

    def compose(self, *args: str, timeout: float = 900.0, check: bool = True) -> str:
        command = ["docker-compose", "-f", str(REPO / "compose.yaml"), "-p", PROJECT, *args]
        done = subprocess.run(
            command, env=self.env, capture_output=True, text=True, timeout=timeout, check=False
        )
        with open(self.log, "a") as out:
            out.write(f"$ {' '.join(command)}\n{done.stdout}{done.stderr}\n")
        if check:
            assert done.returncode == 0, f"{' '.join(args)} failed:\n{done.stderr[-4000:]}"
        return done.stdout

    def containers(self) -> list[Any]:
        label = f"com.docker.compose.project={PROJECT}"
        return list(self.client.containers.list(all=True, filters={"label": label}))

    def container(self, service: str) -> Any:
        for c in self.containers():
            if c.labels.get("com.docker.compose.service") == service:
                return c
        raise AssertionError(f"no container for {service}")

    def logs(self, tail: int = 30) -> str:
        parts = []
        for c in self.containers():
            text = c.logs(tail=tail).decode(errors="replace")
            parts.append(f"--- {c.name} ({c.status})\n{text}")
        return "\n".join(parts)

    def wait_healthy(self, services: set[str]) -> None:
        """Every named service's container healthy (its healthcheck: huggiebot bus wait)."""

        def healthy() -> bool:
            state: dict[str, str] = {}
            for c in self.containers():
                c.reload()
                name = c.labels.get("com.docker.compose.service")
                state[name] = c.attrs["State"].get("Health", {}).get("Status", c.status)
            return all(state.get(s) == "healthy" for s in services)

        started = time.monotonic()
        try:
            wait_for("every container healthy", healthy, HEALTHY_S, poll_s=2.0)
        except AssertionError:
            raise AssertionError(f"not healthy in {HEALTHY_S:.0f} s:\n{self.logs()}") from None
        say(f"healthy in {time.monotonic() - started:.0f} s: {', '.join(sorted(services))}")

    def bus(self, certs: Path) -> BusSettings:
        return BusSettings(mode="client", port=self.port, certs=certs)


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    engine = Engine()
    client = engine.start()
    work = tmp_path_factory.mktemp("docker")
    env = {k: v for k, v in engine.env().items() if k != "COMPOSE_PROFILES"}
    port = free_port()
    env.update(
        HUGGIEBOT_PORT=str(port),
        HUGGIEBOT_BOARD_PORT=str(free_port()),
        HUGGIEBOT_SIM_OPTIONS="--quick --seed 1",
        HUGGIEBOT_RECORD_OPTIONS=f"-o {RECORDING} --exclude camera/*",  # 16 MB/s not replayed
        HUGGIEBOT_REPLAY_FILE=RECORDING,
    )
    stack = Stack(engine, client, env, port, work / "compose.log")
    try:
        stack.env["BASE"] = ensure_base_image(client)
        say(f"compose project {PROJECT}, bus port {port}, log {stack.log}")
        yield stack
    finally:
        try:
            profiles = [arg for p in PROFILES for arg in ("--profile", p)]
            stack.compose(
                *profiles, "down", "--volumes", "--remove-orphans", "--timeout", "5", check=False
            )
        finally:
            engine.stop()


@pytest.fixture(scope="module")
def certs(stack: Stack, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The observer's certificate from the deployment's own volume (through the router): the
    CA's certificate and the observer's pair, nothing else."""
    folder = folder_from(stack.container("router"), "/certs", tmp_path_factory.mktemp("certs"))
    assert not (folder / "ca.key").exists(), "the CA's key must stay out of the certs volume"
    for path in folder.iterdir():
        if path.name not in ("ca.pem", "observer.pem", "observer.key"):
            path.unlink()
    return folder


def test_every_profile_validates(stack: Stack) -> None:
    for profile in ("", *PROFILES):
        stack.compose(*(["--profile", profile] if profile else []), "config", "--quiet")
    services = stack.compose("--profile", "sim", "config", "--services").split()
    assert {"router", "world", "sensor-sim", "perception-sim", "behavior", "arms"} <= set(services)
    pages = stack.compose("--profile", "sim", "--profile", "pages", "config", "--services")
    assert {"face-sim", "console"} <= set(pages.split())


def test_the_images_build_from_the_lock_file_and_run_as_a_user(stack: Stack) -> None:
    profiles = [arg for p in PROFILES for arg in ("--profile", p)]
    started = time.monotonic()
    stack.compose(*profiles, "build")
    say(f"images built in {time.monotonic() - started:.0f} s")
    sizes = {}
    for name in IMAGES:
        image = stack.client.images.get(f"huggiebot-{name}:latest")
        sizes[name] = image.attrs["Size"] / 1e6
        who = stack.client.containers.run(
            image, entrypoint=["id"], remove=True, network_mode="host"
        ).decode()
        assert "uid=10001(huggiebot)" in who and "dialout" in who, who
    say("image sizes: " + ", ".join(f"{n} {mb:.0f} MB" for n, mb in sizes.items()))
    vision = stack.client.containers.run(
        "huggiebot-vision:latest",
        entrypoint=["python3", "-c", "import cv2, pyrealsense2; print('ok')"],
        remove=True,
        network_mode="host",
    )
    assert vision.decode().strip() == "ok"
    espeak = stack.client.containers.run(
        "huggiebot-face:latest", entrypoint=["espeak-ng", "--version"], remove=True
    )
    assert b"eSpeak NG" in espeak, espeak


@pytest.fixture(scope="module")
def world(stack: Stack, certs: Path) -> Iterator[WorldWatch]:
    probe: Probe[SimTruth] = Probe(
        stack.port, KEYS.sim_truth, SimTruth, settings=stack.bus(certs), identity="observer"
    )
    try:
        yield WorldWatch(probe, stack.logs)
    finally:
        probe.close()


def test_the_sim_profile_comes_up_healthy_and_hugs(stack: Stack) -> None:
    stack.marks["up"] = time.time()
    stack.compose("--profile", "sim", "--profile", "record", "up", "-d")
    stack.wait_healthy(
        {"router", "world", "arms-sim", "sensor-sim", "vision-sim", "perception-sim"}
        | {"behavior", "arms"}
    )
    for one_shot in ("certs", "model"):
        state = stack.container(one_shot).attrs["State"]
        assert state["ExitCode"] == 0, stack.logs()
    listening = _listening(stack)
    assert listening and all(addr.startswith("127.0.0.1:") for addr in listening), listening


def _listening(stack: Stack) -> list[str]:
    """Every TCP address a container's process listens on (host networking: the host's view)."""
    pids = {str(c.attrs["State"]["Pid"]) for c in stack.containers() if c.status == "running"}
    table = subprocess.run(
        ["ss", "-ltnpH"], capture_output=True, text=True, check=True, timeout=30
    ).stdout
    found = []
    for line in table.splitlines():
        fields = line.split()
        if any(f"pid={pid}," in line for pid in pids):
            found.append(fields[3])
    return found


def test_a_visitor_is_hugged_and_let_go_seen_from_the_host(stack: Stack, world: WorldWatch) -> None:
    visitor = world.wait_hugged(timeout=HUG_S)
    stack.marks["first_hug"] = time.time()
    wish = world.wait_wish(timeout=HUG_S)
    free_s = world.wait_free(wish, timeout=30.0)
    say(f"visitor {visitor} hugged, free {free_s:.2f} s after their wish")


def _held_now(stack: Stack, world: WorldWatch) -> int | None:
    """The visitor the last test saw hugged, if they are still held with time to spare: the
    next fault goes into their hug rather than waiting a whole visit for another."""
    seen = world.visitor()
    number = int(seen.get("visitor") or 0)
    wish = seen.get("wish_t")
    touching = any(
        int(m.fields.get("touches") or 0) > 0 for m in world.arms_truth(time.time() - 0.2)
    )
    if (
        number == world.last_visitor
        and number not in stack.faulted
        and seen.get("stage") == "hugging"
        and touching
        and (wish is None or float(wish) > time.time() + 2.0)
    ):
        return number
    return None


def _mid_hug_fault(stack: Stack, world: WorldWatch, service: str, fault: str) -> float:
    visitor = _held_now(stack, world) or world.wait_hugged(timeout=HUG_S)
    stack.faulted.add(visitor)
    time.sleep(0.5)
    container = stack.container(service)
    container.reload()
    at = time.time()
    if fault == "restart":  # returns once started again: run it beside the measurement
        threading.Thread(target=container.restart, kwargs={"timeout": 10}, daemon=True).start()
    elif fault == "kill":
        container.kill()
    else:  # a crash: the service's own process killed from the host, as a segfault would
        os.kill(int(container.attrs["State"]["Pid"]), signal.SIGKILL)
    free_s = world.wait_free(at, timeout=30.0)
    say(f"docker {fault} {service} during visitor {visitor}'s hug: free after {free_s:.2f} s")
    assert free_s <= FREE_BOUND_S, f"held {free_s:.2f} s after docker {fault} {service}"
    return free_s


def test_docker_restart_of_perception_mid_hug_frees_the_person(
    stack: Stack, world: WorldWatch
) -> None:
    _mid_hug_fault(stack, world, "perception-sim", "restart")
    stack.wait_healthy({"perception-sim"})
    world.wait_hugged(timeout=HUG_S)


def test_docker_kill_of_behavior_mid_hug_frees_the_person(stack: Stack, world: WorldWatch) -> None:
    _mid_hug_fault(stack, world, "behavior", "kill")
    behavior = stack.container("behavior")
    time.sleep(5.0)
    behavior.reload()
    # docker kill is a manual stop: no restart policy applies (docs/deploy.md says so)
    assert behavior.status == "exited", behavior.status
    say("behavior stays down after docker kill (a manual stop), as documented; started again")
    behavior.start()
    stack.wait_healthy({"behavior"})
    world.wait_hugged(timeout=HUG_S)


def test_a_crashed_arms_service_mid_hug_frees_the_person_and_compose_restarts_it(
    stack: Stack, world: WorldWatch
) -> None:
    """SIGKILL of the arms service's process: the driver opens the arms by itself (no command
    for 0.3 s), and the restart policy brings the service back with no one's help."""
    arms = stack.container("arms")
    before = int(arms.attrs["RestartCount"])
    _mid_hug_fault(stack, world, "arms", "crash")

    def restarted() -> bool:
        arms.reload()
        return int(arms.attrs["RestartCount"]) > before and arms.status == "running"

    wait_for("the arms service restarted by its policy", restarted, 60)
    stack.wait_healthy({"arms"})
    world.wait_hugged(timeout=HUG_S)


def test_the_replay_profile_plays_the_recording_to_live_services(stack: Stack, certs: Path) -> None:
    stack.compose("--profile", "sim", "--profile", "record", "stop", "--timeout", "30", "record")
    assert stack.container("record").attrs["State"]["ExitCode"] == 0, stack.logs()
    stack.compose("--profile", "sim", "--profile", "record", "down", "--timeout", "10")
    info = stack.client.containers.run(
        "huggiebot-tools:latest",
        ["record", "info", f"/recordings/{RECORDING}"],
        volumes={f"{PROJECT}_recordings": {"bind": "/recordings", "mode": "ro"}},
        network_mode="host",
        remove=True,
    ).decode()
    assert "chest/sample" in info and "vision/user" in info, info
    # from a little before the first hug, not through the minutes of start-up before it
    start_s = max(0.0, stack.marks["first_hug"] - stack.marks["up"] - REPLAY_LEAD_S)
    stack.env["HUGGIEBOT_REPLAY_OPTIONS"] = f"--start {start_s:.0f}"
    stack.compose("--profile", "replay", "up", "-d")  # the router first: probes are its clients
    bus = stack.bus(certs)
    chest: Probe[ChestSample] = Probe(stack.port, KEYS.chest_sample, ChestSample, settings=bus)
    users: Probe[UserObservation] = Probe(
        stack.port, KEYS.vision_user, UserObservation, settings=bus
    )
    touch: Probe[ContactEvent] = Probe(
        stack.port, KEYS.perception_contact, ContactEvent, settings=bus
    )
    felt: Probe[GestureEstimate] = Probe(
        stack.port, KEYS.perception_gesture, GestureEstimate, settings=bus
    )
    states: Probe[BehaviorState] = Probe(
        stack.port, KEYS.behavior_state, BehaviorState, settings=bus
    )
    try:
        try:
            wait_for("replayed chest samples", lambda: len(chest.snapshot()) > 450, 120)
            wait_for("replayed users", lambda: len(users.snapshot()) > 30, 60)
            wait_for(
                "behavior acting on the replay",
                lambda: {s.state for s in states.snapshot()} & HOLDING,
                120,
            )
            # the recorded hugs were cut short by the faults: contact, if not always a whole
            # gesture window of it
            wait_for(
                "perception feeling the replayed touch",
                lambda: any(c.on for c in touch.snapshot()),
                120,
            )
        except AssertionError as exc:
            raise AssertionError(f"{exc}\n{stack.logs()}") from None
        labels = {g.label for g in felt.snapshot()}
        seen = sorted({s.state for s in states.snapshot()})
        say(f"replay: perception felt {sorted(labels)}; behavior went through {seen}")
    finally:
        for probe in (chest, users, touch, felt, states):
            probe.close()


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-v"]))
