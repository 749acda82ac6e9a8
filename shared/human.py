"""A simulated human co-worker: performs a sequence of task actions as wrist-IMU streams.

The person wears the accelerometer; each action is streamed as synthetic acceleration of its
gesture (the HAR generator), so it reaches the planner only through recognition, as a real
person's would. An entry is performed when it is the person's turn (the planner suggests a
human action, or the robot waits in null or ambiguous mode); an entry written ``!Name`` is
performed at once. The process reports how far it got in its status.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from tandem.bus import Bus
from tandem.errors import TandemError
from tandem.messages import TOPICS, Gesture, ImuBatch, PlannerState
from tandem.recordings import Recording
from tandem.service import Health, Service
from tandem.services import DEFAULT_TASK

RATE_HZ = 50.0
BATCH_SAMPLES = 5
IDLE_CHUNK_S = 1.0
RECOGNITION_WAIT_S = 4.0
ATTEMPTS = 2

log = logging.getLogger("tandem.human")


class SequenceError(TandemError, ValueError):
    """A human sequence names actions the task does not give the human."""


@dataclass(frozen=True)
class Entry:
    """One action of the sequence: its name, gesture label, and whether to wait for the turn."""

    action: str
    gesture: str
    at_once: bool


def parse_sequence(text: str, gestures: dict[str, str]) -> tuple[Entry, ...]:
    """Parses ``A,!B,C`` against the human actions of a task (action -> gesture label)."""
    entries = []
    for position, raw in enumerate(text.split(","), start=1):
        name = raw.strip()
        at_once = name.startswith("!")
        name = name.removeprefix("!").strip()
        if name not in gestures:
            raise SequenceError(
                f"--human-sequence entry {position} {raw.strip()!r}: not a human action of the "
                f"task; known: {', '.join(sorted(gestures))}"
            )
        entries.append(Entry(name, gestures[name], at_once))
    return tuple(entries)


class Wearable:
    """The wrist sensor's sample stream: queued chunks of motion, released in real time.

    Between actions the person idles, so the stream never stops, as a worn sensor's would.
    Every chunk starts and ends in the rest pose, so chunks join without jumps.
    """

    def __init__(self, seed: int, started: float) -> None:
        from tandem.har.synthetic import Person

        self.person = Person.sample(seed)
        self.seed = seed
        self.started = started
        self.clock = 0.0  # time of the next sample to queue [s, wearable clock]
        self.stamps = np.empty(0)
        self.acceleration = np.empty((0, 3))
        self.gesture_until = -1.0

    def queue_gesture(self, label: str, seed: int) -> None:
        from tandem.har.synthetic import generate

        self._queue(generate(label, RATE_HZ, seed, person=self.person, start_s=self.clock))
        self.gesture_until = self.clock

    def queue_idle(self, duration_s: float, seed: int) -> None:
        from tandem.har.synthetic import generate_idle

        self._queue(
            generate_idle(duration_s, RATE_HZ, seed, person=self.person, start_s=self.clock)
        )

    @property
    def performing(self) -> bool:
        """Whether samples of a gesture are still to be sent."""
        return len(self.stamps) > 0 and self.stamps[0] < self.gesture_until

    @property
    def queued_s(self) -> float:
        """How much motion is queued [s]."""
        return self.clock - (float(self.stamps[0]) if len(self.stamps) else self.clock)

    def due(self, now: float) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """(stamps, accelerations) batches whose last sample time has come."""
        while len(self.stamps) >= 1:
            count = min(BATCH_SAMPLES, len(self.stamps))
            if self.started + self.stamps[count - 1] > now:
                return
            yield self.stamps[:count], self.acceleration[:count]
            self.stamps = self.stamps[count:]
            self.acceleration = self.acceleration[count:]

    def _queue(self, recording: Recording) -> None:
        self.stamps = np.concatenate([self.stamps, recording.stamps])
        self.acceleration = np.concatenate([self.acceleration, recording.acceleration])
        self.clock = float(recording.stamps[-1]) + 1.0 / RATE_HZ


class HumanService(Service):
    """Performs a sequence of the task's human actions through the wearable."""

    name = "human"
    tick_s = 0.01

    def __init__(
        self,
        bus: Bus,
        entries: tuple[Entry, ...],
        humans: frozenset[str],
        wearer: str,
        seed: int,
    ) -> None:
        super().__init__(bus)
        self.entries = entries
        self.humans = humans
        self.wearer = wearer
        self.seed = seed
        self.position = 0
        self.attempt = 0
        self.batch_seq = 0
        self.chunks = 0
        self.state: PlannerState | None = None
        self.wearable = Wearable(seed, time.monotonic())
        self.acting = False
        self.recognised: list[str] = []
        self.performed_at: float | None = None

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--task", default=DEFAULT_TASK, help="a shipped task's name, or a task file (YAML)"
        )
        parser.add_argument("--sequence", required=True, help="actions, comma-separated")
        parser.add_argument("--wearer", default="operator")
        parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic motion")

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace) -> HumanService:
        from tandem.planner import find_task, load_task

        task = load_task(find_task(arguments.task))
        gestures = {
            name: meaning.gesture
            for name, meaning in task.actions.items()
            if meaning.gesture is not None
        }
        entries = parse_sequence(arguments.sequence, gestures)
        humans = frozenset(name for name, agent in task.agents.items() if agent.kind == "human")
        return cls(bus, entries, humans, arguments.wearer, arguments.seed)

    def setup(self) -> None:
        self.imu = self.bus.publisher(TOPICS.imu, wearer=self.wearer)
        self.on(TOPICS.planner_state, self.on_state)
        self.on(TOPICS.gesture, self.on_gesture)
        replies = self.bus.query(TOPICS.planner_state_query, 2.0)
        if replies and isinstance(replies[0][1], PlannerState):
            self.state = replies[0][1]

    def on_state(self, state: PlannerState, key: str) -> None:
        if self.state is None or state.seq > self.state.seq:
            self.state = state

    def on_gesture(self, gesture: Gesture, key: str) -> None:
        if gesture.wearer == self.wearer:
            self.recognised.append(gesture.label)

    def health(self) -> Health:
        current = self.entries[self.position].action if self.position < len(self.entries) else ""
        return {
            "performed": float(self.position),
            "entries": float(len(self.entries)),
            "current": current,
            "acting": self.acting,
        }

    def tick(self) -> None:
        now = time.monotonic()
        self._stream(now)
        if self.position < len(self.entries):
            self._decide(now)
        if self.wearable.queued_s < 2 * self.tick_s + 1.0 / RATE_HZ:
            self.chunks += 1
            self.wearable.queue_idle(IDLE_CHUNK_S, self.seed * 7919 + self.chunks)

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

    def _stream(self, now: float) -> None:
        for stamps, acceleration in self.wearable.due(now):
            self.imu.put(
                ImuBatch(
                    wearer=self.wearer,
                    rate_hz=RATE_HZ,
                    stamps=tuple(stamps.tolist()),
                    acceleration=tuple(tuple(row) for row in acceleration.tolist()),
                    seq=self.batch_seq,
                )
            )
            self.batch_seq += 1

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
