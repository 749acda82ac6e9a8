"""Test helpers: a real Zenoh router process on a free loopback port, and polling."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from tandem.config import BusConfig

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def wait_port(port: int, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as probe:
            if probe.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.02)
    raise TimeoutError(f"nothing listens on port {port}")


class Router:
    """A ``tandem router`` process and the environment that reaches it."""

    def __init__(self, port: int, prefix: str) -> None:
        self.port = port
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.config = BusConfig(connect=(self.endpoint,), listen=(self.endpoint,), prefix=prefix)
        self.env = dict(
            os.environ,
            TANDEM_CONNECT=self.endpoint,
            TANDEM_LISTEN=self.endpoint,
            TANDEM_PREFIX=prefix,
            PYTHONUNBUFFERED="1",
        )
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "tandem", "router"], env=self.env, stdin=subprocess.DEVNULL
        )
        wait_port(self.port)

    def stop(self) -> None:
        """SIGTERM, then SIGKILL after 5 s: zenoh's router can hang closing a link to a peer
        that was frozen (SIGSTOP), as `tandem up` would after its grace period too."""
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5)


def wait_for(
    predicate: Callable[[], object], timeout_s: float = 5.0, interval_s: float = 0.01
) -> bool:
    """Polls ``predicate`` until it holds or ``timeout_s`` passes; returns its last value."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value or time.monotonic() > deadline:
            return bool(value)
        time.sleep(interval_s)
