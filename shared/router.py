"""``tandem router``: a Zenoh router for a work cell, in-process with zenoh-python."""

from __future__ import annotations

import logging
import signal
import threading

from tandem.bus import Bus, BusError
from tandem.config import BusConfig, ConfigError

log = logging.getLogger("tandem.router")


def run_router(config: BusConfig) -> int:
    """Serves as a router on ``config.listen`` until SIGINT/SIGTERM; returns the exit code."""
    stopping = threading.Event()
    previous = {
        number: signal.signal(number, lambda *_: stopping.set())
        for number in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        with Bus("router", config, mode="router"):
            log.info("router listening on %s%s", ", ".join(config.listen), _guards(config))
            stopping.wait()
    except (BusError, ConfigError) as error:
        log.error("router: %s", error)
        return 1
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    log.info("router stopped")
    return 0


def _guards(config: BusConfig) -> str:
    """What the router enforces, for its log: `` (passwords, mutual TLS, ...)``."""
    guards = [
        name
        for name, on in (
            ("passwords", config.users_file is not None),
            ("mutual TLS" if config.mtls else "TLS", config.tls_cert is not None),
            (f"access control by {config.acl}", config.acl is not None),
        )
        if on
    ]
    return f" ({', '.join(guards)})" if guards else ""
