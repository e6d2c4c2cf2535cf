"""Development certificates and the secure bus settings."""

from __future__ import annotations

import json
import stat
from pathlib import Path

import pytest
from cryptography import x509

from common import certs
from common.bus import zenoh_config
from common.config import BusSettings, ConfigError, Source, load

pytestmark = pytest.mark.unit


def test_a_folder_has_a_ca_and_one_certificate_per_identity(tmp_path: Path) -> None:
    written = certs.make_folder(tmp_path, ["router", "behavior"], ["localhost", "127.0.0.1"])
    assert written == ["router", "behavior"]
    ca = x509.load_pem_x509_certificate((tmp_path / "ca.pem").read_bytes())
    for identity in written:
        assert certs.common_name(tmp_path / f"{identity}.pem") == identity
        cert = x509.load_pem_x509_certificate((tmp_path / f"{identity}.pem").read_bytes())
        cert.verify_directly_issued_by(ca)
        assert stat.S_IMODE((tmp_path / f"{identity}.key").stat().st_mode) == 0o600
    san = x509.load_pem_x509_certificate((tmp_path / "router.pem").read_bytes()).extensions
    names = san.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "localhost" in names.get_values_for_type(x509.DNSName)
    assert [str(a) for a in names.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]


def test_running_again_keeps_the_ca_and_adds_only_what_is_missing(tmp_path: Path) -> None:
    certs.make_folder(tmp_path, ["behavior"])
    ca_before = (tmp_path / "ca.pem").read_bytes()
    behavior_before = (tmp_path / "behavior.pem").read_bytes()
    assert certs.make_folder(tmp_path, ["behavior", "arms"]) == ["arms"]
    assert (tmp_path / "ca.pem").read_bytes() == ca_before
    assert (tmp_path / "behavior.pem").read_bytes() == behavior_before


def test_certs_need_client_mode_and_make_tls_endpoints(tmp_path: Path) -> None:
    env = {"HUGGIEBOT_CERTS": str(tmp_path)}
    with pytest.raises(ConfigError, match="peers talk to each other directly"):
        load(BusSettings, "bus", Source(env=env))
    bus = load(BusSettings, "bus", Source(env={**env, "HUGGIEBOT_MODE": "client"}))
    assert bus.secure and bus.connect_endpoints() == ("tls/127.0.0.1:7447",)
    router = BusSettings(mode="router", certs=tmp_path)
    assert router.listen_endpoints() == ("tls/127.0.0.1:7447",)
    assert BusSettings().connect_endpoints() == ("tcp/127.0.0.1:7447",)


def test_missing_certificate_files_are_a_clear_error(tmp_path: Path) -> None:
    certs.make_folder(tmp_path, ["behavior"])
    with pytest.raises(ConfigError, match=r"arms\.pem.*huggiebot certs"):
        zenoh_config(BusSettings(mode="client", certs=tmp_path), "arms")


def test_the_router_config_carries_mutual_tls_and_the_access_table(tmp_path: Path) -> None:
    certs.make_folder(tmp_path, ["router", "behavior"])
    conf = zenoh_config(BusSettings(mode="router", certs=tmp_path, robot="r2"))
    tls = json.loads(conf.get_json("transport/link/tls"))
    assert tls["enable_mtls"] is True
    assert tls["listen_certificate"] == str(tmp_path / "router.pem")
    acl = json.loads(conf.get_json("access_control"))
    assert acl["default_permission"] == "deny"
    assert any("huggiebot/r2/arms/command" in r["key_exprs"] for r in acl["rules"])
    client = zenoh_config(BusSettings(mode="client", certs=tmp_path), "behavior")
    assert json.loads(client.get_json("transport/link/tls/connect_certificate")) == str(
        tmp_path / "behavior.pem"
    )
