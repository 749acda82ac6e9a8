"""The one test-support module for the bus: record what is said, ask a service for its
status, and start and stop service processes on a test router."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

from support.router import Router, wait_for
from tandem.bus import Bus, BusError
from tandem.config import BusConfig
from tandem.messages import TOPICS, BackendDescription, ServiceStatus, Topic
from tandem.schema import Message
from tandem.status import first_status

M = TypeVar("M", bound=Message)

"""The statuses that end a robot command in the controller's feedback."""

ECHO = str(Path(__file__).with_name("echo_service.py"))
"""The script of the echo service, a small service on the service frame (``echo``)."""


class Recorder:
    """Every message of some topics, in arrival order, with its arrival time [s, monotonic].

    Args:
        bus: The bus to subscribe on.
        topics: What to record.
        keep: How many messages of a topic are kept (the oldest go first).
    """

    def __init__(self, bus: Bus, *topics: Topic[Any], keep: int = 20_000) -> None:
        self.bus = bus
        self.keep = keep
        self._lock = threading.Lock()
        self._received: dict[str, list[tuple[float, Any]]] = {}
        for topic in topics:
            self._received[topic.key] = []
            bus.subscribe(topic, self._recorder(topic.key))

    def _recorder(self, name: str) -> Callable[[Message, str], None]:
        def record(message: Message, key: str) -> None:
            with self._lock:
                table = self._received[name]
                table.append((time.monotonic(), message))
                if len(table) > self.keep:
                    del table[: len(table) - self.keep]

        return record

    def arrivals(self, topic: Topic[M], after_s: float = 0.0) -> list[tuple[float, M]]:
        """(arrival [s, monotonic], message) of ``topic`` that arrived after ``after_s``."""
        with self._lock:
            return [entry for entry in self._received[topic.key] if entry[0] > after_s]

    def messages(self, topic: Topic[M], after_s: float = 0.0) -> list[M]:
        """The messages of ``topic`` that arrived after ``after_s`` [s, monotonic]."""
        return [message for _, message in self.arrivals(topic, after_s)]

    def heard_all(self) -> bool:
        """Whether every recorded topic has had a message."""
        with self._lock:
            return all(self._received.values())

    def latest(self, topic: Topic[M]) -> M:
        """The newest message of ``topic``; fails the test when none came."""
        with self._lock:
            received = self._received[topic.key]
            assert received, f"nothing received on {topic.key}"
            return received[-1][1]

    def wait(
        self, topic: Topic[M], predicate: Callable[[M], bool], timeout_s: float = 10.0
    ) -> M | None:
        """The first message of ``topic`` for which ``predicate`` holds, waiting up to
        ``timeout_s`` [s] for it; ``None`` if none came."""

        def found() -> M | None:
            return next((m for m in self.messages(topic) if predicate(m)), None)

        wait_for(found, timeout_s)
        return found()


def service_status(bus: Bus, service: str, timeout_s: float = 5.0) -> ServiceStatus:
    """The status of ``service``, which must be the one process answering for that name."""
    replies = bus.query(TOPICS.status, timeout_s, service=service)
    assert len(replies) == 1 and isinstance(replies[0][1], ServiceStatus), replies
    return replies[0][1]


def probe_status(config: BusConfig, service: str, timeout_s: float = 1.0) -> ServiceStatus | None:
    """:func:`first_status` on a bus of its own, opened on ``config`` for the query: ``None``
    also when the router is not up yet (slow on a loaded machine)."""
    try:
        bus = Bus("probe-status", config, connect_timeout_s=5.0)
    except BusError:
        return None
    with bus:
        return first_status(bus, service, timeout_s)


def health(bus: Bus, service: str, field: str, timeout_s: float = 3.0) -> object:
    """One field of a service's health, or ``None`` when it does not answer in time."""
    status = first_status(bus, service, timeout_s)
    return None if status is None else status.health.get(field)


def describe(bus: Bus, timeout_s: float = 5.0) -> BackendDescription:
    """The backend's description, from the one backend answering."""
    replies = bus.query(TOPICS.describe, timeout_s)
    assert len(replies) == 1 and isinstance(replies[0][1], BackendDescription), replies
    return replies[0][1]


def start_service(
    router: Router | Mapping[str, str], command: Iterable[str], *, quiet: bool = False
) -> subprocess.Popen[str]:
    """Starts ``python COMMAND`` (``-m tandem run NAME ...``, a module or a script) with the
    router's environment (or the environment given). Its output is piped for the test to
    read, or with ``quiet`` discarded (for long runs: a pipe nobody reads blocks the process
    once full)."""
    output = subprocess.DEVNULL if quiet else subprocess.PIPE
    return subprocess.Popen(
        [sys.executable, *command],
        env=dict(router.env if isinstance(router, Router) else router),
        stdin=subprocess.DEVNULL,
        stdout=output,
        stderr=output,
        text=True,
    )


def await_alive(
    router: Router, process: subprocess.Popen[str], name: str, ready_s: float = 30.0
) -> None:
    """Waits until ``name``'s liveliness token shows; kills ``process`` and fails the test
    with its error output if it does not within ``ready_s`` [s]."""
    with Bus("probe-alive", router.config) as bus:
        if wait_for(lambda: name in bus.alive(0.5), ready_s):
            return
    process.kill()
    _, error = process.communicate()
    raise AssertionError(f"{name} did not come up in {ready_s:g} s: {error}")


def stop_services(processes: Iterable[subprocess.Popen[str]], stop_s: float = 10.0) -> None:
    """SIGTERM to every process still running (SIGCONT first, for frozen ones), then SIGKILL
    to those that have not exited after ``stop_s`` [s]."""
    processes = list(processes)
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal.SIGCONT)
            process.terminate()
    for process in processes:
        try:
            process.wait(timeout=stop_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@contextmanager
def running_service(
    router: Router,
    name: str,
    *command: str,
    ready_s: float = 30.0,
    stop_s: float = 10.0,
    clean_exit: bool = False,
    quiet: bool = False,
) -> Iterator[subprocess.Popen[str]]:
    """``python COMMAND`` (default ``-m tandem run NAME``) until ``name``'s liveliness token
    shows; stopped on the way out, where with ``clean_exit`` it must exit with 0 (unless the
    test killed it)."""
    process = start_service(router, command or ("-m", "tandem", "run", name), quiet=quiet)
    try:
        await_alive(router, process, name, ready_s)
        yield process
    finally:
        if process.poll() is None:
            process.terminate()
            code = process.wait(timeout=stop_s)
            assert code == 0 or not clean_exit, f"{name} exited with {code}"
