"""The cell's clock: the wall clock on a real robot, the backend's time under ``--sim-time``.

Every service schedules its cell logic on one :class:`Clock` (its periodic work, waits,
staleness and deadman limits) and hands its ``now`` to the libraries, which never read a
clock themselves. :class:`WallClock` is the monotonic clock of the host. :class:`SimClock`
is the time of a simulated cell, as ROS has ``/clock``: the backend publishes it on
``cell/clock`` (:class:`~tandem.messages.ClockTick`), and it stands still when the backend
does. Both wait the same way, so a service's loop does not know which one it runs on.
"""

from __future__ import annotations

import heapq
import itertools
import math
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable

from tandem.errors import TandemError

__all__ = ["LOOK_AGAIN_S", "RESOLUTION_S", "Clock", "ClockError", "SimClock", "WallClock"]


class ClockError(TandemError, ValueError):
    """A time that cannot be the cell's (NaN, infinite or negative)."""


class Clock(ABC):
    """A monotonic time [s] that services schedule on.

    Attributes:
        simulated: Whether this is a simulated cell's time (it moves only when the backend
            steps).
    """

    simulated: bool

    @abstractmethod
    def now(self) -> float:
        """The time [s]."""

    @abstractmethod
    def timeout(self, deadline: float) -> float:
        """How long to block waiting for ``deadline`` [s, this clock] before looking again
        [s, wall]: 0 once it is reached. A simulated clock, whose time does not pass by
        itself, gives a while (:data:`LOOK_AGAIN_S`) and wakes the waiter through
        :meth:`wake_at`."""

    @abstractmethod
    def wake_at(self, deadline: float, wake: Callable[[], None]) -> None:
        """Arranges for ``wake()`` to be called, on any thread and without blocking, once
        the time reaches ``deadline`` [s]; a wall clock needs nothing of the kind (its
        :meth:`timeout` is exact) and does nothing."""

    @abstractmethod
    def sleep_until(self, deadline: float, halt: threading.Event) -> bool:
        """Blocks until the time reaches ``deadline`` [s] or ``halt`` is set; returns
        whether the deadline was reached."""


class WallClock(Clock):
    """The host's monotonic clock: the cell's time with a real robot."""

    simulated = False

    def now(self) -> float:
        return time.monotonic()

    def timeout(self, deadline: float) -> float:
        return max(0.0, deadline - time.monotonic())

    def wake_at(self, deadline: float, wake: Callable[[], None]) -> None:
        return None

    def sleep_until(self, deadline: float, halt: threading.Event) -> bool:
        while not halt.is_set():
            left = deadline - time.monotonic()
            if left <= 0:
                return True
            halt.wait(left)
        return False


LOOK_AGAIN_S = 0.25
"""A waiter on a simulated clock looks again this often [s, wall] (signals are handled
then), besides being woken when the time comes."""
RESOLUTION_S = 1e-6
"""A simulated clock reaches a deadline this close to it [s]: cell times are sums of steps,
which float rounding leaves a hair short of the deadline a service computed."""


class SimClock(Clock):
    """A simulated cell's time: what the backend last said it is.

    It starts unset (:meth:`now` is 0 until :meth:`advance` is first called; see
    :meth:`wait_started`) and only ever moves forward: a time older than the newest is
    ignored, as from a backend that was restarted, until the next tick catches up. A
    deadline counts as reached within :data:`RESOLUTION_S`.
    """

    simulated = True

    def __init__(self) -> None:
        self._time: float | None = None
        self._changed = threading.Condition()
        self._wakes: list[tuple[float, int, Callable[[], None]]] = []
        self._order = itertools.count()

    @property
    def started(self) -> bool:
        """Whether the backend has said the time at least once."""
        return self._time is not None

    def now(self) -> float:
        return 0.0 if self._time is None else self._time

    def advance(self, time_s: float) -> None:
        """Takes the backend's time ``time_s`` [s]; wakes whoever waits for it. Raises
        :class:`ClockError` for a time that is not finite or negative."""
        if not math.isfinite(time_s) or time_s < 0.0:
            raise ClockError(f"cell time must be finite and non-negative, got {time_s!r}")
        due: list[Callable[[], None]] = []
        with self._changed:
            if self._time is not None and time_s <= self._time:
                return
            self._time = time_s
            while self._wakes and self._wakes[0][0] <= time_s + RESOLUTION_S:
                due.append(heapq.heappop(self._wakes)[2])
            self._changed.notify_all()
        for wake in due:
            wake()

    def reached(self, deadline: float) -> bool:
        """Whether the time has reached ``deadline`` [s] (within :data:`RESOLUTION_S`)."""
        return self._time is not None and self._time >= deadline - RESOLUTION_S

    def timeout(self, deadline: float) -> float:
        return 0.0 if self.reached(deadline) else LOOK_AGAIN_S

    def wake_at(self, deadline: float, wake: Callable[[], None]) -> None:
        with self._changed:
            if not self.reached(deadline):
                heapq.heappush(self._wakes, (deadline, next(self._order), wake))
                return
        wake()

    def sleep_until(self, deadline: float, halt: threading.Event) -> bool:
        with self._changed:
            while not halt.is_set():
                if self.reached(deadline):
                    return True
                self._changed.wait(0.05)  # looks at ``halt`` again now and then
        return False

    def wait_started(self, halt: threading.Event, timeout_s: float | None = None) -> bool:
        """Blocks until the backend has said the time (or ``halt``, or ``timeout_s`` [s,
        wall]); returns whether it has."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        with self._changed:
            while self._time is None and not halt.is_set():
                left = 0.05 if deadline is None else min(0.05, deadline - time.monotonic())
                if left <= 0:
                    break
                self._changed.wait(left)
        return self._time is not None
