"""A minimal Debian bookworm with only Debian's python3 and ca-certificates, cached as a tarball.

What a fresh Debian 12 with the system's Python has (no pip, no venv module, no uv). Made with
debootstrap from Debian's archive once, then kept (HUGGIEBOT_FRESH_CACHE, default
/var/cache/huggiebot-fresh): ``scripts/fresh-machine-test`` unpacks it as a chroot, and
``scripts/docker-test`` imports it as the images' base. Standard library only; needs root.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

CACHE = Path(os.environ.get("HUGGIEBOT_FRESH_CACHE", "/var/cache/huggiebot-fresh"))
MIRROR = os.environ.get("HUGGIEBOT_DEBIAN_MIRROR", "http://deb.debian.org/debian")
SUITE = "bookworm"
PACKAGES = ["python3", "ca-certificates"]
ROOTFS = CACHE / f"{SUITE}-python3.tar"
NETWORK_CA = Path("/usr/local/share/ca-certificates")
"""Where Debian keeps a network's own CA certificates (a network that inspects TLS has its CA
on every machine in it): trusted in the chroot and the images as on the host."""


def network_ca() -> list[Path]:
    return sorted(NETWORK_CA.glob("*.crt"))


def _run(*args: str, **kwargs: object) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(list(args), check=True, **kwargs)  # type: ignore[call-overload]


def find(command: str) -> str | None:
    """A command's path, looking in the sbin folders too (not on every root's PATH)."""
    return shutil.which(command, path=f"{os.environ.get('PATH', '')}:/usr/sbin:/sbin")


def ensure_packages(say: Callable[[str], None], *commands: tuple[str, str]) -> None:
    """Install each (command, Debian package) whose command is missing."""
    missing = [package for command, package in commands if not find(command)]
    if not missing:
        return
    say(f"installing {', '.join(missing)} from Debian")
    quiet = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    _run("apt-get", "update", "-qq", env=quiet)
    _run("apt-get", "install", "-y", "-qq", *missing, stdout=subprocess.DEVNULL, env=quiet)


def ensure_rootfs(say: Callable[[str], None], rebuild: bool = False) -> Path:
    """The cached root file system's tarball, made first if missing (or ``rebuild``)."""
    if ROOTFS.exists() and not rebuild:
        return ROOTFS
    ensure_packages(say, ("debootstrap", "debootstrap"))
    CACHE.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=CACHE) as tmp:
        root = Path(tmp) / "root"
        say(f"debootstrap {SUITE} from {MIRROR} (cached afterwards in {ROOTFS})")
        started = time.monotonic()
        _run(
            "debootstrap",
            "--variant=minbase",
            f"--include={','.join(PACKAGES)}",
            SUITE,
            str(root),
            MIRROR,
            stdout=subprocess.DEVNULL,
        )
        _run("chroot", str(root), "apt-get", "clean")
        _run("tar", "-C", str(root), "-cf", str(ROOTFS) + ".part", ".")
        os.replace(str(ROOTFS) + ".part", ROOTFS)
        say(f"root file system ready in {time.monotonic() - started:.0f} s")
    return ROOTFS
