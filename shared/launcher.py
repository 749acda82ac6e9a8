"""``tandem up``: the router and every service as supervised OS processes.

Each child's output is prefixed with its name; a child that exits is restarted with
exponential backoff (reset once it has run for a while), except one that exits with a
configuration error (exit code 2: its task file, model file, ... is unusable), which stops the
whole cell with that service's last error line. SIGINT/SIGTERM stops every service, then the
router, and kills whatever is still there after a grace period, so nothing is left behind.
Children also receive SIGTERM if the launcher itself dies (Linux ``PR_SET_PDEATHSIG``).
The launcher answers ``launcher/status`` with what each child is doing (running, restarting,
stopped and why), which ``tandem status`` shows for the services that are absent.
In a secure cell (``--secure``, docs/security.md) every child gets its own credentials and the
router its certificate, passwords and access control, through its environment.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import re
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

from tandem.bus import Bus, BusError
from tandem.config import BusConfig, ConfigError
from tandem.errors import CONFIGURATION_EXIT, TandemError
from tandem.messages import TOPICS, ServiceStatus
from tandem.security import ROUTER, SecureCell, secure_cell
from tandem.services import SERVICES, LaunchOptions

BACKOFF_INITIAL_S = 0.5
BACKOFF_MAX_S = 8.0
STABLE_AFTER_S = 10.0
STOP_GRACE_S = 3.0
ROUTER_READY_S = 10.0
LAUNCHER = "launcher"
"""The launcher's name in its logs and on the bus (``launcher/status``)."""
ERROR_LINE = re.compile(r"\bERROR\s+\S+: (?P<message>.*)$")
"""A log line at level ERROR (:func:`tandem.service.configure_logging`), and its message."""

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
    exit_code: int | None = None
    last_error: str = ""
    stopped_because: str = ""

    def describe(self) -> str:
        """What the child is doing, in a few words: ``running, pid N``, ``restarting (...)``,
        ``stopped: why`` or ``not started``."""
        if self.stopped_because:
            return f"stopped: {self.stopped_because}"
        if self.restart_at is not None and self.exit_code is not None:
            return (
                f"restarting (exited with {_describe_exit(self.exit_code)}, "
                f"{self.restarts} restarts so far)"
            )
        if self.process is None:
            return "not started"
        return f"running, pid {self.process.pid}"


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
        answers_status: Whether to answer ``launcher/status`` on the bus of ``config`` (not
            in a secure cell, where the launcher has no identity of its own).
    """

    def __init__(
        self,
        router: tuple[str, ...],
        services: Sequence[tuple[str, tuple[str, ...]]],
        config: BusConfig,
        output: IO[str] | None = None,
        environments: Mapping[str, Mapping[str, str]] | None = None,
        restarts: Mapping[str, tuple[str, ...]] | None = None,
        answers_status: bool = True,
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
        self.answers_status = answers_status
        self.failure = ""
        """Why the cell was stopped by a service's configuration error, or ``""``."""
        self.started = time.monotonic()
        self._stopping = threading.Event()
        self._write_lock = threading.Lock()
        self._width = max(len(name) for name in [LAUNCHER, "router", *self.service_names])

    def say(self, name: str, line: str) -> None:
        """Writes one line with the child's name in front."""
        with self._write_lock:
            self.output.write(f"{name:<{self._width}} | {line.rstrip()}\n")
            self.output.flush()

    def stop(self) -> None:
        """Asks :meth:`run` to stop everything (safe from signal handlers)."""
        self._stopping.set()

    def status(self) -> ServiceStatus:
        """The reply to ``launcher/status``: each service's :meth:`Child.describe` in
        ``health``, by name, and the configuration error that stopped the cell, if any."""
        return ServiceStatus(
            service=LAUNCHER,
            pid=os.getpid(),
            uptime_s=time.monotonic() - self.started,
            received={},
            published={},
            errors={},
            last_error=self.failure,
            health={child.name: child.describe() for child in self.services},
        )

    def run(self, duration_s: float | None = None) -> int:
        """Runs until :meth:`stop` or ``duration_s``; returns 0 on a clean stop, and
        :data:`CONFIGURATION_EXIT` when a service's configuration error stopped the cell."""
        host, port = _tcp_address(self.config.listen[0])
        if host is not None and _port_open(host, port):
            raise LaunchError(
                f"something already listens on {self.config.listen[0]}: stop it, or choose "
                "another endpoint with TANDEM_LISTEN and TANDEM_CONNECT"
            )
        deadline = None if duration_s is None else time.monotonic() + duration_s
        bus: Bus | None = None
        try:
            self._start(self.router)
            if host is not None:
                self._await_port(host, port)
            for child in self.services:
                self._start(child)
            bus = self._answer_status()
            while not self._stopping.wait(0.05):
                if deadline is not None and time.monotonic() >= deadline:
                    break
                for child in [self.router, *self.services]:
                    self._watch(child)
        finally:
            self._shutdown()
            if bus is not None:
                bus.close()
        return CONFIGURATION_EXIT if self.failure else 0

    def _answer_status(self) -> Bus | None:
        """Opens the launcher's session and declares ``launcher/status`` on it (without a
        liveliness token: the launcher is no service of the cell)."""
        if not self.answers_status:
            return None
        try:
            bus = Bus(LAUNCHER, self.config, connect_timeout_s=ROUTER_READY_S)
        except BusError as error:
            self.say(LAUNCHER, f"cannot answer {LAUNCHER}/status: {error}")
            return None
        bus.queryable(TOPICS.status, self.status, service=LAUNCHER)
        return bus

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
            target=self._relay, args=(child, child.process.stdout), daemon=True
        )
        reader.start()
        child.readers = [reader]
        self.say(LAUNCHER, f"started {child.name} (pid {child.process.pid})")

    def _relay(self, child: Child, stream: IO[str] | None) -> None:
        """Prefixes and writes the child's lines; keeps the message of its last error line."""
        if stream is None:
            return
        for line in stream:
            self.say(child.name, line)
            error = ERROR_LINE.search(line.rstrip())
            if error is not None:
                child.last_error = error["message"]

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
        child.exit_code = process.returncode
        if process.returncode == CONFIGURATION_EXIT and child is not self.router:
            self._stop_cell(child)
            return
        if now - child.started_at >= STABLE_AFTER_S:
            child.backoff_s = BACKOFF_INITIAL_S
        self.say(
            LAUNCHER,
            f"{child.name} exited ({_describe_exit(process.returncode)}); "
            f"restarting in {child.backoff_s:.1f} s",
        )
        child.restart_at = now + child.backoff_s
        child.backoff_s = min(child.backoff_s * 2, BACKOFF_MAX_S)

    def _stop_cell(self, child: Child) -> None:
        """Stops everything because ``child`` exited with a configuration error, naming it
        and its last error line."""
        for reader in child.readers:  # the last lines of its output
            reader.join(timeout=1.0)
        why = child.last_error or "no error line in its output"
        child.stopped_because = f"configuration error (exit code {CONFIGURATION_EXIT}): {why}"
        self.failure = f"{child.name} exited with a configuration error: {why}"
        self.say(LAUNCHER, f"{self.failure}; not restarting it, stopping the cell")
        self._stopping.set()

    def _shutdown(self) -> None:
        """SIGTERM to the services, then the router; SIGKILL after the grace period."""
        for group in (self.services, [self.router]):
            running = [
                (child, child.process)
                for child in group
                if child.process is not None and child.process.poll() is None
            ]
            for _, process in running:
                with contextlib.suppress(ProcessLookupError):
                    process.send_signal(signal.SIGTERM)
            deadline = time.monotonic() + STOP_GRACE_S
            for child, process in running:
                try:
                    process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    self.say(LAUNCHER, f"{child.name} did not stop in time; killing it")
                    process.kill()
                    process.wait()
            for child in group:
                for reader in child.readers:
                    reader.join(timeout=1.0)
        for child in [self.router, *self.services]:
            if not child.stopped_because:
                child.stopped_because = "the cell was stopped"
        self.say(LAUNCHER, "all stopped")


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
        answers_status=cell is None,
    )


def up(
    options: LaunchOptions,
    config: BusConfig,
    duration_s: float | None = None,
    output: IO[str] | None = None,
) -> int:
    """Starts the router and every registered service; returns when stopped, with the exit
    code of :meth:`Supervisor.run`."""
    supervisor = cell_supervisor(options, config, output, open_secure_cell(options, config))
    previous = {
        number: signal.signal(number, lambda *_: supervisor.stop())
        for number in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        code = supervisor.run(duration_s)
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    if supervisor.failure:
        print(f"tandem up: {supervisor.failure}", file=sys.stderr)
    return code
