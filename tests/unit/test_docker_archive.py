"""The Docker stage copies folders out of containers as tar archives: only plain files and
folders inside the target are written, on every Python the project promises (3.11.0 on)."""

from __future__ import annotations

import io
import tarfile
from pathlib import Path

import pytest

from tests.docker.engine import extract_plain

pytestmark = pytest.mark.unit


def archive(*members: tuple[tarfile.TarInfo, bytes]) -> tarfile.TarFile:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        for info, data in members:
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data) if info.isfile() else None)
    buffer.seek(0)
    return tarfile.open(fileobj=buffer)


def file(name: str, mode: int = 0o644) -> tarfile.TarInfo:
    info = tarfile.TarInfo(name)
    info.mode = mode
    return info


def folder(name: str) -> tarfile.TarInfo:
    info = tarfile.TarInfo(name)
    info.type = tarfile.DIRTYPE
    info.mode = 0o755
    return info


def test_plain_files_and_folders_arrive_with_their_bytes_and_no_set_id_bits(
    tmp_path: Path,
) -> None:
    with archive(
        (folder("certs"), b""),
        (file("certs/ca.pem", 0o4755), b"CA"),
        (file("certs/arms/key.pem", 0o600), b"KEY"),
    ) as tar:
        extract_plain(tar, tmp_path)
    assert (tmp_path / "certs" / "ca.pem").read_bytes() == b"CA"
    assert (tmp_path / "certs" / "ca.pem").stat().st_mode & 0o7777 == 0o755
    assert (tmp_path / "certs" / "arms" / "key.pem").stat().st_mode & 0o777 == 0o600


@pytest.mark.parametrize(
    ("member", "why"),
    [
        (file("../escaped.pem"), "outside"),
        (file("/etc/escaped.pem"), "outside"),
        (file("certs/../../escaped.pem"), "outside"),
    ],
)
def test_a_path_out_of_the_target_is_refused_before_anything_is_written(
    tmp_path: Path, member: tarfile.TarInfo, why: str
) -> None:
    into = tmp_path / "into"
    into.mkdir()
    tar = archive((file("certs/ok.pem"), b"ok"), (member, b"evil"))
    with tar, pytest.raises(ValueError, match=why):
        extract_plain(tar, into)
    assert not any(into.iterdir())
    assert not (tmp_path / "escaped.pem").exists()


def test_links_and_devices_are_refused(tmp_path: Path) -> None:
    link = tarfile.TarInfo("certs/ca.pem")
    link.type = tarfile.SYMTYPE
    link.linkname = "/etc/shadow"
    device = tarfile.TarInfo("certs/null")
    device.type = tarfile.CHRTYPE
    for member in (link, device):
        with archive((member, b"")) as tar, pytest.raises(ValueError, match="not a plain"):
            extract_plain(tar, tmp_path)
    assert not any(tmp_path.iterdir())
