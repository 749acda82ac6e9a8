"""A robot backend run against the wall clock, without the bus.

Each turn of a :class:`BackendLoop` advances the backend by what its
:class:`~.pacing.Pacer` says is due, and returns the joint state to publish, with the
object list every :data:`OBJECTS_PERIOD_S` of backend time. A joint command must carry the
stamp of a joint state a turn returned less than :data:`COMMAND_STAMP_WINDOW_S` ago (wall
time): a command computed from an old state, from another run of the backend, or with a
made-up stamp is rejected and never applied. It never reads the clock: ``now`` is a
monotonic time [s], given with every call.
"""

from __future__ import annotations

from collections import deque
from typing import NamedTuple

from tandem.messages import HumanHand, JointCommand, JointState, WorldObjects

from .backend import Backend, CheckedCommand
from .errors import BackendError
from .pacing import Pacer

__all__ = [
    "COMMAND_STAMP_WINDOW_S",
    "OBJECTS_PERIOD_S",
    "BackendLoop",
    "BackendTurn",
    "PublishedStamps",
]

OBJECTS_PERIOD_S = 1 / 30
"""The object list is published this often [s, backend time]."""
COMMAND_STAMP_WINDOW_S = 0.5
"""A joint command's stamp must be that of a joint state published this recently [s, wall]."""


class PublishedStamps:
    """The stamps [s, backend time] of the joint states published in the last ``window_s``
    [s, wall]; a stamp published again keeps the time it was first published at."""

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._published: deque[tuple[float, float]] = deque()  # (monotonic [s], stamp [s])
        self._stamps: set[float] = set()

    def add(self, stamp: float, now: float) -> None:
        """A joint state of ``stamp`` was published at monotonic time ``now`` [s]."""
        if stamp not in self._stamps:
            self._published.append((now, stamp))
            self._stamps.add(stamp)
        self._forget(now)

    def recent(self, stamp: float, now: float) -> bool:
        """Whether a joint state of ``stamp`` was published in the window before ``now``."""
        self._forget(now)
        return stamp in self._stamps

    def _forget(self, now: float) -> None:
        published = self._published
        while published and now - published[0][0] > self.window_s:
            self._stamps.discard(published.popleft()[1])


class BackendTurn(NamedTuple):
    """What one turn asks to publish: the joint state, and the object list when it is due."""

    joint_state: JointState
    objects: WorldObjects | None


class BackendLoop:
    """Turns a backend in (scaled) real time and checks the commands sent to it.

    Args:
        backend: The backend.
        pacer: How much backend time each turn advances.
        now: Monotonic time [s] the run starts at (for the realtime factor).
    """

    def __init__(self, backend: Backend, pacer: Pacer, now: float) -> None:
        self.backend = backend
        self.pacer = pacer
        self.stamps = PublishedStamps(COMMAND_STAMP_WINDOW_S)
        self._next_objects_s = 0.0
        self.start(now)

    def start(self, now: float) -> None:
        """Counts the realtime factor from monotonic time ``now`` [s] and the backend's
        time now."""
        self._wall_start_s = now
        self._backend_start_s = self.backend.time_s

    def turn(self, now: float) -> BackendTurn:
        """Advances the backend to monotonic time ``now`` [s]; returns what to publish."""
        backend = self.backend
        backend.step(self.pacer.due(now))
        state = backend.joint_state()
        self.stamps.add(state.stamp, now)
        objects = None
        if backend.time_s >= self._next_objects_s:
            self._next_objects_s = backend.time_s + OBJECTS_PERIOD_S
            objects = backend.world_objects()
        return BackendTurn(state, objects)

    def on_command(self, command: JointCommand, now: float) -> str | None:
        """Applies a joint command that came at monotonic time ``now`` [s]; returns why it
        was rejected (counted by the backend too), or None when it was applied."""
        checked = self.check(command, now)
        if isinstance(checked, str):
            return checked
        self.backend.apply(checked)
        return None

    def check(self, command: JointCommand, now: float) -> CheckedCommand | str:
        """A joint command that came at monotonic time ``now`` [s], checked by the stamp rule
        and the backend but not applied; or why it was rejected (counted by the backend)."""
        if not self.stamps.recent(command.stamp, now):
            reason = (
                f"stamp: {command.stamp} s is not that of a joint state published in the last "
                f"{COMMAND_STAMP_WINDOW_S:g} s (now {self.backend.time_s:.3f} s); not applied"
            )
            return str(self.backend.reject(reason))
        try:
            return self.backend.check(command)
        except BackendError as error:
            return str(error)

    def on_hand(self, hand: HumanHand) -> str | None:
        """Puts the person's hand where ``hand`` says; returns why the message was refused
        (it changed nothing), or None."""
        try:
            self.backend.human_hand(hand)
        except BackendError as error:
            return str(error)
        return None

    def health(self, now: float) -> dict[str, str | float | bool | None]:
        """The backend's state and counters, and the realtime factor (backend s per wall s
        since :meth:`start`) at monotonic time ``now`` [s]."""
        backend = self.backend
        wall_s = now - self._wall_start_s
        backend_s = backend.time_s - self._backend_start_s
        return {
            "backend": backend.name,
            "time_s": backend.time_s,
            "realtime_factor": backend_s / wall_s if wall_s > 0 else 0.0,
            "holding": backend.holding,
            "held_since_s": backend.held_since_s,
            "last_command_s": backend.last_command_s,
            "deadman_holds": backend.deadman_holds,
            "rejected_commands": backend.rejected_commands,
            "last_rejection": backend.last_rejection,
            "lag_drops": self.pacer.lag_drops,
            "hand_messages": backend.hand.received,
            "hand_last_s": backend.hand.last_received_s,
        }
