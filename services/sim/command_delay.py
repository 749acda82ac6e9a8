"""Joint commands that act a fixed delay after the joint state they answer.

Under ``--sim-time`` the backend need not wait for the controller to answer the state it just
published: a command computed from the state of cell time ``t`` acts from ``t + delay_s``
on, as a real robot's command acts a transport delay after the state it was computed from.
With a delay of one step the backend takes its step while the controller computes, instead
of each waiting for the other; the run stays reproducible, since which command acts at each
step depends on stamps alone, not on when a command arrived. Nothing here reads a clock.
"""

from __future__ import annotations

import bisect
import math

from tandem.clock import RESOLUTION_S

from .backend import CheckedCommand
from .errors import BackendError

__all__ = ["CommandDelay"]


class CommandDelay:
    """Accepted joint commands waiting for their time to act.

    Args:
        delay_s: How long after its state's stamp a command acts [s, cell time], >= 0.

    Raises:
        BackendError: A delay that is negative or not finite.
    """

    def __init__(self, delay_s: float) -> None:
        if not (math.isfinite(delay_s) and delay_s >= 0.0):
            raise BackendError(f"command delay must be finite and >= 0 s, got {delay_s}")
        self.delay_s = delay_s
        self._stamps: list[float] = []
        self._commands: list[CheckedCommand] = []

    def __len__(self) -> int:
        return len(self._stamps)

    def add(self, stamp: float, command: CheckedCommand) -> None:
        """A command answering the state of ``stamp`` [s]; one of the same stamp replaces it."""
        index = bisect.bisect_left(self._stamps, stamp)
        if index < len(self._stamps) and self._stamps[index] == stamp:
            self._commands[index] = command
            return
        self._stamps.insert(index, stamp)
        self._commands.insert(index, command)

    def due(self, time_s: float) -> CheckedCommand | None:
        """The newest command whose time to act has come at cell time ``time_s`` [s], or None;
        it and every older one leave the queue."""
        count = bisect.bisect_right(self._stamps, time_s - self.delay_s + RESOLUTION_S)
        if count == 0:
            return None
        command = self._commands[count - 1]
        del self._stamps[:count], self._commands[:count]
        return command
