"""A lab's TLS certificates: one lab CA, one certificate per host, for mutual TLS on every link.

Across a lab's Wi-Fi, user names and ACLs do not hide the traffic: with `tls/` endpoints every
link is encrypted, and with mutual TLS a router talks only to what shows a certificate of the
lab's CA — another router, or a process of one of the lab's hosts (the processes of a host
use its certificate). Keys are ECDSA P-256; a host's certificate names its addresses (the
router's endpoint is checked against them) and serves both ends of a link.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

VALID_DAYS = 825  # the longest a TLS leaf certificate may live in common clients


@dataclass(frozen=True, slots=True)
class HostFiles:
    """What a host's routers and processes need: the CA to trust, its certificate and key."""

    ca: Path
    cert: Path
    key: Path

    def zenoh(self, listen: bool) -> dict[str, object]:
        """Zenoh settings for mutual TLS (path → value); `listen`: it also serves (a router)."""
        tls = "transport/link/tls/"
        out: dict[str, object] = {
            tls + "root_ca_certificate": str(self.ca),
            tls + "enable_mtls": True,
            tls + "connect_certificate": str(self.cert),
            tls + "connect_private_key": str(self.key),
        }
        if listen:
            out[tls + "listen_certificate"] = str(self.cert)
            out[tls + "listen_private_key"] = str(self.key)
        return out


def _name(common: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "minicity lab"),
                      x509.NameAttribute(NameOID.COMMON_NAME, common)])


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    data = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


class LabCa:
    """The lab's certificate authority, kept in `folder` (ca.pem, and its key ca.key)."""

    def __init__(self, folder: Path, name: str = "minicity lab CA") -> None:
        folder.mkdir(parents=True, exist_ok=True)
        folder.chmod(0o700)  # the keys: only the lab's operator reads them
        self.folder = folder
        self.key = ec.generate_private_key(ec.SECP256R1())
        now = dt.datetime.now(dt.UTC)
        self.cert = (
            x509.CertificateBuilder()
            .subject_name(_name(name)).issuer_name(_name(name))
            .public_key(self.key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=VALID_DAYS))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(
                digital_signature=True, key_cert_sign=True, crl_sign=True,
                content_commitment=False, key_encipherment=False, data_encipherment=False,
                key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .sign(self.key, hashes.SHA256())
        )
        self.path = folder / "ca.pem"
        self.path.write_bytes(self.cert.public_bytes(serialization.Encoding.PEM))
        _write_key(folder / "ca.key", self.key)

    def issue(self, host: str, addresses: list[str]) -> HostFiles:
        """A certificate for `host`, naming `addresses` (IPs or DNS names)."""
        key = ec.generate_private_key(ec.SECP256R1())
        names: list[x509.GeneralName] = []
        for a in dict.fromkeys(addresses):
            try:
                names.append(x509.IPAddress(ipaddress.ip_address(a)))
            except ValueError:
                names.append(x509.DNSName(a))
        now = dt.datetime.now(dt.UTC)
        cert = (
            x509.CertificateBuilder()
            .subject_name(_name(host)).issuer_name(self.cert.subject)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=VALID_DAYS))
            .add_extension(x509.SubjectAlternativeName(names), critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                  ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .sign(self.key, hashes.SHA256())
        )
        cert_path = self.folder / f"{host}.pem"
        cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        key_path = self.folder / f"{host}.key"
        _write_key(key_path, key)
        return HostFiles(self.path.resolve(), cert_path.resolve(), key_path.resolve())
