"""Bus configuration: one place that turns the environment into a Zenoh config.

Environment variables:

- ``TANDEM_CONNECT``: comma-separated router endpoints (default ``tcp/127.0.0.1:7447``).
- ``TANDEM_LISTEN``: comma-separated endpoints a router listens on (default: the connect ones).
- ``TANDEM_PREFIX``: key prefix, so that several work cells can share one network
  (default ``tandem``).
- ``ZENOH_CONFIG``: path to a full Zenoh JSON5 config file (TLS, credentials, ...); when set it
  is used as is, only the mode (client or router) is set by the process that opens it.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass

import zenoh

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_PREFIX = "tandem"
_PREFIX_PATTERN = re.compile(r"^[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*$")


class ConfigError(ValueError):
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
    """

    connect: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    listen: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    prefix: str = DEFAULT_PREFIX
    zenoh_config_file: str | None = None
    lease_ms: int = 1000
    keep_alive: int = 4
    reconnect_ms: tuple[int, int] = (100, 1000)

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

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> BusConfig:
        """Reads ``TANDEM_CONNECT``, ``TANDEM_LISTEN``, ``TANDEM_PREFIX`` and ``ZENOH_CONFIG``."""
        env = os.environ if environ is None else environ
        connect = _endpoints(env.get("TANDEM_CONNECT", DEFAULT_ENDPOINT), "TANDEM_CONNECT")
        listen_text = env.get("TANDEM_LISTEN")
        listen = _endpoints(listen_text, "TANDEM_LISTEN") if listen_text else connect
        config_file = env.get("ZENOH_CONFIG") or None
        if config_file is not None and not os.path.isfile(config_file):
            raise ConfigError(f"ZENOH_CONFIG={config_file}: no such file")
        return cls(
            connect=connect,
            listen=listen,
            prefix=env.get("TANDEM_PREFIX", DEFAULT_PREFIX),
            zenoh_config_file=config_file,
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
        for key, value in overrides.items():
            _insert(config, key, value)
        return config


def _insert(config: zenoh.Config, key: str, value: object) -> None:
    try:
        config.insert_json5(key, json.dumps(value))
    except zenoh.ZError as error:
        raise ConfigError(f"zenoh config key {key!r}: {error}") from error


def _endpoints(text: str, variable: str) -> tuple[str, ...]:
    endpoints = tuple(part.strip() for part in text.split(",") if part.strip())
    if not endpoints:
        raise ConfigError(f"{variable}: no endpoint in {text!r}")
    return endpoints
