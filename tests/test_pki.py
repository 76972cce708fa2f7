"""``teleteach certs`` (:mod:`common.pki`): the files, their names, SANs, usages and modes,
and the refusal to overwrite."""

from __future__ import annotations

import ipaddress
import stat
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
from typer.testing import CliRunner

from common.errors import ConfigError
from common.pki import PkiConfig, load_ca, make_leaf, read_session_key, write_leaf, write_pki
from teleteach.cli import app

ROLES = ("teacher", "student", "recorder", "router")


def load(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def cn(cert: x509.Certificate) -> str:
    return cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pki") / "session"
    result = CliRunner().invoke(
        app, ["certs", "--out", str(out), "--host", "10.1.2.3", "--host", "lab-pc", "--days", "3"]
    )
    assert result.exit_code == 0, result.output
    return out


def test_the_command_writes_every_file_with_private_keys_0600(pki):
    names = {p.name for p in pki.iterdir()}
    assert names == {"ca.pem", "ca.key", "session.key"} | {
        f"{r}.{ext}" for r in ROLES for ext in ("pem", "key")
    }
    for path in pki.glob("*.key"):
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    assert len(read_session_key(pki)) == 32


def test_leaves_are_named_by_role_signed_by_the_ca_and_carry_the_hosts(pki):
    ca = load(pki / "ca.pem")
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for role in ROLES:
        cert = load(pki / f"{role}.pem")
        assert cn(cert) == role
        cert.verify_directly_issued_by(ca)  # raises if the CA did not sign it
        assert isinstance(cert.public_key(), ec.EllipticCurvePublicKey)
        assert cert.public_key().curve.name == "secp256r1"
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert set(san.get_values_for_type(x509.DNSName)) == {"localhost", role, "lab-pc"}
        ips = set(san.get_values_for_type(x509.IPAddress))
        assert ips == {ipaddress.ip_address("127.0.0.1"), ipaddress.ip_address("10.1.2.3")}
        eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert set(eku) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}
        days = (cert.not_valid_after_utc - cert.not_valid_before_utc).total_seconds() / 86400
        assert 3.0 <= days < 3.01


def test_session_keys_differ_between_runs(tmp_path):
    write_pki(tmp_path / "a", PkiConfig(days=1))
    write_pki(tmp_path / "b", PkiConfig(days=1))
    assert read_session_key(tmp_path / "a") != read_session_key(tmp_path / "b")


def test_refuses_to_overwrite_without_force(pki):
    before = (pki / "session.key").read_bytes()
    result = CliRunner().invoke(app, ["certs", "--out", str(pki)])
    assert result.exit_code == 2
    assert "would overwrite" in result.output and "--force" in result.output
    assert (pki / "session.key").read_bytes() == before


def test_force_overwrites_and_keeps_keys_private(tmp_path):
    write_pki(tmp_path, PkiConfig(days=1))
    (tmp_path / "teacher.key").chmod(0o644)
    before = (tmp_path / "session.key").read_bytes()
    with pytest.raises(ConfigError, match="teacher.key"):
        write_pki(tmp_path, PkiConfig(days=1))
    write_pki(tmp_path, PkiConfig(days=1), force=True)
    assert (tmp_path / "session.key").read_bytes() != before
    assert stat.S_IMODE((tmp_path / "teacher.key").stat().st_mode) == 0o600


def test_a_further_leaf_from_the_ca(tmp_path, pki):
    write_leaf(tmp_path, *make_leaf("mallory", *load_ca(pki), days=1))
    cert = load(tmp_path / "mallory.pem")
    assert cn(cert) == "mallory"
    cert.verify_directly_issued_by(load(pki / "ca.pem"))


@pytest.mark.parametrize(
    ("args", "text"), [(["--days", "0"], "pki.days"), (["--host", "a b"], "pki.hosts")]
)
def test_bad_options_exit_2_naming_the_field(tmp_path, args, text):
    result = CliRunner().invoke(app, ["certs", "--out", str(tmp_path / "x"), *args])
    assert result.exit_code == 2 and text in result.output
    assert not (tmp_path / "x").exists()


def test_a_bad_session_key_is_named(tmp_path):
    (tmp_path / "session.key").write_bytes(b"short")
    with pytest.raises(ConfigError, match="session.key holds 5 bytes"):
        read_session_key(tmp_path)
    with pytest.raises(ConfigError, match="cannot read"):
        read_session_key(tmp_path / "missing")
