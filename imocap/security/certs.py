"""A local certificate authority and the certificates it issues, for development and tests.

Layout of a certificates folder (``imocap certs init --out DIR``, then ``imocap certs issue``)::

    DIR/ca.pem, DIR/ca.key                  the CA (keep ca.key private; only ca.pem is handed out)
    DIR/sites/<site>/router.{pem,key}       a site's (or the cloud's) router: server and client certificate,
                                            CN "router-<site>", SAN localhost, 127.0.0.1 and the --host names
    DIR/clients/<name>/client.{pem,key}     a client (service, dashboard): CN "<name>", client certificate

Keys are EC P-256 in PKCS#8 PEM (what zenoh's rustls reads). The common name is the identity that
access control matches (``cert_common_names``). Real deployments bring certificates of their own CA.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import re
from dataclasses import dataclass
from pathlib import Path

#: a site, router or client name: one key chunk (docs/keys.md), also usable as a file name
NAME = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")
ROUTER_PREFIX = "router-"


class CertError(ValueError):
    """A certificate cannot be made or read; the message says what to do instead."""


@dataclass(frozen=True)
class Issued:
    """Where one issued certificate and its key were written, and its common name."""

    common_name: str
    cert: Path
    key: Path


def router_common_name(site: str) -> str:
    """The common name of the router certificate of ``site`` (what access control matches)."""
    return ROUTER_PREFIX + site


def check_name(name: str, what: str) -> str:
    if not NAME.match(name or ""):
        raise CertError(f"{what} {name!r} must be 1-64 letters, digits, '_', '.' or '-'")
    return name


def init_ca(out: str | Path, *, common_name: str = "imocap-dev-ca", days: int = 3650, force: bool = False) -> Issued:
    """Create a CA (``out``/ca.pem and ca.key). Refuses to overwrite one unless ``force``."""
    out = Path(out)
    cert_path, key_path = out / "ca.pem", out / "ca.key"
    if cert_path.exists() and not force:
        raise CertError(f"{cert_path} exists already; use it, or pass --force to replace the CA (re-issue everything)")
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import NameOID

    key = _new_key()
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])
    builder = (
        _validity(x509.CertificateBuilder(), days)
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(_usage(cert_sign=True), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
    )
    _write(cert_path, key_path, builder.sign(key, hashes.SHA256()), key)
    return Issued(common_name, cert_path, key_path)


def issue_router(ca_dir: str | Path, site: str, hosts: tuple[str, ...] = (), days: int = 825) -> Issued:
    """A router certificate for ``site`` (server and client use: it listens, and links to other routers)."""
    check_name(site, "site")
    names = ("localhost", "127.0.0.1", *hosts)
    return _issue(ca_dir, f"sites/{site}/router", router_common_name(site), names, server=True, days=days)


def issue_client(ca_dir: str | Path, name: str, days: int = 825) -> Issued:
    """A client certificate with common name ``name`` (a service or dashboard user)."""
    check_name(name, "client name")
    if name.startswith(ROUTER_PREFIX):
        raise CertError(f"client name {name!r} may not start with {ROUTER_PREFIX!r} (kept for routers)")
    return _issue(ca_dir, f"clients/{name}/client", name, (), server=False, days=days)


def _issue(ca_dir, stem: str, common_name: str, names, *, server: bool, days: int) -> Issued:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    ca_cert, ca_key = load_ca(ca_dir)
    key = _new_key()
    usages = [ExtendedKeyUsageOID.CLIENT_AUTH] + ([ExtendedKeyUsageOID.SERVER_AUTH] if server else [])
    builder = (
        _validity(x509.CertificateBuilder(), days)
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)]))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_usage(cert_sign=False), critical=True)
        .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
    )
    if names:
        builder = builder.add_extension(x509.SubjectAlternativeName([_general_name(n) for n in names]), critical=False)
    cert_path = Path(ca_dir) / f"{stem}.pem"
    key_path = Path(ca_dir) / f"{stem}.key"
    _write(cert_path, key_path, builder.sign(ca_key, hashes.SHA256()), key)
    return Issued(common_name, cert_path, key_path)


def load_ca(ca_dir: str | Path):
    """(certificate, private key) of the CA in ``ca_dir``."""
    from cryptography import x509
    from cryptography.hazmat.primitives.serialization import load_pem_private_key

    ca_dir = Path(ca_dir)
    try:
        cert = x509.load_pem_x509_certificate((ca_dir / "ca.pem").read_bytes())
        key = load_pem_private_key((ca_dir / "ca.key").read_bytes(), password=None)
    except FileNotFoundError as e:
        raise CertError(
            f"no CA in {ca_dir} ({Path(e.filename).name} missing); run 'imocap certs init --out {ca_dir}'"
        ) from None
    except ValueError as e:
        raise CertError(f"the CA in {ca_dir} cannot be read ({e})") from None
    return cert, key


def common_name(cert_path: str | Path) -> str:
    """The subject common name of a PEM certificate."""
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    cert = x509.load_pem_x509_certificate(Path(cert_path).read_bytes())
    return cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value


def _new_key():
    from cryptography.hazmat.primitives.asymmetric import ec

    return ec.generate_private_key(ec.SECP256R1())


def _validity(builder, days: int):
    from cryptography import x509

    now = dt.datetime.now(dt.UTC)
    return (
        builder.serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
    )


def _usage(*, cert_sign: bool):
    from cryptography import x509

    return x509.KeyUsage(
        digital_signature=True,
        content_commitment=False,
        key_encipherment=False,
        data_encipherment=False,
        key_agreement=False,
        key_cert_sign=cert_sign,
        crl_sign=cert_sign,
        encipher_only=False,
        decipher_only=False,
    )


def _general_name(name: str):
    from cryptography import x509

    try:
        return x509.IPAddress(ipaddress.ip_address(name))
    except ValueError:
        return x509.DNSName(name)


def _write(cert_path: Path, key_path: Path, cert, key) -> None:
    from cryptography.hazmat.primitives import serialization

    cert_path.parent.mkdir(parents=True, exist_ok=True)
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(pem)
