"""A secure cell: TLS on every link, a password per principal, the router's ACL.

:func:`secure_cell` turns a bus configuration and a secrets directory (made by ``tandem certs``,
or here on first use) into the environment of each process of the cell: the router gets the
dictionary of passwords, its certificate and the ACL of :mod:`tandem.acl`; every other process
gets its own user name, password file and client certificate, and the ``tls/`` endpoints.
Every ``tcp/`` endpoint of the configuration becomes ``tls/`` on the same address.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from tandem.acl import PRINCIPALS, find_principal
from tandem.config import BusConfig, ConfigError

ROUTER = "router"
CA_FILE = "ca.pem"
USERS_FILE = "users.txt"
CONSOLE_USERS_FILE = "console-users.txt"


class SecretsError(ConfigError):
    """The secrets directory cannot be written or read as asked."""


@dataclass(frozen=True)
class Secrets:
    """The files of a secrets directory.

    Attributes:
        directory: Where they are.
    """

    directory: Path

    @property
    def ca(self) -> Path:
        """The certificate authority's certificate, which every party trusts."""
        return self.directory / CA_FILE

    @property
    def users(self) -> Path:
        """The router's dictionary: one ``user:password`` line per principal."""
        return self.directory / USERS_FILE

    @property
    def console_users(self) -> Path:
        """The console page's logins (``tandem certs`` makes it, with an operator and a viewer
        whose passwords are beside it)."""
        return self.directory / CONSOLE_USERS_FILE

    def certificate(self, name: str) -> Path:
        """``name``'s certificate (the router's, or a principal's client certificate)."""
        return self.directory / f"{name}.pem"

    def key(self, name: str) -> Path:
        """``name``'s private key."""
        return self.directory / f"{name}.key"

    def password(self, name: str) -> Path:
        """The file holding principal ``name``'s password."""
        return self.directory / f"{name}.password"

    def files(self, principals: Iterable[str]) -> list[Path]:
        """Every file the directory has for the router and ``principals``."""
        paths = [self.ca, self.key("ca"), self.users]
        paths += [self.certificate("router"), self.key("router")]
        for name in principals:
            paths += [self.certificate(name), self.key(name), self.password(name)]
        return paths

    def check(self, principals: Iterable[str]) -> None:
        """Raises :class:`SecretsError` naming the first file a cell of ``principals`` lacks."""
        for path in self.files(principals):
            if path != self.key("ca") and not path.is_file():
                raise SecretsError(
                    f"{path}: no such file (`tandem certs --out {self.directory} --force` "
                    "makes them all anew)"
                )


@dataclass(frozen=True)
class SecureCell:
    """The secure settings of every process of one cell.

    Attributes:
        secrets: The secrets directory.
        prefix: Key prefix of the cell (the ACL's keys are under it).
        connect: ``tls/`` endpoints the clients connect to.
        listen: ``tls/`` endpoints the router listens on.
        mtls: Principals are known by their certificates (mutual TLS) instead of their user
            names; passwords are still required.
    """

    secrets: Secrets
    prefix: str
    connect: tuple[str, ...]
    listen: tuple[str, ...]
    mtls: bool = False

    def environment(self, name: str) -> dict[str, str]:
        """Environment variables of the router (``name="router"``) or of principal ``name``."""
        common = {
            "TANDEM_PREFIX": self.prefix,
            "TANDEM_CONNECT": ",".join(self.connect),
            "TANDEM_LISTEN": ",".join(self.listen),
            "TANDEM_TLS_CA": str(self.secrets.ca),
            "TANDEM_MTLS": "1" if self.mtls else "0",
        }
        if name == ROUTER:
            return common | {
                "TANDEM_USERS_FILE": str(self.secrets.users),
                "TANDEM_TLS_CERT": str(self.secrets.certificate(ROUTER)),
                "TANDEM_TLS_KEY": str(self.secrets.key(ROUTER)),
                "TANDEM_ACL": "cert_common_names" if self.mtls else "usernames",
            }
        find_principal(name)
        return common | {
            "TANDEM_USER": name,
            "TANDEM_PASSWORD_FILE": str(self.secrets.password(name)),
            "TANDEM_TLS_CERT": str(self.secrets.certificate(name)),
            "TANDEM_TLS_KEY": str(self.secrets.key(name)),
        }

    def environments(self) -> dict[str, dict[str, str]]:
        """:meth:`environment` of the router and of every principal, by name."""
        names = (ROUTER, *(principal.name for principal in PRINCIPALS))
        return {name: self.environment(name) for name in names}

    def config(self, name: str) -> BusConfig:
        """The bus configuration of the router or of principal ``name`` in this process."""
        return BusConfig.from_env(dict(os.environ) | self.environment(name))


def secure_cell(config: BusConfig, directory: Path, mtls: bool = False) -> SecureCell:
    """The secure variant of ``config``, with the secrets in ``directory``.

    A missing directory is created with fresh secrets for every principal; an existing one must
    hold them all (:class:`~tandem.certs.SecretsError` names the first file missing).
    """
    secrets = Secrets(directory)
    names = [principal.name for principal in PRINCIPALS]
    if directory.exists():
        secrets.check(names)
    else:
        from tandem.certs import make_secrets  # cryptography: only when making secrets

        make_secrets(directory, names)
    return SecureCell(secrets, config.prefix, _tls(config.connect), _tls(config.listen), mtls)


def _tls(endpoints: tuple[str, ...]) -> tuple[str, ...]:
    """The endpoints with ``tcp/`` made ``tls/``; any other protocol is refused."""
    secured = []
    for endpoint in endpoints:
        protocol, _, address = endpoint.partition("/")
        if protocol not in ("tcp", "tls"):
            raise ConfigError(f"endpoint {endpoint}: a secure cell runs on tcp/ or tls/ only")
        secured.append(f"tls/{address}")
    return tuple(secured)
