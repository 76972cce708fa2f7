"""A session's certificates and key (``teleteach certs``): one CA, one leaf per role, and the
32-byte ``session.key`` the message frames are keyed from (:mod:`common.linkauth`).

Every key is EC P-256. A leaf's common name is its role; its subject alternative names are
``localhost``, the role, ``127.0.0.1`` and the hosts given, so that a station dialling any of
them can check the listener's certificate (zenoh's ``verify_name_on_connect`` checks the SAN).
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from common.errors import ConfigError

CERT_ROLES = ("teacher", "student", "recorder", "router")
CA_NAME = "teleteach-ca"
SESSION_KEY_FILE = "session.key"
SESSION_KEY_BYTES = 32
KEY_MODE = 0o600


@dataclass(frozen=True)
class PkiConfig:
    """What ``teleteach certs`` makes: leaves for ``roles``, valid ``days`` from now, with
    ``hosts`` (DNS names or IP addresses) added to every leaf's SAN."""

    roles: tuple[str, ...] = CERT_ROLES
    hosts: tuple[str, ...] = ()
    days: int = 30

    def __post_init__(self) -> None:
        if isinstance(self.days, bool) or not isinstance(self.days, int) or not 1 <= self.days:
            raise ValueError(f"pki.days must be a whole number of days ≥ 1, got {self.days!r}")
        if not self.roles or len(set(self.roles)) != len(self.roles):
            raise ValueError(f"pki.roles must be distinct and not empty, got {self.roles!r}")
        for host in self.hosts:
            if not isinstance(host, str) or not host or any(c.isspace() for c in host):
                raise ValueError(f"pki.hosts: {host!r} is not a DNS name or an IP address")


def cert_path(directory: Path, role: str) -> Path:
    return Path(directory) / f"{role}.pem"


def key_path(directory: Path, role: str) -> Path:
    return Path(directory) / f"{role}.key"


def ca_path(directory: Path) -> Path:
    return Path(directory) / "ca.pem"


def output_files(directory: Path, cfg: PkiConfig) -> list[Path]:
    """Every file :func:`write_pki` writes in ``directory``."""
    names = ["ca.pem", "ca.key", SESSION_KEY_FILE]
    for role in cfg.roles:
        names += [f"{role}.pem", f"{role}.key"]
    return [Path(directory) / n for n in names]


def _san(name: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(name))
    except ValueError:
        return x509.DNSName(name)


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _builder(subject: str, issuer: str, public_key, days: int) -> x509.CertificateBuilder:
    now = dt.datetime.now(dt.UTC)
    return (
        x509.CertificateBuilder()
        .subject_name(_name(subject))
        .issuer_name(_name(issuer))
        .public_key(public_key)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))  # tolerates a little clock skew
        .not_valid_after(now + dt.timedelta(days=days))
    )


def make_ca(days: int, name: str = CA_NAME) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    """A self-signed CA certificate and its key."""
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        _builder(name, name, key.public_key(), days)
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
        )  # fmt: skip
        .sign(key, hashes.SHA256())
    )
    return cert, key


def make_leaf(
    cn: str,
    ca_cert: x509.Certificate,
    ca_key: ec.EllipticCurvePrivateKey,
    days: int,
    hosts: tuple[str, ...] = (),
) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    """A certificate of common name ``cn`` signed by the CA, for TLS servers and clients."""
    key = ec.generate_private_key(ec.SECP256R1())
    names = list(dict.fromkeys(("localhost", cn, "127.0.0.1", *hosts)))
    issuer = ca_cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value
    eku = [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
    cert = (
        _builder(cn, str(issuer), key.public_key(), days)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.SubjectAlternativeName([_san(n) for n in names]), critical=False)
        .add_extension(x509.ExtendedKeyUsage(eku), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    return cert, key


def _write(path: Path, data: bytes, secret: bool) -> None:
    """Write ``data``; a secret is created with mode 0600 (never readable by others)."""
    if secret:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, KEY_MODE)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(path, KEY_MODE)  # an existing file keeps its mode through O_CREAT
    else:
        path.write_bytes(data)


def _pem_key(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )


def write_leaf(directory: Path, cert: x509.Certificate, key: ec.EllipticCurvePrivateKey) -> None:
    """``<cn>.pem`` and ``<cn>.key`` (0600) in ``directory``."""
    cn = str(cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value)
    _write(cert_path(directory, cn), cert.public_bytes(serialization.Encoding.PEM), False)
    _write(key_path(directory, cn), _pem_key(key), True)


def write_pki(directory: Path, cfg: PkiConfig, force: bool = False) -> list[Path]:
    """The CA, a leaf per role and ``session.key`` in ``directory`` (created); the files
    written. Refuses (:class:`ConfigError` naming them) to overwrite files unless ``force``."""
    directory = Path(directory)
    files = output_files(directory, cfg)
    existing = [str(p) for p in files if p.exists()]
    if existing and not force:
        raise ConfigError(f"--out {directory}: would overwrite {existing} (use --force)")
    directory.mkdir(parents=True, exist_ok=True)
    ca_cert, ca_key = make_ca(cfg.days)
    _write(ca_path(directory), ca_cert.public_bytes(serialization.Encoding.PEM), False)
    _write(directory / "ca.key", _pem_key(ca_key), True)
    for role in cfg.roles:
        write_leaf(directory, *make_leaf(role, ca_cert, ca_key, cfg.days, cfg.hosts))
    _write(directory / SESSION_KEY_FILE, secrets.token_bytes(SESSION_KEY_BYTES), True)
    return files


def load_ca(directory: Path) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    """The CA of ``directory`` (to sign a further leaf)."""
    directory = Path(directory)
    cert = x509.load_pem_x509_certificate(ca_path(directory).read_bytes())
    key = serialization.load_pem_private_key((directory / "ca.key").read_bytes(), None)
    return cert, key


def read_session_key(directory: Path) -> bytes:
    """``session.key`` of ``directory``: 32 bytes, or :class:`ConfigError` naming the file."""
    path = Path(directory) / SESSION_KEY_FILE
    try:
        key = path.read_bytes()
    except OSError as e:
        raise ConfigError(f"--tls {directory}: cannot read {path}: {e.strerror}") from None
    if len(key) != SESSION_KEY_BYTES:
        raise ConfigError(
            f"--tls {directory}: {path} holds {len(key)} bytes, not {SESSION_KEY_BYTES} "
            "(make it with teleteach certs)"
        )
    return key
