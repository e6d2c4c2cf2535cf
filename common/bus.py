"""Opening a Zenoh session from BusSettings."""

from __future__ import annotations

import json
import logging
import threading
import time

import zenoh

from common.config import BusSettings, ConfigError

log = logging.getLogger("huggiebot.bus")
ROUTER_IDENTITY = "router"
_said_open = threading.Event()  # the open-bus note is logged once per process


class BusUnavailableError(RuntimeError):
    """No session could be opened (client mode with no router, with no_router = exit)."""


def zenoh_config(settings: BusSettings, identity: str = ROUTER_IDENTITY) -> zenoh.Config:
    """The Zenoh configuration for our settings: explicit endpoints, no surprises.

    With ``certs`` set, links are mutual TLS: a router presents ``router.pem`` and demands a
    client certificate signed by ``ca.pem``; anyone else presents ``<identity>.pem``. A router
    also enforces the access table of ``common.access`` (deny by default).
    """
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(settings.mode))
    conf.insert_json5("listen/endpoints", json.dumps(list(settings.listen_endpoints())))
    conf.insert_json5("connect/endpoints", json.dumps(list(settings.connect_endpoints())))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast))
    conf.insert_json5("transport/link/tx/lease", json.dumps(settings.lease_ms))
    # A peer that cannot take the rendezvous port (another peer holds it) still joins through
    # it; a peer or router whose connect endpoint is down keeps trying in the background.
    conf.insert_json5("listen/exit_on_failure", "false")
    if settings.mode != "client":
        conf.insert_json5("connect/exit_on_failure", "false")
        conf.insert_json5("connect/timeout_ms", "0")
    else:
        conf.insert_json5("connect/timeout_ms", json.dumps(int(settings.retry_s * 1000)))
    if settings.certs is not None:
        _tls(conf, settings, identity)
    return conf


def certificate_files(settings: BusSettings, identity: str) -> dict[str, str]:
    """The TLS files this process needs, checked to exist (a clear error if not)."""
    assert settings.certs is not None
    own = ROUTER_IDENTITY if settings.mode == "router" else identity
    files = {
        "root_ca_certificate": settings.certs / "ca.pem",
        "key": settings.certs / f"{own}.key",
        "certificate": settings.certs / f"{own}.pem",
    }
    missing = [str(p) for p in files.values() if not p.is_file()]
    if missing:
        raise ConfigError(
            f"bus certs: {', '.join(missing)} not found; make a development set with "
            f"'huggiebot certs {settings.certs}' or mount the deployment's own"
        )
    return {name: str(path) for name, path in files.items()}


def _tls(conf: zenoh.Config, settings: BusSettings, identity: str) -> None:
    files = certificate_files(settings, identity)
    side = "listen" if settings.mode == "router" else "connect"
    conf.insert_json5(
        "transport/link/tls/root_ca_certificate", json.dumps(files["root_ca_certificate"])
    )
    conf.insert_json5(f"transport/link/tls/{side}_private_key", json.dumps(files["key"]))
    conf.insert_json5(f"transport/link/tls/{side}_certificate", json.dumps(files["certificate"]))
    conf.insert_json5("transport/link/tls/enable_mtls", "true")
    if settings.mode == "router":
        from common.access import zenoh_acl

        conf.insert_json5("access_control", json.dumps(zenoh_acl(settings.robot)))


def _say_once_if_open(settings: BusSettings) -> None:
    if settings.certs is None and not _said_open.is_set():
        _said_open.set()
        log.info(
            "the bus is open: no TLS, no access control. Fine on loopback for development; "
            "on a robot's network set bus certs (README, Security)"
        )


def open_session(
    settings: BusSettings, stop: threading.Event | None = None, identity: str = "observer"
) -> zenoh.Session:
    """Open a session; in client mode wait for a router (or fail, by ``no_router``).

    ``identity`` names the certificate on a secure bus unless the settings name one.
    """
    identity = settings.identity or identity
    zenoh_config(settings, identity)  # a configuration error shows before any retry
    _say_once_if_open(settings)
    attempt = 0
    while True:
        attempt += 1
        try:
            session = zenoh.open(zenoh_config(settings, identity))
        except zenoh.ZError as exc:
            if settings.mode != "client":
                raise BusUnavailableError(f"cannot open a Zenoh {settings.mode}: {exc}") from None
            where = ", ".join(settings.connect_endpoints()) or "(no endpoint configured)"
            if settings.no_router == "exit":
                raise BusUnavailableError(
                    f"client mode: no Zenoh router reachable at {where}. Start one with "
                    "'huggiebot router', point HUGGIEBOT_CONNECT at it, or use HUGGIEBOT_MODE=peer"
                ) from None
            log.warning(
                "client mode: no Zenoh router reachable at %s (attempt %d); retrying in %.1f s",
                where,
                attempt,
                settings.retry_s,
            )
            if stop is not None and stop.wait(settings.retry_s):
                raise BusUnavailableError("stopped while waiting for a router") from None
            if stop is None:
                time.sleep(settings.retry_s)
            continue
        log.info(
            "bus open: %s mode, listen %s, connect %s, robot %s%s",
            settings.mode,
            list(settings.listen_endpoints()),
            list(settings.connect_endpoints()),
            settings.robot,
            f", mutual TLS as {identity}" if settings.certs is not None else "",
        )
        return session
