"""``huggiebot router``: a Zenoh router in a Python session (deployments may use zenohd)."""

from __future__ import annotations

import argparse
import dataclasses
import logging

from common import logs
from common.config import Source
from common.runtime import Service, ServiceSettings

log = logging.getLogger("huggiebot.router")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Run a Zenoh router. Services in client mode (HUGGIEBOT_MODE=client) and peers that "
        "connect to it exchange data through it. Listens on tcp/127.0.0.1:<port> by default; "
        "use --listen tcp/0.0.0.0:7447 to serve other hosts."
    )


def run(args: argparse.Namespace, source: Source) -> int:
    settings = ServiceSettings.load(source)
    settings = dataclasses.replace(settings, bus=dataclasses.replace(settings.bus, mode="router"))
    logs.setup("router", settings.log)
    service = Service("router", settings)

    def detail() -> dict[str, int | float | str | bool | None]:
        if service.session is None:
            return {}
        info = service.session.info
        return {"peers": len(list(info.peers_zid())), "routers": len(list(info.routers_zid()))}

    service.status_detail = detail
    service.on_start(lambda: log.info("router up on %s", list(settings.bus.listen_endpoints())))
    return service.run()
