"""A Docker Engine of the test's own: Debian's dockerd with its own data root, exec root, pid
file and socket, no bridge and no iptables (every container uses the host's network, so no
address but loopback is ever used), and a base image built locally (no registry is reachable).

The data root is a cache kept between runs (images and build layers:
``HUGGIEBOT_DOCKER_CACHE``, default /var/cache/huggiebot-docker); everything else the engine
made, and the engine itself, goes when the test ends.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import docker

from common import processes
from tests.helpers.procs import wait_until

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "scripts"))
from debian_rootfs import ensure_packages, ensure_rootfs, find, network_ca  # noqa: E402

CACHE = Path(os.environ.get("HUGGIEBOT_DOCKER_CACHE", "/var/cache/huggiebot-docker"))
RUN = Path("/run/huggiebot-docker-test")
BASE_IMAGE = "huggiebot-base:bookworm"
RAW_IMAGE = "huggiebot-base-raw"  # the root file system as imported, before the CA layer
ENGINE_START_S = 60.0
ENGINE_STOP_S = 30.0


def say(text: str) -> None:
    print(f"docker-test: {text}", file=sys.stderr, flush=True)


class Engine:
    """dockerd started and stopped by us, and a client of it (the docker SDK)."""

    def __init__(self) -> None:
        self.socket = RUN / "docker.sock"
        self.pidfile = RUN / "docker.pid"
        self.host = f"unix://{self.socket}"
        self.log = CACHE / "dockerd.log"
        self.proc: subprocess.Popen[bytes] | None = None
        self.client: docker.DockerClient | None = None

    def start(self) -> docker.DockerClient:
        ensure_packages(say, ("dockerd", "docker.io"), ("docker-compose", "docker-compose"))
        self._stop_leftover()
        (CACHE / "data").mkdir(parents=True, exist_ok=True)
        RUN.mkdir(parents=True, exist_ok=True)
        with open(self.log, "ab") as out:
            self.proc = subprocess.Popen(
                [
                    find("dockerd") or "dockerd",
                    f"--data-root={CACHE / 'data'}",
                    f"--exec-root={RUN / 'exec'}",
                    f"--pidfile={self.pidfile}",
                    f"--host={self.host}",
                    "--bridge=none",
                    "--iptables=false",
                    "--ip6tables=false",
                    "--storage-driver=overlay2",
                    "--containerd-namespace=huggiebot-test",  # apart from a system containerd's
                    "--containerd-plugins-namespace=huggiebot-test-plugins",
                ],
                stdout=out,
                stderr=out,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        deadline = time.monotonic() + ENGINE_START_S
        while True:
            with contextlib.suppress(docker.errors.DockerException, OSError):
                client = docker.DockerClient(base_url=self.host, timeout=600)
                if client.ping():
                    break
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"dockerd did not start; its log: {self.log}")
            time.sleep(0.2)
        self.client = client
        self._remove_leftovers(client)
        say(f"engine {client.version()['Version']} on {self.host} (data root {CACHE / 'data'})")
        return client

    @staticmethod
    def _remove_leftovers(client: docker.DockerClient) -> None:
        """Containers and volumes an interrupted run left in the cached data root: their
        restart policy would bring an old robot back to life beside the new one."""
        for container in client.containers.list(all=True):
            say(f"removing a leftover container {container.name}")
            container.remove(force=True)
        client.volumes.prune()

    def _stop_leftover(self) -> None:
        """A dockerd an interrupted run left behind (its pid file names it)."""
        with contextlib.suppress(FileNotFoundError, ValueError, ProcessLookupError):
            pid = int(self.pidfile.read_text())
            os.kill(pid, signal.SIGTERM)
            deadline = time.monotonic() + ENGINE_STOP_S
            while time.monotonic() < deadline:
                os.kill(pid, 0)
                time.sleep(0.2)
            os.kill(pid, signal.SIGKILL)

    def stop(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.proc is not None:
            processes.stop(self.proc, timeout_s=ENGINE_STOP_S)
        for line in reversed(Path("/proc/mounts").read_text().splitlines()):
            where = line.split()[1]  # dockerd leaves its network namespace mounted here
            if where.startswith(f"{RUN}/"):
                subprocess.run(["umount", "-l", where], check=False)
        shutil.rmtree(RUN, ignore_errors=True)

    def env(self) -> dict[str, str]:
        return {**os.environ, "DOCKER_HOST": self.host}


def ensure_base_image(client: docker.DockerClient) -> str:
    """Debian bookworm with Debian's python3 (the fresh-machine test's root file system), with
    this network's CA certificates trusted, as ``BASE_IMAGE``."""
    with contextlib.suppress(docker.errors.ImageNotFound):
        client.images.get(BASE_IMAGE)
        return BASE_IMAGE
    rootfs = ensure_rootfs(say)
    say(f"importing {rootfs} as the base image")
    with open(rootfs, "rb") as tar:
        client.api.import_image_from_data(tar, repository=RAW_IMAGE, tag="bookworm")
    with tempfile.TemporaryDirectory() as tmp:
        context = Path(tmp)
        lines = [f"FROM {RAW_IMAGE}:bookworm"]
        certs = network_ca()
        for cert in certs:
            shutil.copy(cert, context / cert.name)
        if certs:
            lines += ["COPY *.crt /usr/local/share/ca-certificates/", "RUN update-ca-certificates"]
        (context / "Dockerfile").write_text("\n".join(lines) + "\n")
        client.images.build(path=str(context), tag=BASE_IMAGE, rm=True)
    return BASE_IMAGE


def folder_from(container: object, path: str, into: Path) -> Path:
    """A folder copied out of a container (``docker cp``), e.g. the certificates volume."""
    stream, _ = container.get_archive(path)  # type: ignore[attr-defined]
    with tarfile.open(fileobj=io.BytesIO(b"".join(stream))) as tar:
        extract_plain(tar, into)
    return into / Path(path).name


def extract_plain(tar: tarfile.TarFile, into: Path) -> None:
    """Only folders and plain files, each inside ``into``, with no set-id bits: what
    ``filter="data"`` allows, done by hand because that filter came in Python 3.11.4 and the
    project promises 3.11.0. Anything else (a link, a device, a path out of ``into``) is refused
    before a byte is written."""
    root = into.resolve()
    members = tar.getmembers()
    for member in members:
        target = (root / member.name).resolve()
        if not (member.isfile() or member.isdir()):
            raise ValueError(f"refusing {member.name!r}: not a plain file or folder")
        if target != root and root not in target.parents:
            raise ValueError(f"refusing {member.name!r}: outside {root}")
    for member in members:
        target = root / member.name
        if member.isdir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        source = tar.extractfile(member)
        assert source is not None  # a plain file always has its bytes
        with source, open(target, "wb") as out:
            shutil.copyfileobj(source, out)
        target.chmod(member.mode & 0o777)


def wait_for(
    what: str, check: Callable[[], object], timeout_s: float, poll_s: float = 0.5
) -> object:
    """``wait_until`` that names what it waited for."""
    try:
        return wait_until(check, timeout_s, poll_s)
    except AssertionError:
        raise AssertionError(f"{what}: not within {timeout_s:.0f} s") from None
