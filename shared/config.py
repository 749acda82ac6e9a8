"""Bus configuration: one place that turns the environment into a Zenoh config.

Environment variables:

- ``TANDEM_CONNECT``: comma-separated router endpoints (default ``tcp/127.0.0.1:7447``).
- ``TANDEM_LISTEN``: comma-separated endpoints a router listens on (default: the connect ones).
- ``TANDEM_PREFIX``: key prefix, so that several work cells can share one network
  (default ``tandem``).
- ``ZENOH_CONFIG``: path to a full Zenoh JSON5 config file; when set it is used as is, only the
  mode (client or router) and the security settings below are set by the process that opens it.

Security (see docs/security.md; ``tandem certs`` writes the files):

- ``TANDEM_USER``, ``TANDEM_PASSWORD_FILE``: this process's user name and the file holding its
  password (user-password authentication with the router).
- ``TANDEM_USERS_FILE``: a router's dictionary of ``user:password`` lines; a client without
  one of them cannot connect.
- ``TANDEM_TLS_CA``: the certificate authority every TLS link is verified against.
- ``TANDEM_TLS_CERT``, ``TANDEM_TLS_KEY``: this process's certificate and private key (a
  router's for its ``tls/`` endpoints; a client's for mutual TLS).
- ``TANDEM_MTLS``: ``1`` for mutual TLS: a router requires a client certificate signed by the
  CA, a client presents its own.
- ``TANDEM_ACL``: makes a router enforce the access-control table of :mod:`tandem.acl`, with
  principals known by ``usernames`` or by ``cert_common_names`` (mutual TLS).
"""

from __future__ import annotations

import json
import os
import re
import socket
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import zenoh

from tandem.errors import TandemError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
CONSOLE_PORT_VARIABLE = "TANDEM_CONSOLE_PORT"
"""The environment variable that sets the console's default port (0: any free one)."""
DEFAULT_PREFIX = "tandem"
ACL_SUBJECTS = ("usernames", "cert_common_names")
_FILE_VARIABLES = (
    "TANDEM_PASSWORD_FILE",
    "TANDEM_USERS_FILE",
    "TANDEM_TLS_CA",
    "TANDEM_TLS_CERT",
    "TANDEM_TLS_KEY",
)
_PREFIX_PATTERN = re.compile(r"^[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*$")


class ConfigError(TandemError, ValueError):
    """The environment or a config file describes an unusable bus configuration."""


@dataclass(frozen=True)
class BusConfig:
    """How a process joins the Tandem network.

    Attributes:
        connect: Router endpoints a client connects to.
        listen: Endpoints a router listens on.
        prefix: First chunk(s) of every key.
        zenoh_config_file: Full Zenoh config file, if one is given.
        lease_ms: Transport lease [ms]; a silent peer is dropped after it.
        keep_alive: Keep-alive messages sent per lease.
        reconnect_ms: Initial and maximum delay between reconnection attempts [ms].
        user: User name for user-password authentication.
        password_file: File holding the user's password (one line).
        users_file: A router's dictionary of ``user:password`` lines.
        tls_ca: Certificate authority that TLS links are verified against (PEM).
        tls_cert: This process's certificate (PEM): a router's server certificate, or a
            client's certificate for mutual TLS.
        tls_key: The private key of ``tls_cert`` (PEM).
        mtls: Mutual TLS: a router requires client certificates signed by ``tls_ca``, a client
            presents ``tls_cert``.
        acl: A router enforces :func:`tandem.acl.access_control`, its principals known by
            ``usernames`` or ``cert_common_names``; ``None``: no access control.
    """

    connect: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    listen: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    prefix: str = DEFAULT_PREFIX
    zenoh_config_file: str | None = None
    lease_ms: int = 1000
    keep_alive: int = 4
    reconnect_ms: tuple[int, int] = (100, 1000)
    user: str | None = None
    password_file: str | None = None
    users_file: str | None = None
    tls_ca: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    mtls: bool = False
    acl: str | None = None

    def __post_init__(self) -> None:
        if not self.connect:
            raise ConfigError("connect: at least one endpoint is needed")
        for endpoint in (*self.connect, *self.listen):
            if "/" not in endpoint:
                raise ConfigError(f"endpoint {endpoint!r}: expected PROTOCOL/ADDRESS:PORT")
        if not _PREFIX_PATTERN.match(self.prefix):
            raise ConfigError(
                f"prefix {self.prefix!r}: expected chunks of letters, digits, '_' or '-' "
                "separated by '/'"
            )
        if self.lease_ms <= 0 or self.keep_alive <= 0:
            raise ConfigError("lease_ms and keep_alive must be positive")
        if (self.user is None) != (self.password_file is None):
            raise ConfigError("TANDEM_USER and TANDEM_PASSWORD_FILE go together")
        if (self.tls_cert is None) != (self.tls_key is None):
            raise ConfigError("TANDEM_TLS_CERT and TANDEM_TLS_KEY go together")
        if self.acl not in (None, *ACL_SUBJECTS):
            raise ConfigError(f"TANDEM_ACL={self.acl}: expected {' or '.join(ACL_SUBJECTS)}")
        if self.mtls and (self.tls_ca is None or self.tls_cert is None):
            raise ConfigError("TANDEM_MTLS needs TANDEM_TLS_CA, TANDEM_TLS_CERT and TANDEM_TLS_KEY")

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> BusConfig:
        """Reads the variables of the module's docstring; a file they name must exist."""
        env = os.environ if environ is None else environ
        connect = _endpoints(env.get("TANDEM_CONNECT", DEFAULT_ENDPOINT), "TANDEM_CONNECT")
        listen_text = env.get("TANDEM_LISTEN")
        listen = _endpoints(listen_text, "TANDEM_LISTEN") if listen_text else connect
        config_file = env.get("ZENOH_CONFIG") or None
        if config_file is not None and not os.path.isfile(config_file):
            raise ConfigError(f"ZENOH_CONFIG={config_file}: no such file")
        files = {variable: env.get(variable) or None for variable in _FILE_VARIABLES}
        for variable, path in files.items():
            if path is not None and not os.path.isfile(path):
                raise ConfigError(f"{variable}={path}: no such file")
        mtls = env.get("TANDEM_MTLS", "0")
        if mtls not in ("0", "1"):
            raise ConfigError(f"TANDEM_MTLS={mtls}: expected 0 or 1")
        return cls(
            connect=connect,
            listen=listen,
            prefix=env.get("TANDEM_PREFIX", DEFAULT_PREFIX),
            zenoh_config_file=config_file,
            user=env.get("TANDEM_USER") or None,
            password_file=files["TANDEM_PASSWORD_FILE"],
            users_file=files["TANDEM_USERS_FILE"],
            tls_ca=files["TANDEM_TLS_CA"],
            tls_cert=files["TANDEM_TLS_CERT"],
            tls_key=files["TANDEM_TLS_KEY"],
            mtls=mtls == "1",
            acl=env.get("TANDEM_ACL") or None,
        )

    def zenoh_config(self, mode: str = "client") -> zenoh.Config:
        """Builds the Zenoh config for a client (``mode="client"``) or a router."""
        if mode not in ("client", "router", "peer"):
            raise ConfigError(f"mode {mode!r}: expected client, router or peer")
        if self.zenoh_config_file is not None:
            try:
                config = zenoh.Config.from_file(self.zenoh_config_file)
            except zenoh.ZError as error:
                raise ConfigError(f"ZENOH_CONFIG={self.zenoh_config_file}: {error}") from error
            _insert(config, "mode", mode)
            for key, value in self._security(mode).items():
                _insert(config, key, value)
            return config
        config = zenoh.Config()
        overrides: dict[str, object] = {
            "mode": mode,
            "scouting/multicast/enabled": False,
            "transport/link/tx/lease": self.lease_ms,
            "transport/link/tx/keep_alive": self.keep_alive,
        }
        if mode == "router":
            overrides["listen/endpoints"] = list(self.listen)
            overrides["scouting/gossip/enabled"] = False
        else:
            initial_ms, max_ms = self.reconnect_ms
            overrides["connect"] = {
                "endpoints": list(self.connect),
                "retry": {
                    "period_init_ms": initial_ms,
                    "period_max_ms": max_ms,
                    "period_increase_factor": 2,
                },
            }
        overrides.update(self._security(mode))
        for key, value in overrides.items():
            _insert(config, key, value)
        return config

    def _security(self, mode: str) -> dict[str, object]:
        """Zenoh settings for authentication, TLS and access control; checks their files."""
        endpoints = self.listen if mode == "router" else self.connect
        if any(endpoint.startswith("tls/") for endpoint in endpoints):
            if self.tls_ca is None:
                raise ConfigError("a tls/ endpoint needs TANDEM_TLS_CA (run `tandem certs`)")
            if mode == "router" and self.tls_cert is None:
                raise ConfigError("a router on a tls/ endpoint needs TANDEM_TLS_CERT and _KEY")
        settings: dict[str, object] = {}
        tls = "transport/link/tls/"
        if self.tls_ca is not None:
            settings[tls + "root_ca_certificate"] = _existing(self.tls_ca, "TANDEM_TLS_CA")
        if self.tls_cert is not None and self.tls_key is not None:
            side = "listen" if mode == "router" else "connect"
            settings[f"{tls}{side}_certificate"] = _existing(self.tls_cert, "TANDEM_TLS_CERT")
            settings[f"{tls}{side}_private_key"] = _existing(self.tls_key, "TANDEM_TLS_KEY")
        if self.mtls:
            settings[tls + "enable_mtls"] = True
        if self.user is not None and self.password_file is not None:
            settings["transport/auth/usrpwd/user"] = self.user
            settings["transport/auth/usrpwd/password"] = _password(self.password_file)
        if mode == "router" and self.users_file is not None:
            users = _existing(self.users_file, "TANDEM_USERS_FILE")
            settings["transport/auth/usrpwd/dictionary_file"] = users
        if mode == "router" and self.acl is not None:
            from tandem.acl import access_control

            settings["access_control"] = access_control(self.prefix, self.acl)
        return settings


def _insert(config: zenoh.Config, key: str, value: object) -> None:
    try:
        config.insert_json5(key, json.dumps(value))
    except zenoh.ZError as error:
        raise ConfigError(f"zenoh config key {key!r}: {error}") from error


def _existing(path: str, variable: str) -> str:
    if not os.path.isfile(path):
        raise ConfigError(f"{variable}={path}: no such file")
    return path


def _password(path: str) -> str:
    """The password in ``path``: its one line, without the line end."""
    try:
        lines = Path(_existing(path, "TANDEM_PASSWORD_FILE")).read_text().splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"TANDEM_PASSWORD_FILE={path}: {error}") from error
    if len(lines) != 1 or not lines[0] or ":" in lines[0]:
        raise ConfigError(f"TANDEM_PASSWORD_FILE={path}: expected one line, the password")
    return lines[0]


def _endpoints(text: str, variable: str) -> tuple[str, ...]:
    endpoints = tuple(part.strip() for part in text.split(",") if part.strip())
    if not endpoints:
        raise ConfigError(f"{variable}: no endpoint in {text!r}")
    return endpoints


def free_port() -> int:
    """A TCP port of the loopback interface that is free now (for a cell of its own)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def loopback_cell(prefix: str, state_dir: Path) -> tuple[BusConfig, dict[str, str]]:
    """A cell of its own on a free loopback port, for ``tandem`` child processes: the
    configuration to join it, and the environment that puts a child (its router and its
    services) there, keys under ``prefix``, state in ``state_dir``, its console on any free
    port unless the environment names one."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    environment = dict(
        os.environ,
        TANDEM_CONNECT=endpoint,
        TANDEM_LISTEN=endpoint,
        TANDEM_PREFIX=prefix,
        TANDEM_STATE_DIR=str(state_dir),
    )
    environment.setdefault(CONSOLE_PORT_VARIABLE, "0")
    return BusConfig(connect=(endpoint,), listen=(), prefix=prefix), environment
