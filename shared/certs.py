"""``tandem certs``: the secrets of a secure cell, generated in one directory.

:func:`make_secrets` writes a certificate authority (``ca.pem``, ``ca.key``), the router's
certificate for TLS (``router.pem``, ``router.key``; valid for ``localhost``, ``router``,
``127.0.0.1`` and ``::1``), one client certificate per principal whose common name is the
principal (``<name>.pem``, ``<name>.key``, for mutual TLS), one password per principal
(``<name>.password``) and the router's dictionary of them (``users.txt``, ``user:password``
lines). Private keys and passwords are readable by their owner only (0600); the directory too.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import secrets
from collections.abc import Iterable
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from tandem.security import Secrets, SecretsError

VALID_DAYS = 825
ROUTER_NAMES = ("localhost", "router")
ROUTER_ADDRESSES = ("127.0.0.1", "::1")


def make_secrets(directory: Path, principals: Iterable[str], force: bool = False) -> Secrets:
    """Writes a CA, the router's certificate and each principal's certificate and password.

    Refuses (:class:`SecretsError`, nothing written) if any of the files exists, unless
    ``force``.
    """
    names = list(principals)
    layout = Secrets(directory)
    if not force:
        existing = [path for path in layout.files(names) if path.exists()]
        if existing:
            raise SecretsError(f"{existing[0]} exists; pass --force to replace the secrets")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        directory.chmod(0o700)
    except OSError as error:
        raise SecretsError(f"{directory}: {error.strerror}") from error
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "tandem cell CA")])
    ca = (
        _builder(ca_name, ca_name, ca_key.public_key())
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
        .sign(ca_key, hashes.SHA256())
    )
    _write_key(layout.key("ca"), ca_key)
    _write(layout.ca, ca.public_bytes(serialization.Encoding.PEM), 0o644)
    alternative_names: list[x509.GeneralName] = [x509.DNSName(name) for name in ROUTER_NAMES]
    alternative_names += [x509.IPAddress(ipaddress.ip_address(a)) for a in ROUTER_ADDRESSES]
    _issue(layout, "router", ca, ca_key, alternative_names, ExtendedKeyUsageOID.SERVER_AUTH)
    users = []
    for name in names:
        _issue(layout, name, ca, ca_key, [x509.DNSName(name)], ExtendedKeyUsageOID.CLIENT_AUTH)
        password = secrets.token_urlsafe(24)
        _write(layout.password(name), (password + "\n").encode(), 0o600)
        users.append(f"{name}:{password}\n")
    _write(layout.users, "".join(users).encode(), 0o600)
    return layout


def _builder(
    subject: x509.Name, issuer: x509.Name, public_key: ec.EllipticCurvePublicKey
) -> x509.CertificateBuilder:
    now = datetime.datetime.now(datetime.UTC)
    return (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(issuer)
        .public_key(public_key)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
    )


def _issue(
    layout: Secrets,
    name: str,
    ca: x509.Certificate,
    ca_key: ec.EllipticCurvePrivateKey,
    alternative_names: list[x509.GeneralName],
    usage: x509.ObjectIdentifier,
) -> None:
    """Writes ``name``'s key and a certificate signed by the CA, with common name ``name``."""
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    certificate = (
        _builder(subject, ca.subject, key.public_key())
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.SubjectAlternativeName(alternative_names), critical=False)
        .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    _write_key(layout.key(name), key)
    _write(layout.certificate(name), certificate.public_bytes(serialization.Encoding.PEM), 0o644)


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    pem = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    _write(path, pem, 0o600)


def _write(path: Path, data: bytes, mode: int) -> None:
    """Writes ``data`` with permissions ``mode`` from the first byte on."""
    try:
        if path.exists():
            path.unlink()
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
        with os.fdopen(descriptor, "wb") as file:
            file.write(data)
    except OSError as error:
        raise SecretsError(f"{path}: {error.strerror}") from error
