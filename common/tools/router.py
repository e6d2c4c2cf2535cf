"""``huggiebot router``: a Zenoh router in a Python session (deployments may use zenohd)."""

from __future__ import annotations

import argparse
import logging

from common import logs
from common.config import Source
from common.runtime import Service, ServiceSettings

log = logging.getLogger("huggiebot.router")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Run a Zenoh router. Services in client mode (HUGGIEBOT_MODE=client) and peers that "
        "connect to it exchange data through it. Listens on tcp/127.0.0.1:<port> by default; "
        "use --listen tcp/0.0.0.0:7447 to serve other hosts. With HUGGIEBOT_CERTS set it "
        "listens on tls/ only, demands a certificate signed by the folder's CA from every "
        "client, and enforces the access table (huggiebot config acl): deny by default."
    )


def run(args: argparse.Namespace, source: Source) -> int:
    bus = {**source.overrides.get("bus", {}), "mode": "router"}  # whatever the env says
    settings = ServiceSettings.load(source.with_section("bus", bus))
    logs.setup("router", settings.log)
    service = Service("router", settings)

    def detail() -> dict[str, int | float | str | bool | None]:
        if service.session is None:
            return {}
        info = service.session.info
        return {"peers": len(list(info.peers_zid())), "routers": len(list(info.routers_zid()))}

    service.status_detail = detail

    def up() -> None:
        log.info("router up on %s", list(settings.bus.listen_endpoints()))
        if settings.bus.secure:
            from common import access

            acl = access.zenoh_acl(settings.bus.robot)
            log.info(
                "mutual TLS with certificates from %s; access control: deny by default, %d "
                "rules for %d identities (huggiebot config acl)",
                settings.bus.certs,
                len(acl["rules"]),
                len(acl["subjects"]),
            )

    service.on_start(up)
    return service.run()
