"""Where the view's data goes: an .rrd file, a native viewer, or the web viewer.

The viewers are the ``rerun`` command that ships in the rerun-sdk wheel, started with
``--bind 127.0.0.1`` so that nothing listens beyond this host: the SDK's own ``serve_grpc`` and
``serve_web_viewer`` listen on every interface (0.0.0.0) and take no address. The SDK then
streams to that process with ``connect_grpc``.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import socket
import subprocess
import time
import urllib.parse
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from common import processes

LOOPBACK = "127.0.0.1"
START_TIMEOUT_S = 20.0


class SinkError(RuntimeError):
    """A viewer that could not be started or reached."""


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def rerun_command() -> str:
    """The wheel's ``rerun`` binary itself, else the ``rerun`` on PATH.

    Not the wheel's ``bin/rerun`` script: it runs the binary as its child, which would outlive
    a ``stop`` of the script."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        binary = Path(spec.origin).parent / "rerun"
        if binary.is_file():
            return str(binary)
    found = shutil.which("rerun")
    if found is None:
        raise SinkError("no 'rerun' command: install the 'view' extra (rerun-sdk)")
    return found


def grpc_url(port: int) -> str:
    return f"rerun+http://{LOOPBACK}:{port}/proxy"


def web_url(web_port: int, grpc_port: int) -> str:
    return f"http://{LOOPBACK}:{web_port}/?url={urllib.parse.quote(grpc_url(grpc_port), safe='')}"


def port_open(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((LOOPBACK, port)) == 0


def _wait_for(ports: list[int], proc: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while not all(port_open(p) for p in ports):
        if proc.poll() is not None:
            raise SinkError(f"the rerun viewer exited with code {proc.returncode}")
        if time.monotonic() > deadline:
            proc.terminate()
            raise SinkError(f"the rerun viewer did not open port(s) {ports} in {START_TIMEOUT_S} s")
        time.sleep(0.1)


def save(path: Path, blueprint: rrb.Blueprint) -> None:
    if not path.parent.is_dir():
        raise SinkError(f"{path}: no folder {path.parent}")
    rr.save(path, default_blueprint=blueprint)


def spawn(grpc_port: int, memory_limit: str, blueprint: rrb.Blueprint) -> None:
    """A native viewer window (left running when we exit), or the one already on the port."""
    if not port_open(grpc_port):
        args = [rerun_command(), "--bind", LOOPBACK, "--port", str(grpc_port)]
        proc = subprocess.Popen(
            [*args, "--memory-limit", memory_limit, "--expect-data-soon"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        _wait_for([grpc_port], proc)
    rr.connect_grpc(grpc_url(grpc_port), default_blueprint=blueprint)


def serve_web(
    grpc_port: int, web_port: int, memory_limit: str, blueprint: rrb.Blueprint
) -> tuple[subprocess.Popen[bytes], str]:
    """The web viewer and its gRPC server in one ``rerun`` process; returns it and the URL
    to open. The server keeps up to ``memory_limit`` of data for viewers that join later."""
    for port in (grpc_port, web_port):
        if port_open(port):
            raise SinkError(f"port {port} on {LOOPBACK} is taken (choose another)")
    proc = subprocess.Popen(
        [
            rerun_command(),
            "--serve-web",
            "--bind",
            LOOPBACK,
            "--port",
            str(grpc_port),
            "--web-viewer-port",
            str(web_port),
            "--server-memory-limit",
            memory_limit,
        ],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    _wait_for([grpc_port, web_port], proc)
    rr.connect_grpc(grpc_url(grpc_port), default_blueprint=blueprint)
    return proc, web_url(web_port, grpc_port)


def stop(proc: subprocess.Popen[bytes]) -> None:
    """End a viewer process this run started (the web server), bounded."""
    processes.stop(proc, timeout_s=5)
