"""``huggiebot certs``: a development CA and one certificate per identity, for a secure bus."""

from __future__ import annotations

import argparse
from pathlib import Path

from common import access
from common.config import Source


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Make a folder of development certificates for the secure bus: ca.pem (and ca.key, "
        "keep it private), and <identity>.pem/.key for every identity of the access table "
        f"({', '.join(access.IDENTITIES)}). The router's certificate names the hosts clients "
        "dial it by. An existing CA and existing identities are kept, so running it again only "
        "adds what is missing. Point every process at the folder with HUGGIEBOT_CERTS (and "
        "HUGGIEBOT_MODE=client); 'huggiebot config acl' shows who may do what. A deployment "
        "should make its own CA and keep its key off the robot."
    )
    parser.add_argument("folder", type=Path, help="where to write the files")
    parser.add_argument(
        "--hosts",
        default=",".join(("localhost", "127.0.0.1")),
        help="comma-separated names and addresses of the router (default localhost,127.0.0.1)",
    )
    parser.add_argument(
        "--identity",
        action="append",
        dest="identities",
        help="only this identity (repeatable; default: all of the access table)",
    )
    parser.add_argument("--days", type=int, default=825, help="validity in days (default 825)")


def run(args: argparse.Namespace, source: Source) -> int:
    from common import certs

    hosts = [h.strip() for h in args.hosts.split(",") if h.strip()]
    identities = args.identities or list(access.IDENTITIES)
    written = certs.make_folder(args.folder, identities, hosts, args.days)
    kept = [i for i in identities if i not in written]
    print(f"{args.folder}: wrote {', '.join(written) or 'nothing'}")
    if kept:
        print(f"kept the existing {', '.join(kept)} (delete their files to re-issue them)")
    print(f"use it: HUGGIEBOT_CERTS={args.folder} HUGGIEBOT_MODE=client huggiebot <service>")
    return 0
