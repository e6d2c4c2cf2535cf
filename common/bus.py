"""Opening a Zenoh session from BusSettings."""

from __future__ import annotations

import json
import logging
import threading
import time

import zenoh

from common.config import BusSettings

log = logging.getLogger("huggiebot.bus")


class BusUnavailableError(RuntimeError):
    """No session could be opened (client mode with no router, with no_router = exit)."""


def zenoh_config(settings: BusSettings) -> zenoh.Config:
    """The Zenoh configuration for our settings: explicit endpoints, no surprises."""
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
    return conf


def open_session(settings: BusSettings, stop: threading.Event | None = None) -> zenoh.Session:
    """Open a session; in client mode wait for a router (or fail, by ``no_router``)."""
    attempt = 0
    while True:
        attempt += 1
        try:
            session = zenoh.open(zenoh_config(settings))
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
            "bus open: %s mode, listen %s, connect %s, robot %s",
            settings.mode,
            list(settings.listen_endpoints()),
            list(settings.connect_endpoints()),
            settings.robot,
        )
        return session
