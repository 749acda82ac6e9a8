"""The frame every Tandem service runs in.

A :class:`Service` owns a :class:`~tandem.bus.Bus`, declares its liveliness token and its
status queryable, and does all its work on one thread: subscriptions only decode, validate and
enqueue on Zenoh's threads, and the service's thread takes messages from the queue in order.
SIGINT and SIGTERM stop the loop; leaving :func:`run_service` undeclares everything and closes
the session.
"""

from __future__ import annotations

import argparse
import logging
import os
import queue
import signal
import sys
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, TypeVar

from tandem.bus import Bus, BusError
from tandem.config import BusConfig, ConfigError
from tandem.errors import CONFIGURATION_EXIT, TandemError
from tandem.messages import TOPICS, ServiceStatus, Topic
from tandem.schema import Message

M = TypeVar("M", bound=Message)
Health = dict[str, str | float | bool | None]

log = logging.getLogger("tandem.service")


class Service(ABC):
    """Base of every service.

    Subclasses set :attr:`name`, declare their subscriptions with :meth:`on` and their
    publishers in :meth:`setup`, and may override :meth:`tick` (called every
    :attr:`tick_s` seconds on the service thread) and :meth:`health`.
    """

    name: ClassVar[str]
    tick_s: float = 0.1

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self.started = time.monotonic()
        self._inbox: queue.SimpleQueue[tuple[Callable[[Any, str], None], Any, str] | None] = (
            queue.SimpleQueue()
        )
        self._stopping = threading.Event()

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        """Adds the service's own command-line options."""

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace) -> Service:
        """Builds the service from its command-line options; raises ValueError or OSError."""
        return cls(bus)

    @abstractmethod
    def setup(self) -> None:
        """Declares subscriptions, publishers and queryables (on the service thread)."""

    def tick(self) -> None:
        """Periodic work, on the service thread."""

    def health(self) -> Health:
        """Service-specific status fields; called on a Zenoh thread, so only read state."""
        return {}

    def on(self, topic: Topic[M], handler: Callable[[M, str], None], **parameters: str) -> None:
        """Subscribes to ``topic``; ``handler(message, key)`` runs on the service thread."""

        def enqueue(message: M, key: str) -> None:
            self._inbox.put((handler, message, key))

        self.bus.subscribe(topic, enqueue, **parameters)

    def on_liveliness(self, handler: Callable[[bool, str], None]) -> None:
        """Calls ``handler(alive, name)`` on the service thread whenever the liveliness token
        of a process appears or vanishes (those alive at setup are reported at once)."""

        def enqueue(name: str, alive: bool) -> None:
            self._inbox.put((handler, alive, name))

        self.bus.watch_alive(enqueue)

    def status(self) -> ServiceStatus:
        """The reply to ``<service>/status``."""
        received, published, errors, last_error = self.bus.counters.snapshot()
        return ServiceStatus(
            service=self.name,
            pid=os.getpid(),
            uptime_s=time.monotonic() - self.started,
            received=received,
            published=published,
            errors=errors,
            last_error=last_error,
            health=self.health(),
        )

    def stop(self) -> None:
        """Asks the service loop to end (safe from any thread and from signal handlers)."""
        self._stopping.set()
        self._inbox.put(None)

    def run(self) -> None:
        """Declares everything, then serves until :meth:`stop`."""
        self.setup()
        self.bus.queryable(TOPICS.status, self.status, service=self.name)
        self.bus.declare_alive()
        log.info("%s ready (prefix %s)", self.name, self.bus.config.prefix)
        next_tick = time.monotonic() + self.tick_s
        while not self._stopping.is_set():
            try:
                item = self._inbox.get(timeout=max(0.0, next_tick - time.monotonic()))
            except queue.Empty:
                item = None
            if item is not None:
                handler, message, key = item
                self._guarded(key, handler, message, key)
            if time.monotonic() >= next_tick:
                next_tick = time.monotonic() + self.tick_s
                self._guarded("tick", self.tick)

    def _guarded(self, key: str, function: Callable[..., None], *arguments: Any) -> None:
        """Runs a handler; an exception is logged and counted, never fatal."""
        try:
            function(*arguments)
        except Exception as error:
            log.exception("%s: handler for %s failed", self.name, key)
            self.bus.counters.error(key, f"handler failed: {type(error).__name__}: {error}")


def configure_logging() -> None:
    """One log format for every process; level from ``TANDEM_LOG`` (default INFO)."""
    logging.basicConfig(
        level=os.environ.get("TANDEM_LOG", "INFO").upper(),
        format="%(asctime)s %(levelname)-7s %(name)s: %(message)s",
        stream=sys.stderr,
    )


def service_parser(service_type: type[Service]) -> argparse.ArgumentParser:
    """The command-line parser of ``tandem run <service>``."""
    parser = argparse.ArgumentParser(
        prog=f"tandem run {service_type.name}", description=service_type.__doc__
    )
    service_type.add_arguments(parser)
    return parser


def run_service(service_type: type[Service], argv: Sequence[str] | None = None) -> int:
    """Parses arguments, opens the bus, runs the service until SIGINT/SIGTERM.

    Returns the exit code: 0 after a clean stop, 1 when the bus cannot be opened,
    :data:`~tandem.errors.CONFIGURATION_EXIT` when the service's own configuration (task file,
    model file, ...) is unusable.
    """
    arguments = service_parser(service_type).parse_args(argv)
    configure_logging()
    try:
        bus = Bus(service_type.name, BusConfig.from_env())
    except (BusError, ConfigError) as error:
        log.error("%s: %s", service_type.name, error)
        return 1
    with bus:
        try:
            service = service_type.create(bus, arguments)
        except (TandemError, ValueError, OSError) as error:
            log.error("%s: %s", service_type.name, error)
            return CONFIGURATION_EXIT
        previous = {
            number: signal.signal(number, lambda *_: service.stop())
            for number in (signal.SIGINT, signal.SIGTERM)
        }
        try:
            service.run()
        finally:
            for number, handler in previous.items():
                signal.signal(number, handler)
    log.info("%s stopped", service_type.name)
    return 0
