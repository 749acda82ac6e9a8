"""When the simulated person performs what: the sequence played against the planner's state.

An entry is performed when it is the person's turn (the planner suggests a human action, or
the robot waits in null or ambiguous mode); an entry written ``!Name`` is performed at once.
A performance that HAR does not recognise within :data:`RECOGNITION_WAIT_S` is tried again,
up to :data:`ATTEMPTS` times in all.
"""

from __future__ import annotations

import logging

import numpy as np

from tandem.messages import PlannerState

from .sequence import Entry
from .wearable import Wearable

__all__ = ["ATTEMPTS", "IDLE_CHUNK_S", "RECOGNITION_WAIT_S", "Performer"]

IDLE_CHUNK_S = 1.0
"""Idle motion queued at a time [s]."""
RECOGNITION_WAIT_S = 4.0
"""How long after a performance ends its gesture may still be recognised [s]."""
ATTEMPTS = 2
"""Performances of one entry before moving on."""

log = logging.getLogger("tandem.human")


class Performer:
    """Performs a sequence of a task's human actions through a wearable.

    Args:
        entries: The sequence.
        humans: The task's human agents (a suggestion to one of them is the person's turn).
        wearable: The sensor the motions are queued on.
        seed: Seed of the motions (each performance and idle chunk derives its own).
        horizon_s: Motion to keep queued ahead of the clock [s]: at least the caller's
            period between :meth:`step` calls, so the stream never runs dry.
    """

    def __init__(
        self,
        entries: tuple[Entry, ...],
        humans: frozenset[str],
        wearable: Wearable,
        seed: int,
        horizon_s: float,
    ) -> None:
        self.entries = entries
        self.humans = humans
        self.wearable = wearable
        self.seed = seed
        self.horizon_s = horizon_s
        self.position = 0
        self.attempt = 0
        self.chunks = 0
        self.state: PlannerState | None = None
        self.acting = False
        self.recognised: list[str] = []
        self.performed_at: float | None = None

    def on_state(self, state: PlannerState) -> None:
        """Takes the planner's state, unless an older one than the newest seen."""
        if self.state is None or state.seq > self.state.seq:
            self.state = state

    def on_gesture(self, label: str) -> None:
        """Takes a gesture HAR recognised on this person's wearable."""
        self.recognised.append(label)

    def progress(self) -> dict[str, str | float | bool]:
        """Entries performed, entries in all, the current entry's action, whether acting."""
        current = self.entries[self.position].action if self.position < len(self.entries) else ""
        return {
            "performed": float(self.position),
            "entries": float(len(self.entries)),
            "current": current,
            "acting": self.acting,
        }

    def step(self, now: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """Advances to monotonic time ``now`` [s]; returns the sample batches now due
        ((stamps [s], accelerations [m/s²]) each, in order)."""
        due = list(self.wearable.due(now))
        if self.position < len(self.entries):
            self._decide(now)
        if self.wearable.queued_s < self.horizon_s:
            self.chunks += 1
            self.wearable.queue_idle(IDLE_CHUNK_S, self.seed * 7919 + self.chunks)
        return due

    def _decide(self, now: float) -> None:
        entry = self.entries[self.position]
        if self.acting:
            if entry.gesture in self.recognised:  # HAR saw it: on to the next entry
                log.info("%s recognised", entry.action)
                self._next_entry()
            elif self.wearable.performing:
                pass
            elif self.performed_at is None:
                self.performed_at = now
            elif now - self.performed_at > RECOGNITION_WAIT_S:
                self._retry(entry)
            return
        if self.state is not None and (entry.at_once or self._my_turn(self.state)):
            log.info(
                "performing %s (%s), attempt %d", entry.action, entry.gesture, self.attempt + 1
            )
            self.recognised.clear()
            self.acting = True
            self.performed_at = None
            self.wearable.queue_gesture(
                entry.gesture, self.seed * 1000 + self.position * 10 + self.attempt
            )

    def _my_turn(self, state: PlannerState) -> bool:
        if state.solved:
            return False
        if state.mode in ("null", "ambiguous"):
            return True
        return any(action.agent in self.humans for action in state.next)

    def _next_entry(self) -> None:
        self.position += 1
        self.attempt = 0
        self.acting = False
        if self.position == len(self.entries):
            log.info("performed every action of the sequence")

    def _retry(self, entry: Entry) -> None:
        self.attempt += 1
        self.acting = False
        if self.attempt >= ATTEMPTS:
            log.warning(
                "%s was not recognised after %d attempts; moving on", entry.action, ATTEMPTS
            )
            self._next_entry()
            return
        log.info("%s was not recognised; performing it again", entry.action)
