"""The frame every Tandem service runs in.

A :class:`Service` owns a :class:`~tandem.bus.Bus`, declares its liveliness token and its
status queryable, and does all its work on one thread: subscriptions only decode, validate and
enqueue on Zenoh's threads, and the service's thread takes messages from the queue in order.
SIGINT and SIGTERM stop the loop; leaving :func:`run_service` undeclares everything and closes
the session.

Every service schedules on its :attr:`Service.clock`: the wall clock, or with ``--sim-time``
the cell's simulated time (:mod:`tandem.clock`), which a service follows from ``cell/clock``
unless it says otherwise (:attr:`Service.follows_cell_clock`).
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
from tandem.clock import Clock, ClockError, SimClock, WallClock
from tandem.config import BusConfig, ConfigError
from tandem.errors import CONFIGURATION_EXIT, TandemError
from tandem.messages import TOPICS, ClockTick, ServiceStatus, Topic
from tandem.schema import Message

M = TypeVar("M", bound=Message)
Health = dict[str, str | float | bool | None]

log = logging.getLogger("tandem.service")

CLOCK_WAIT_S = 120.0
"""How long a service under ``--sim-time`` waits for the backend's first clock tick [s]."""


class Service(ABC):
    """Base of every service.

    Subclasses set :attr:`name`, declare their subscriptions with :meth:`on` and their
    publishers in :meth:`setup`, and may override :meth:`tick` (called every
    :attr:`tick_s` seconds of :attr:`clock` on the service thread) and :meth:`health`.

    Attributes:
        follows_cell_clock: Under ``--sim-time``, whether :func:`run_service` gives the
            service a clock that follows ``cell/clock`` (the backend, which publishes it, and
            a service that takes the time from elsewhere say no).
    """

    name: ClassVar[str]
    tick_s: float = 0.1
    follows_cell_clock: ClassVar[bool] = True

    def __init__(self, bus: Bus, clock: Clock | None = None) -> None:
        self.bus = bus
        self.clock: Clock = clock if clock is not None else WallClock()
        self.started = time.monotonic()
        self._inbox: queue.SimpleQueue[tuple[Callable[[Any, str], None], Any, str] | None] = (
            queue.SimpleQueue()
        )
        self._stopping = threading.Event()

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        """Adds the service's own command-line options."""

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace, clock: Clock) -> Service:
        """Builds the service from its command-line options, on ``clock``; raises
        ValueError or OSError."""
        return cls(bus, clock)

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
        clock = self.clock
        next_tick = clock.now() + self.tick_s
        armed = None  # the deadline the clock was asked to wake the loop at
        while not self._stopping.is_set():
            if armed != next_tick:
                clock.wake_at(next_tick, self._wake)
                armed = next_tick
            try:
                item = self._inbox.get(timeout=clock.timeout(next_tick))
            except queue.Empty:
                item = None
            if item is not None:
                handler, message, key = item
                self._guarded(key, handler, message, key)
            if clock.timeout(next_tick) == 0.0:
                next_tick = clock.now() + self.tick_s
                self._guarded("tick", self.tick)

    def _wake(self) -> None:
        """Wakes the service loop (the clock reached its next tick)."""
        self._inbox.put((_nothing, None, "clock"))

    def _guarded(self, key: str, function: Callable[..., None], *arguments: Any) -> None:
        """Runs a handler; an exception is logged and counted, never fatal."""
        try:
            function(*arguments)
        except Exception as error:
            log.exception("%s: handler for %s failed", self.name, key)
            self.bus.counters.error(key, f"handler failed: {type(error).__name__}: {error}")


def _nothing(message: object, key: str) -> None:
    """The handler of a wake-up: the loop looks at its clock."""


def follow_cell_clock(bus: Bus) -> SimClock:
    """A clock that follows the backend's ``cell/clock``; a tick that is not a time (NaN,
    negative) is counted as an error on its key and changes nothing."""
    clock = SimClock()

    def advance(tick: ClockTick, key: str) -> None:
        try:
            clock.advance(tick.time_s)
        except ClockError as error:
            bus.counters.error(key, str(error))

    bus.subscribe(TOPICS.clock, advance)
    return clock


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
    parser.add_argument(
        "--sim-time",
        action="store_true",
        help="schedule on the simulated cell's time (cell/clock) instead of the wall clock",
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
        clock: Clock = WallClock()
        if arguments.sim_time and service_type.follows_cell_clock:
            clock = follow_cell_clock(bus)
            log.info("%s: waiting for the cell's clock", service_type.name)
            if not clock.wait_started(threading.Event(), CLOCK_WAIT_S):
                log.error("%s: no cell/clock after %.0f s", service_type.name, CLOCK_WAIT_S)
                return 1
        try:
            service = service_type.create(bus, arguments, clock)
        except (TandemError, ValueError, OSError) as error:
            log.error("%s: %s", service_type.name, error)
            return CONFIGURATION_EXIT
        previous = {
            number: signal.signal(number, lambda *_: service.stop())
            for number in (signal.SIGINT, signal.SIGTERM)
        }
        try:
            service.run()
        except (TandemError, OSError) as error:  # its setup could not have what it declares
            log.error("%s: %s", service_type.name, error)
            return CONFIGURATION_EXIT
        finally:
            for number, handler in previous.items():
                signal.signal(number, handler)
    log.info("%s stopped", service_type.name)
    return 0
