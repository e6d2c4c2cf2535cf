"""Development certificates for the bus: one CA, one certificate per service.

The router trusts the CA and reads the client's identity from its certificate's common name
(Zenoh's access control matches it literally), so each service gets a certificate whose CN is
its identity. These are for development and tests; a deployment makes and mounts its own.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

CA_NAME = "ca"
DEFAULT_HOSTS = ("localhost", "127.0.0.1")


class CertificateError(ValueError):
    """The certificate folder cannot be made or read as asked."""


@dataclass(frozen=True)
class Issued:
    """A private key and its certificate."""

    key: ec.EllipticCurvePrivateKey
    cert: x509.Certificate


def _name(common_name: str) -> x509.Name:
    return x509.Name(
        [
            x509.NameAttribute(NameOID.ORGANIZATION_NAME, "HuggieBot development"),
            x509.NameAttribute(NameOID.COMMON_NAME, common_name),
        ]
    )


def _san(hosts: Iterable[str]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for host in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(names)


def make_ca(days: int = 825, now: dt.datetime | None = None) -> Issued:
    now = now or dt.datetime.now(dt.UTC)
    key = ec.generate_private_key(ec.SECP256R1())
    name = _name("HuggieBot development CA")
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    return Issued(key, cert)


def issue(
    ca: Issued,
    identity: str,
    hosts: Iterable[str] = (),
    days: int = 825,
    now: dt.datetime | None = None,
) -> Issued:
    """A certificate whose CN is ``identity``; ``hosts`` are the names a client may dial it by."""
    now = now or dt.datetime.now(dt.UTC)
    key = ec.generate_private_key(ec.SECP256R1())
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(identity))
        .issuer_name(ca.cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.ExtendedKeyUsage(
                [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca.key.public_key()), critical=False
        )
        .add_extension(_san([identity, *hosts]), critical=False)
    )
    return Issued(key, builder.sign(ca.key, hashes.SHA256()))


def cert_path(folder: Path, identity: str) -> Path:
    return folder / f"{identity}.pem"


def key_path(folder: Path, identity: str) -> Path:
    return folder / f"{identity}.key"


def _write(path: Path, data: bytes, private: bool) -> None:
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
    fd = os.open(path, flags, 0o600 if private else 0o644)
    with os.fdopen(fd, "wb") as out:
        out.write(data)


def save(folder: Path, identity: str, issued: Issued) -> None:
    _write(cert_path(folder, identity), issued.cert.public_bytes(serialization.Encoding.PEM), False)
    key = issued.key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    _write(key_path(folder, identity), key, True)


def load(folder: Path, identity: str) -> Issued:
    try:
        cert = x509.load_pem_x509_certificate(cert_path(folder, identity).read_bytes())
        key = serialization.load_pem_private_key(key_path(folder, identity).read_bytes(), None)
    except (OSError, ValueError) as exc:
        raise CertificateError(f"cannot read {identity!r} in {folder}: {exc}") from None
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise CertificateError(f"{key_path(folder, identity)} is not an EC private key")
    return Issued(key, cert)


def make_folder(
    folder: Path,
    identities: Iterable[str],
    router_hosts: Iterable[str] = DEFAULT_HOSTS,
    days: int = 825,
) -> list[str]:
    """Make (or extend) a folder: the CA if missing, then every identity not there yet.

    Returns the identities written. An existing CA is reused, so certificates issued earlier
    stay valid; an existing identity is kept (delete its files to re-issue it).
    """
    folder.mkdir(parents=True, exist_ok=True)
    if cert_path(folder, CA_NAME).exists():
        ca = load(folder, CA_NAME)
    else:
        ca = make_ca(days)
        save(folder, CA_NAME, ca)
    written = []
    hosts = tuple(router_hosts)
    for identity in identities:
        if cert_path(folder, identity).exists():
            continue
        save(folder, identity, issue(ca, identity, hosts if identity == "router" else (), days))
        written.append(identity)
    return written


def common_name(path: Path) -> str:
    cert = x509.load_pem_x509_certificate(path.read_bytes())
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    if not names:
        raise CertificateError(f"{path} has no common name")
    value = names[0].value
    return value if isinstance(value, str) else value.decode()
