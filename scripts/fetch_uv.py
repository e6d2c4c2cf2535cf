"""Fetch the pinned uv from PyPI with nothing but Python's standard library.

Prints the path of a working ``uv`` binary. A fresh Debian 12 or Ubuntu 24.04 has a Python that
refuses ``pip install`` (PEP 668, "externally-managed-environment") and often no ``venv`` module
either, so the quickstart cannot start with pip. uv is published on PyPI as a wheel holding one
static binary: this script downloads the wheel for this machine, checks its SHA-256 against the
hash pinned below, and unpacks the binary into the user's cache
(``$XDG_CACHE_HOME/huggiebot/uv-<version>/uv``). uv then makes the project's environment itself,
with no pip and no venv module.

Standard library only, and syntax old enough for any Python 3.6+ (no annotations), so it
runs on the system Python of every machine the README lists and says what it needs.
"""

import hashlib
import json
import os
import platform
import shutil
import ssl
import sys
import tempfile
import urllib.error
import urllib.request
import zipfile

VERSION = "0.13.15"
WHEELS = {
    "x86_64": (
        "uv-0.13.15-py3-none-manylinux2014_x86_64.manylinux_2_17_x86_64.whl",
        "58264a947daa2a6da71cd7d63542c0cb3369e70aec905fa13d936d7c67c93b28",
    ),
    "aarch64": (
        "uv-0.13.15-py3-none-manylinux2014_aarch64.manylinux_2_17_aarch64.musllinux_1_1_aarch64.whl",
        "90cdd39dec3db716a6cfcc3b90747c380c47ec5b5996f3c68df472f58ec34e77",
    ),
}
"""The wheels of uv VERSION on PyPI for Linux, by machine, with their SHA-256."""
INDEX = os.environ.get("HUGGIEBOT_PYPI_SIMPLE", "https://pypi.org/simple").rstrip("/")


def fail(message):
    sys.stderr.write("scripts/uv: " + message + "\n")
    sys.exit(1)


def cache_dir():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "huggiebot", "uv-" + VERSION)


def wheel_for_this_machine():
    if sys.platform != "linux":
        fail(
            f"no pinned uv for {sys.platform} here; install uv (https://docs.astral.sh/uv/) "
            "and run this again"
        )
    machine = platform.machine().lower()
    machine = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    if machine not in WHEELS:
        fail(
            f"no pinned uv for {machine}; install uv (https://docs.astral.sh/uv/) and run this "
            "again"
        )
    return WHEELS[machine]


def open_url(url, accept=None):
    request = urllib.request.Request(url, headers={"Accept": accept} if accept else {})
    try:
        return urllib.request.urlopen(request, timeout=120)
    except urllib.error.URLError as exc:
        reason = getattr(exc, "reason", exc)
        if isinstance(reason, ssl.SSLError):
            fail(
                f"cannot verify {url.split('/')[2]}'s certificate ({reason}). Is the "
                "ca-certificates package installed? (Debian/Ubuntu: sudo apt install "
                "ca-certificates)"
            )
        fail(f"cannot reach {url}: {reason}")


def wheel_url(filename):
    """The wheel's download address, from the index's JSON page (PEP 691)."""
    page = open_url(INDEX + "/uv/", "application/vnd.pypi.simple.v1+json")
    files = json.loads(page.read().decode("utf-8"))["files"]
    for entry in files:
        if entry["filename"] == filename:
            return entry["url"], entry.get("size") or 0
    fail(f"{filename} is not on {INDEX}/uv/")


def download(url, expected_sha256, size_hint, into):
    digest = hashlib.sha256()
    got = 0
    shown = -1
    live = sys.stderr.isatty()
    sys.stderr.write(f"scripts/uv: fetching uv {VERSION} from {url.split('/')[2]}\n")
    with open_url(url) as response, open(into, "wb") as out:
        while True:
            chunk = response.read(1 << 20)
            if not chunk:
                break
            out.write(chunk)
            digest.update(chunk)
            got += len(chunk)
            percent = 100 * got // size_hint if size_hint else 0
            if live and percent != shown:
                shown = percent
                sys.stderr.write(f"\r  {percent:3d} % of {size_hint / 1e6:.1f} MB")
    if live:
        sys.stderr.write("\n")
    if digest.hexdigest() != expected_sha256:
        fail("the downloaded uv wheel does not match its pinned SHA-256; refusing it")


def main():
    binary = os.path.join(cache_dir(), "uv")
    if os.access(binary, os.X_OK):
        print(binary)
        return
    filename, sha256 = wheel_for_this_machine()
    os.makedirs(cache_dir(), exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache_dir()) as tmp:
        wheel = os.path.join(tmp, filename)
        url, size = wheel_url(filename)
        download(url, sha256, size, wheel)
        member = f"uv-{VERSION}.data/scripts/uv"
        with zipfile.ZipFile(wheel) as archive:
            if member not in archive.namelist():
                fail(f"the uv wheel has no {member}")
            with archive.open(member) as src, open(os.path.join(tmp, "uv"), "wb") as dst:
                shutil.copyfileobj(src, dst)
        os.chmod(os.path.join(tmp, "uv"), 0o755)
        os.replace(os.path.join(tmp, "uv"), binary)
    sys.stderr.write(f"scripts/uv: uv {VERSION} is in {binary}\n")
    print(binary)


if __name__ == "__main__":
    main()
