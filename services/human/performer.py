"""When the simulated person performs what: the sequence played against the planner's state.

An entry is performed when it is the person's turn (the planner suggests a human action, or
the robot waits in null or ambiguous mode); an entry written ``!Name`` is performed at once,
and one written ``Name@h`` as soon as hyperarc ``h`` is active too (the person takes a branch
as soon as it is open to them, whatever the robot is doing then: in the table task, a leg the
robot was about to fetch).
What the action physically does comes from the task's motion file, for the hyperarc the
planner names (:mod:`.motionfile`); the person acts only once it has seen the cell's objects.
Once HAR recognised an entry, the next waits for a planner's state that has taken that
gesture in (up to :data:`STATE_WAIT_S`): the person sees what the planner made of the gesture
before going on, so that a branch's motion does not depend on which message came first.
A performance that HAR does not recognise within :data:`RECOGNITION_WAIT_S` after it ends is
tried again, up to :data:`ATTEMPTS` times in all (in the cell as it is then: a pick-up whose
first try took hold begins by putting the object back, so that the gesture is whole again).
"""

from __future__ import annotations

import logging

from tandem.messages import PlannerState

from .actor import Actor
from .motionfile import Primitive, TaskMotions
from .sequence import Entry
from .wearable import Batch, Wearable

__all__ = ["ATTEMPTS", "RECOGNITION_WAIT_S", "STATE_WAIT_S", "Performer"]

RECOGNITION_WAIT_S = 4.0
"""How long after a performance ends its gesture may still be recognised [s]."""
ATTEMPTS = 3
"""Performances of one entry before moving on."""
STATE_WAIT_S = 1.0
"""How long after a recognised entry the next waits for a planner state that has taken its
gesture in [s]."""

log = logging.getLogger("tandem.human")


class Performer:
    """Performs a sequence of a task's human actions with a body and a wearable.

    Args:
        entries: The sequence.
        humans: The task's human agents (a suggestion to one of them is the person's turn).
        motions: What each action physically does.
        actor: The person's body.
        wearable: What the body's motion gives the cell.
    """

    def __init__(
        self,
        entries: tuple[Entry, ...],
        humans: frozenset[str],
        motions: TaskMotions,
        actor: Actor,
        wearable: Wearable,
    ) -> None:
        self.entries = entries
        self.humans = humans
        self.motions = motions
        self.actor = actor
        self.wearable = wearable
        self.position = 0
        self.attempt = 0
        self.state: PlannerState | None = None
        self.acting = False
        self.recognised: list[str] = []
        self.gesture_ids: dict[str, tuple[str, int]] = {}
        """Label -> stream and ``seq`` of its newest recognised gesture."""
        self.performed_at: float | None = None
        self.recognised_at: tuple[str, int, float] | None = None
        """The stream and ``seq`` of the gesture that last recognised an entry, and when [s]."""
        self.handovers: set[tuple[str, str]] = set()
        self.looks: frozenset[str] = frozenset()
        """The gestures the action under way looks like: its own and its primitives' (a
        leg set in its slot before it is screwed in looks like a put-down)."""
        self.misses = 0
        """Performances HAR did not recognise in time."""
        self.insertions = 0
        """Gestures HAR recognised that the person was not performing."""

    def on_state(self, state: PlannerState) -> None:
        """Takes the planner's state, unless an older one than the newest seen."""
        if self.state is None or state.seq > self.state.seq:
            self.state = state

    def on_gesture(self, label: str, stream: str = "", seq: int = -1) -> None:
        """Takes a gesture HAR recognised on this person's wearable, with its stream
        (``source/wearer``) and ``seq``, as the planner's state names them."""
        if not self.acting or label not in self.looks:
            self.insertions += 1
        self.recognised.append(label)
        self.gesture_ids[label] = (stream, seq)

    def progress(self) -> dict[str, str | float | bool]:
        """Entries performed, entries in all, the current entry's action, whether acting (its
        gesture not yet recognised), whether the body is still at an action (``busy``: a leg
        still being turned in after its screwing was recognised), and HAR's misses and
        insertions seen so far."""
        current = self.entries[self.position].action if self.position < len(self.entries) else ""
        return {
            "performed": float(self.position),
            "entries": float(len(self.entries)),
            "current": current,
            "acting": self.acting,
            "busy": self.actor.busy,
            "person": self.actor.person.name,
            "misses": float(self.misses),
            "insertions": float(self.insertions),
        }

    def step(self, now: float) -> list[Batch]:
        """Advances to monotonic time ``now`` [s]; returns the samples now due."""
        self._handover()
        if self.position < len(self.entries):
            self._decide(now)
        self.actor.step(now)
        return self.wearable.due(now)

    def _decide(self, now: float) -> None:
        entry = self.entries[self.position]
        if self.acting:
            if entry.gesture in self.recognised:  # HAR saw it: on to the next entry
                log.info("%s recognised", entry.action)
                self.recognised_at = (*self.gesture_ids.get(entry.gesture, ("", -1)), now)
                self._next_entry()
            elif self.actor.busy:
                pass
            elif self.performed_at is None:
                self.performed_at = now
            elif now - self.performed_at > RECOGNITION_WAIT_S:
                self._retry(entry)
            return
        if self.recognised_at is not None:
            stream, seq, at = self.recognised_at
            taken = self.state is not None and self.state.gestures.get(stream, -1) >= seq
            if not taken and now - at < STATE_WAIT_S:
                return
            self.recognised_at = None
        seen = self.actor.view.stamp >= 0.0
        if seen and self.state is not None and self._due(entry, self.state):
            hyperarc = entry.hyperarc or self._hyperarc(entry.action, self.state)
            log.info(
                "performing %s (%s) in %s, attempt %d",
                entry.action,
                entry.gesture,
                hyperarc or "no hyperarc",
                self.attempt + 1,
            )
            primitives = self._again(self.motions.motion(entry.action, hyperarc))
            self.recognised.clear()
            self.acting = True
            self.performed_at = None
            self.looks = frozenset({entry.gesture, *(p.gesture for p in primitives if p.gesture)})
            self.actor.perform(entry.action, primitives)

    def _handover(self) -> None:
        """Does the person's part (receive, give) of a robot's action the plan asks for now,
        once per hyperarc and action, whatever the sequence says."""
        state = self.state
        if state is None or self.actor.busy or self.actor.view.stamp < 0.0:
            return
        for suggested in state.next:
            key = (suggested.hyperarc, suggested.action)
            if key in self.motions.robot and key not in self.handovers:
                self.handovers.add(key)
                log.info("%s of %s: the person's part", suggested.action, suggested.hyperarc)
                self.actor.perform(suggested.action, self.motions.robot[key])
                return

    def _hyperarc(self, action: str, state: PlannerState) -> str | None:
        """The hyperarc the planner expects ``action`` of the person in: ``None`` when it
        expects it in none, or in several whose motions differ (the file's ``actions`` entry
        then says what the person does)."""
        hyperarcs = {
            suggested.hyperarc
            for suggested in state.next
            if suggested.action == action and suggested.agent in self.humans
        }
        motions = {self.motions.motion(action, hyperarc) for hyperarc in hyperarcs}
        return hyperarcs.pop() if len(motions) == 1 else None

    def _again(self, primitives: tuple[Primitive, ...]) -> tuple[Primitive, ...]:
        """``primitives``, begun by putting back what they take if the hand already holds it
        (a retried pick-up whose first try took hold): the gesture is shown again whole."""
        first = primitives[0]
        if self.attempt > 0 and first.kind == "take" and self.actor.held == first.object:
            return (Primitive("return", first.object), *primitives)
        return primitives

    def _due(self, entry: Entry, state: PlannerState) -> bool:
        """Whether ``entry`` is to be performed now: at once, on the person's turn, or, for an
        entry of a named hyperarc, once that hyperarc is active."""
        if entry.at_once or self._my_turn(state):
            return True
        return entry.hyperarc is not None and state.hyperarcs.get(entry.hyperarc) == "active"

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
        self.misses += 1
        self.attempt += 1
        self.acting = False
        if self.attempt >= ATTEMPTS:
            log.warning(
                "%s was not recognised after %d attempts; moving on", entry.action, ATTEMPTS
            )
            self._next_entry()
            return
        log.info("%s was not recognised; performing it again", entry.action)
