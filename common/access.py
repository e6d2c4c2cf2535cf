"""Who publishes and who reads each key: declared once, the router's access table made from it.

Every key of the key map (``common.keys``) appears here with the identities that may put on it
and the identities that may read it. An identity is the common name on a process's certificate;
by default a service's certificate is named after the service. ``zenoh_acl`` turns the
declaration into Zenoh's ``access_control`` section (deny by default), which a router enforces
on every client that reaches it over mutual TLS; ``huggiebot config acl`` prints it.

What the rules say, in the flows a router sees:

- a publisher's session may send ``put`` (ingress) on its keys, and learn who listens
  (subscriber declarations, egress, for the whole robot: a subscription on ``status/*`` must
  reach every service that publishes a status, and knowing who listens reveals no data);
- a reader's session may declare a subscriber (ingress) and be sent ``put`` (egress);
- every service holds its own liveliness token (``alive/<name>``), publishes its own status
  (``status/<name>``) and, for behavior and perception, its own heartbeat;
- watchers of liveliness may declare liveliness subscribers and queries (ingress) and be sent
  tokens and replies (egress).

So a process holding the perception certificate cannot put on ``arms/command``: the router
drops the message before any subscriber sees it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from common.keys import ROOT
from common.messages import ARMS

# identities (certificate common names)
SENSOR = "sensor"
VISION = "vision"
PERCEPTION = "perception"
BEHAVIOR = "behavior"
ARMS_SERVICE = "arms"
DRIVER = "arms-sim"
"""The arm driver: the simulated one today; a Kinova bridge takes the same identity's place."""
WORLD = "sim"
"""The simulated world in ``huggiebot sim``: the camera, the chest board's signal, the person."""
CAMERA = "camera-sim"
WIZARD = "wizard"
CONSOLE = "console"
"""The operator's web page (``huggiebot console``): the wizard's rights, in a browser."""
FACE = "face"
"""The robot's face and voice (``huggiebot face``)."""
OPERATOR = "operator"
"""A person at the robot (``huggiebot operator estop|reset``): the only one, with the console,
who may reset the arms after an emergency stop."""
OBSERVER = "observer"
"""Tools that only look (``bus list``, ``bus echo``): they read everything and put nothing."""
ROUTER = "router"

SERVICES = (
    SENSOR,
    VISION,
    PERCEPTION,
    BEHAVIOR,
    ARMS_SERVICE,
    DRIVER,
    WORLD,
    CAMERA,
    WIZARD,
    CONSOLE,
    FACE,
    ROUTER,
)
"""Identities that announce themselves (liveliness token, status)."""
IDENTITIES = (*SERVICES, OPERATOR, OBSERVER)

EVERYONE = "*"


@dataclass(frozen=True)
class Route:
    """One key (relative to ``huggiebot/<robot>/``), who may put on it, who may read it."""

    key: str
    publishers: tuple[str, ...]
    readers: tuple[str, ...]
    why: str


def _driver_keys(side: str) -> list[str]:
    return [f"driver/arms/{arm}/{side}" for arm in ARMS]


def _status_readers(service: str) -> tuple[str, ...]:
    """Behavior and the world watch every service; the face and the console read behavior's
    (its phase, for a page opened after behavior's last change, and its mode)."""
    pages = (CONSOLE, FACE) if service == BEHAVIOR else ()
    return (BEHAVIOR, WORLD, *pages, OBSERVER)


ROUTES: tuple[Route, ...] = (
    Route("chest/sample", (SENSOR,), (PERCEPTION, CONSOLE, OBSERVER), "the chest board's readings"),
    Route("chest/status", (SENSOR,), (BEHAVIOR, WORLD, OBSERVER), "the board's link and rate"),
    Route("camera/depth", (WORLD, CAMERA), (VISION, OBSERVER), "depth frames"),
    Route("vision/user", (VISION,), (BEHAVIOR, FACE, CONSOLE, OBSERVER), "the attended person"),
    Route("vision/preview", (VISION,), (OBSERVER,), "a JPEG of what vision sees"),
    Route(
        "perception/contact", (PERCEPTION,), (BEHAVIOR, CONSOLE, OBSERVER), "contact on the torso"
    ),
    Route(
        "perception/gesture",
        (PERCEPTION,),
        (BEHAVIOR, WORLD, CONSOLE, OBSERVER),
        "the gesture felt",
    ),
    Route("behavior/state", (BEHAVIOR,), (WORLD, WIZARD, CONSOLE, FACE, OBSERVER), "the hug state"),
    Route(
        "behavior/decision",
        (BEHAVIOR,),
        (WIZARD, CONSOLE, OBSERVER),
        "each response and its draw",
    ),
    Route("behavior/say", (BEHAVIOR,), (WORLD, FACE, OBSERVER), "what the robot says"),
    Route("behavior/wizard", (WIZARD, CONSOLE), (BEHAVIOR, OBSERVER), "the operator's requests"),
    Route(
        "behavior/wizard/reply",
        (BEHAVIOR,),
        (WIZARD, CONSOLE, OBSERVER),
        "each request carried out or refused, and why",
    ),
    Route("arms/command", (BEHAVIOR,), (ARMS_SERVICE, OBSERVER), "what the arms are to do"),
    Route(
        "arms/operator",
        (CONSOLE, OPERATOR),
        (ARMS_SERVICE, OBSERVER),
        "a person's emergency stop, and the reset that alone ends one",
    ),
    Route("arms/state", (ARMS_SERVICE,), (OBSERVER,), "joint angles and torques"),
    Route(
        "arms/event",
        (ARMS_SERVICE,),
        (BEHAVIOR, WORLD, CONSOLE, OPERATOR, OBSERVER),
        "accepted, refused, stopped, reset, ...",
    ),
    *(
        Route(k, (ARMS_SERVICE,), (DRIVER, OBSERVER), "joint velocities to the driver")
        for k in _driver_keys("command")
    ),
    *(
        Route(k, (DRIVER,), (ARMS_SERVICE, OBSERVER), "joint feedback from the driver")
        for k in _driver_keys("feedback")
    ),
    Route("sim/person", (WORLD,), (DRIVER, OBSERVER), "the simulated torso"),
    Route(
        "sim/truth",
        (WORLD, DRIVER, CAMERA),
        (WORLD, VISION, OBSERVER),
        "what really happened; vision's stand-in (huggiebot sim --no-camera) reads the people",
    ),
    Route("heartbeat/behavior", (BEHAVIOR,), (ARMS_SERVICE, OBSERVER), "the arms' watchdog"),
    Route("heartbeat/perception", (PERCEPTION,), (BEHAVIOR, OBSERVER), "perception is working"),
    *(Route(f"status/{s}", (s,), _status_readers(s), "health") for s in SERVICES),
    *(Route(f"alive/{s}", (s,), (EVERYONE,), "liveliness") for s in SERVICES),
)
"""Every key of the robot, with its publishers and readers."""


def published_by(identity: str) -> list[str]:
    return [r.key for r in ROUTES if identity in r.publishers]


def read_by(identity: str) -> list[str]:
    return [r.key for r in ROUTES if identity in r.readers or EVERYONE in r.readers]


def _relative(robot: str, key: str) -> str | None:
    prefix = f"{ROOT}/{robot}/"
    return key.removeprefix(prefix) if key.startswith(prefix) else None


def may_put(identity: str, robot: str, key: str) -> bool:
    """Whether the declaration lets ``identity`` put on the concrete ``key``."""
    rel = _relative(robot, key)
    return rel is not None and rel in published_by(identity)


def _full(robot: str, keys: Iterable[str]) -> list[str]:
    return [f"{ROOT}/{robot}/{k}" for k in keys]


def zenoh_acl(robot: str) -> dict[str, Any]:
    """Zenoh's ``access_control`` section for one robot: deny unless declared above."""
    rules: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    alive = _full(robot, ["alive/*"])
    every = _full(robot, ["**"])
    for identity in IDENTITIES:
        if identity == ROUTER:  # the router's own session is not checked by itself
            continue
        ids = []
        puts = [k for k in published_by(identity) if not k.startswith("alive/")]
        if puts:
            keys = _full(robot, puts)
            rules.append(_rule(f"{identity}-put", ["put"], ["ingress"], keys))
            rules.append(_rule(f"{identity}-listeners", ["declare_subscriber"], ["egress"], every))
            ids += [f"{identity}-put", f"{identity}-listeners"]
        if identity in SERVICES:
            token = _full(robot, [f"alive/{identity}"])
            rules.append(_rule(f"{identity}-token", ["liveliness_token"], ["ingress"], token))
            ids.append(f"{identity}-token")
        reads = _patterns(identity, [k for k in read_by(identity) if not k.startswith("alive/")])
        if reads:
            keys = _full(robot, reads)
            rules.append(_rule(f"{identity}-sub", ["declare_subscriber"], ["ingress"], keys))
            rules.append(_rule(f"{identity}-read", ["put"], ["egress"], keys))
            ids += [f"{identity}-sub", f"{identity}-read"]
        rules.append(
            _rule(
                f"{identity}-watch",
                ["declare_liveliness_subscriber", "liveliness_query"],
                ["ingress"],
                alive,
            )
        )
        rules.append(_rule(f"{identity}-seen", ["liveliness_token", "reply"], ["egress"], alive))
        ids += [f"{identity}-watch", f"{identity}-seen"]
        subjects.append({"id": identity, "cert_common_names": [identity]})
        policies.append({"id": identity, "rules": ids, "subjects": [identity]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def _patterns(identity: str, reads: list[str]) -> list[str]:
    """The key expressions an identity subscribes with: a wildcard where it reads a family
    whole (a subscription on ``status/*`` is allowed only by a rule that covers it)."""
    if identity == OBSERVER:
        return ["**"]
    statuses = {f"status/{s}" for s in SERVICES}
    if statuses <= set(reads):
        reads = [k for k in reads if k not in statuses] + ["status/*"]
    return reads


def _rule(rule_id: str, messages: list[str], flows: list[str], keys: list[str]) -> dict[str, Any]:
    return {
        "id": rule_id,
        "permission": "allow",
        "flows": flows,
        "messages": messages,
        "key_exprs": keys,
    }


def table() -> str:
    """The declaration as a Markdown table, for people."""
    lines = ["| key | published by | read by | what |", "|---|---|---|---|"]
    for r in ROUTES:
        readers = "everyone" if EVERYONE in r.readers else ", ".join(r.readers)
        lines.append(f"| `{r.key}` | {', '.join(r.publishers)} | {readers} | {r.why} |")
    return "\n".join(lines)
