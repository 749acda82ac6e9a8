"""``tandem up``: the router and every service as supervised OS processes.

Each child's output is prefixed with its name; a child that exits is restarted with
exponential backoff (reset once it has run for a while); SIGINT/SIGTERM stops every service,
then the router, and kills whatever is still there after a grace period, so nothing is left
behind. Children also receive SIGTERM if the launcher itself dies (Linux ``PR_SET_PDEATHSIG``).
In a secure cell (``--secure``, docs/security.md) every child gets its own credentials and the
router its certificate, passwords and access control, through its environment.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO

from tandem.config import BusConfig, ConfigError
from tandem.errors import TandemError
from tandem.security import ROUTER, SecureCell, secure_cell
from tandem.services import SERVICES, LaunchOptions

BACKOFF_INITIAL_S = 0.5
BACKOFF_MAX_S = 8.0
STABLE_AFTER_S = 10.0
STOP_GRACE_S = 3.0
ROUTER_READY_S = 10.0

_LIBC = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
_PR_SET_PDEATHSIG = 1


class LaunchError(TandemError, RuntimeError):
    """The cell cannot be started as asked."""


def die_with_parent() -> None:
    """For ``preexec_fn``: the child gets SIGTERM when the process that started it dies."""
    if sys.platform == "linux":
        _LIBC.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


@dataclass
class Child:
    """One supervised process."""

    name: str
    argv: tuple[str, ...]
    environment: Mapping[str, str] = field(default_factory=dict)
    restart_argv: tuple[str, ...] | None = None
    process: subprocess.Popen[str] | None = None
    started_at: float = 0.0
    restarts: int = 0
    backoff_s: float = BACKOFF_INITIAL_S
    restart_at: float | None = None
    readers: list[threading.Thread] = field(default_factory=list)


class Supervisor:
    """Starts, watches, restarts and stops a list of children, router first.

    Args:
        router: The router's command line.
        services: ``(name, argv)`` of each service, in start order.
        config: Bus configuration (the router's listen endpoint is awaited before services
            start).
        output: Where the prefixed logs go.
        environments: Variables added to the environment of a child, by name (``router`` for
            the router), e.g. each one's credentials in a secure cell.
        restarts: The command line a service runs when restarted, by name, where it differs
            from its first (a planner started with ``--fresh`` resumes from its journal).
    """

    def __init__(
        self,
        router: tuple[str, ...],
        services: Sequence[tuple[str, tuple[str, ...]]],
        config: BusConfig,
        output: IO[str] | None = None,
        environments: Mapping[str, Mapping[str, str]] | None = None,
        restarts: Mapping[str, tuple[str, ...]] | None = None,
    ) -> None:
        extra = environments or {}
        again = restarts or {}
        self.router = Child("router", router, extra.get("router", {}))
        self.services = [
            Child(name, argv, extra.get(name, {}), again.get(name)) for name, argv in services
        ]
        self.service_names = [child.name for child in self.services]
        self.config = config
        self.output = output or sys.stdout
        self._stopping = threading.Event()
        self._write_lock = threading.Lock()
        self._width = max(len(name) for name in ["launcher", "router", *self.service_names])

    def say(self, name: str, line: str) -> None:
        """Writes one line with the child's name in front."""
        with self._write_lock:
            self.output.write(f"{name:<{self._width}} | {line.rstrip()}\n")
            self.output.flush()

    def stop(self) -> None:
        """Asks :meth:`run` to stop everything (safe from signal handlers)."""
        self._stopping.set()

    def run(self, duration_s: float | None = None) -> int:
        """Runs until :meth:`stop` or ``duration_s``; returns 0 on a clean stop."""
        host, port = _tcp_address(self.config.listen[0])
        if host is not None and _port_open(host, port):
            raise LaunchError(
                f"something already listens on {self.config.listen[0]}: stop it, or choose "
                "another endpoint with TANDEM_LISTEN and TANDEM_CONNECT"
            )
        deadline = None if duration_s is None else time.monotonic() + duration_s
        try:
            self._start(self.router)
            if host is not None:
                self._await_port(host, port)
            for child in self.services:
                self._start(child)
            while not self._stopping.wait(0.05):
                if deadline is not None and time.monotonic() >= deadline:
                    break
                for child in [self.router, *self.services]:
                    self._watch(child)
        finally:
            self._shutdown()
        return 0

    def _start(self, child: Child) -> None:
        environment = dict(os.environ, PYTHONUNBUFFERED="1") | dict(child.environment)
        child.process = subprocess.Popen(
            child.argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            env=environment,
            start_new_session=True,
            preexec_fn=die_with_parent,
        )
        child.started_at = time.monotonic()
        child.restart_at = None
        reader = threading.Thread(
            target=self._relay, args=(child.name, child.process.stdout), daemon=True
        )
        reader.start()
        child.readers = [reader]
        self.say("launcher", f"started {child.name} (pid {child.process.pid})")

    def _relay(self, name: str, stream: IO[str] | None) -> None:
        if stream is None:
            return
        for line in stream:
            self.say(name, line)

    def _await_port(self, host: str, port: int) -> None:
        deadline = time.monotonic() + ROUTER_READY_S
        while not _port_open(host, port):
            process = self.router.process
            if process is not None and process.poll() is not None:
                raise LaunchError(f"the router exited with code {process.returncode}")
            if time.monotonic() > deadline:
                raise LaunchError(f"the router did not listen on {host}:{port} in time")
            time.sleep(0.02)

    def _watch(self, child: Child) -> None:
        now = time.monotonic()
        if child.restart_at is not None:
            if now >= child.restart_at:
                child.restarts += 1
                child.argv = child.restart_argv or child.argv
                self._start(child)
            return
        process = child.process
        if process is None or process.poll() is None:
            return
        if now - child.started_at >= STABLE_AFTER_S:
            child.backoff_s = BACKOFF_INITIAL_S
        self.say(
            "launcher",
            f"{child.name} exited ({_describe_exit(process.returncode)}); "
            f"restarting in {child.backoff_s:.1f} s",
        )
        child.restart_at = now + child.backoff_s
        child.backoff_s = min(child.backoff_s * 2, BACKOFF_MAX_S)

    def _shutdown(self) -> None:
        """SIGTERM to the services, then the router; SIGKILL after the grace period."""
        for group in (self.services, [self.router]):
            running = [c for c in group if c.process is not None and c.process.poll() is None]
            for child in running:
                with contextlib.suppress(ProcessLookupError):
                    child.process.send_signal(signal.SIGTERM)  # type: ignore[union-attr]
            deadline = time.monotonic() + STOP_GRACE_S
            for child in running:
                process = child.process
                assert process is not None
                try:
                    process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    self.say("launcher", f"{child.name} did not stop in time; killing it")
                    process.kill()
                    process.wait()
            for child in group:
                for reader in child.readers:
                    reader.join(timeout=1.0)
        self.say("launcher", "all stopped")


def _describe_exit(code: int) -> str:
    if code < 0:
        return f"signal {signal.Signals(-code).name}"
    return f"code {code}"


def _tcp_address(endpoint: str) -> tuple[str | None, int]:
    protocol, _, address = endpoint.partition("/")
    if protocol not in ("tcp", "tls"):
        return None, 0
    host, _, port = address.rpartition(":")
    host = host.strip("[]")
    return ("127.0.0.1" if host in ("0.0.0.0", "::", "") else host), int(port)


def _port_open(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        probe.settimeout(0.2)
        return probe.connect_ex((host, port)) == 0


def tandem_command(*arguments: str) -> tuple[str, ...]:
    """A ``tandem`` command line run with this interpreter."""
    return (sys.executable, "-m", "tandem", *arguments)


def open_secure_cell(options: LaunchOptions, config: BusConfig) -> SecureCell | None:
    """The secure settings of the cell, if ``options.secure``; raises :class:`LaunchError`
    when its secrets are unusable (a file missing, ...)."""
    if not options.secure:
        return None
    try:
        return secure_cell(config, Path(options.secrets), options.mtls)
    except ConfigError as error:
        raise LaunchError(str(error)) from error


def cell_supervisor(
    options: LaunchOptions,
    config: BusConfig,
    output: IO[str] | None = None,
    cell: SecureCell | None = None,
) -> Supervisor:
    """The supervisor of the router and every registered service (each with its own
    credentials in a secure ``cell``). A cell started ``fresh`` starts over once: services
    restarted later resume from their journals."""
    resume = replace(options, fresh=False)
    return Supervisor(
        tandem_command("router"),
        [(spec.name, tandem_command(*spec.command(options))) for spec in SERVICES],
        config if cell is None else cell.config(ROUTER),
        output,
        None if cell is None else cell.environments(),
        {
            spec.name: tandem_command(*spec.command(resume))
            for spec in SERVICES
            if spec.command(resume) != spec.command(options)
        },
    )


def up(
    options: LaunchOptions,
    config: BusConfig,
    duration_s: float | None = None,
    output: IO[str] | None = None,
) -> int:
    """Starts the router and every registered service; returns when stopped."""
    supervisor = cell_supervisor(options, config, output, open_secure_cell(options, config))
    previous = {
        number: signal.signal(number, lambda *_: supervisor.stop())
        for number in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        return supervisor.run(duration_s)
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
