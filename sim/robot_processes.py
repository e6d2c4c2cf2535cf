"""The robot's processes in ``huggiebot sim``: which services, in what order, on which bus.

The services run unchanged, as ``python -m common.cli <service>`` children of the launcher,
and meet it on its own bus whatever layer configured that (``bus_env``). The order matters:
on the secure bus the router comes first (every process is its client), then the recorder
if one is wanted (to hear everything from the start, and be stopped last so its file is
complete), then the chest (sensor, perception), then the rest of the robot and its pages.
Without a camera (``huggiebot sim --no-camera``) the ``vision`` child is vision's stand-in
(``sim/camera/stand_in.py``), not ``huggiebot vision``: the same name and identity, so the
robot and the fault tests meet it where they meet vision.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import socket
import sys
from collections.abc import Collection
from pathlib import Path

from common.config import ConfigError
from common.runtime import ServiceSettings
from sim.supervisor import Child

log = logging.getLogger("huggiebot.sim")

RECORDER_STOP_S = 30.0  # time for the recorder to write what it holds and finish the file
FACE_PORT, CONSOLE_PORT = 8470, 8471  # the pages' ports, or the next free ones
CLI = [sys.executable, "-m", "common.cli"]
CONTACTS_FILE = "contacts.jsonl"
"""In the run's folder: every change of the arms' contact with the person, from arms-sim's
own process, so a time to free can be read when the bus itself is down."""
STAND_IN = [sys.executable, "-m", "sim.camera.stand_in"]


def robot_children(
    settings: ServiceSettings,
    workdir: Path,
    *,
    board_port: str,
    model: Path,
    only_chest: bool,
    face: bool,
    console: bool,
    recording: Path | None,
    wizard: bool = False,
    camera: bool = True,
) -> list[Child]:
    """The children in start order, each logging to ``workdir/<name>.log``; with ``wizard``
    the behavior runs in Wizard-of-Oz mode (an operator answers, ``huggiebot wizard``);
    without ``camera``, vision's stand-in runs as ``vision``."""
    wanted = [
        ("sensor", ["sensor", "--port", board_port]),
        ("perception", ["perception", "--model", str(model)]),
    ]
    if not only_chest:
        wanted += [
            ("vision", ["vision", "bus"]),
            ("arms-sim", ["arms-sim", "--contacts", str(workdir / CONTACTS_FILE)]),
            ("arms", ["arms"]),
            ("behavior", ["behavior", "--wizard"] if wizard else ["behavior"]),
        ]
        pages = [("face", FACE_PORT, face), ("console", CONSOLE_PORT, console)]
        chosen: set[int] = set()  # a page does not listen yet when the next one's port is chosen
        for name, preferred, wanted_page in pages:
            if wanted_page:
                port = page_port(preferred, taken=chosen)
                chosen.add(port)
                address = f"127.0.0.1:{port}"
                wanted.append((name, [name, "--http", address]))
                log.info("%s page: http://%s/", name, address)
    if settings.bus.secure:
        wanted.insert(0, ("router", ["router"]))
    env = {**os.environ, **bus_env(settings)}
    commands = {name: [*CLI, *argv] for name, argv in wanted}
    if not camera and "vision" in commands:
        commands["vision"] = STAND_IN
    children = [Child(name, cmd, env, workdir / f"{name}.log") for name, cmd in commands.items()]
    if recording is not None:  # after the router, before everything else: stopped last
        recorder = Child(
            "record",
            [*CLI, "record", "-o", str(recording)],
            env,
            workdir / "record.log",
            restart=False,
            stop_timeout_s=RECORDER_STOP_S,
        )
        children.insert(1 if settings.bus.secure else 0, recorder)
    return children


def page_port(preferred: int, tries: int = 20, taken: Collection[int] = ()) -> int:
    """``preferred`` if nobody listens on it on loopback, else the next free port after it
    (another simulation may be running); never one of ``taken`` (given to another page)."""
    for port in range(preferred, preferred + tries):
        if port in taken:
            continue
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise ConfigError(f"no free port for a web page in {preferred}-{preferred + tries - 1}")


def mcap_name(path: Path) -> Path:
    """Where ``huggiebot record -o`` writes: the name with .mcap added if missing."""
    path = path.resolve()
    return path if path.suffix == ".mcap" else path.with_name(path.name + ".mcap")


def bus_env(settings: ServiceSettings) -> dict[str, str]:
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


def secure(settings: ServiceSettings, folder: Path) -> ServiceSettings:
    """Development certificates for every identity, and every process a client of the router."""
    from common import access, certs

    certs.make_folder(folder, access.IDENTITIES)
    bus = dataclasses.replace(settings.bus, mode="client", certs=folder, connect=None)
    log.info("secure bus: mutual TLS and the access table; certificates in %s", folder)
    return dataclasses.replace(settings, bus=bus)
