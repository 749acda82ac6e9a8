"""``tandem run human``: the simulated person on the bus.

Moves messages only: the planner's state, the recognised gestures of its wearer, the cell's
objects and the backend's seats go to a :class:`~tandem.human.performer.Performer`; the samples
its person's motion releases go out as :class:`~tandem.messages.ImuBatch` messages (the
wearable) and :class:`~tandem.messages.HumanHand` messages (the hand, 50 Hz), from the same
motion at the same stamps. It reports how far it got in its status.
"""

from __future__ import annotations

import argparse
import logging
from contextlib import suppress

from tandem.bus import Bus, NoReply
from tandem.clock import Clock
from tandem.messages import (
    TOPICS,
    BackendDescription,
    Gesture,
    ImuBatch,
    PlannerState,
    WorldObjects,
)
from tandem.planner import find_task, load_task
from tandem.service import Health, Service
from tandem.services import DEFAULT_TASK

from .actor import Actor
from .cellview import CellView
from .generation import SCREWING_SEATS
from .imu import RATE_HZ, WristImu
from .motionfile import find_motions, load_motions
from .performer import Performer
from .population import DEMO_PERSON, MAX_PERSON, draw_person
from .sequence import human_agents, parse_sequence, task_gestures, task_hyperarcs
from .wearable import Wearable

__all__ = ["HumanService"]

STATE_QUERY_S = 2.0
DESCRIBE_QUERY_S = 5.0

log = logging.getLogger("tandem.human")


class HumanService(Service):
    """Performs a sequence of the task's human actions with a simulated person's body."""

    name = "human"
    tick_s = 0.01

    def __init__(
        self,
        bus: Bus,
        performer: Performer,
        wearer: str,
        min_confidence: float = 0.0,
        clock: Clock | None = None,
    ) -> None:
        super().__init__(bus, clock)
        self.performer = performer
        self.min_confidence = min_confidence
        self.view = performer.actor.view
        self.wearer = wearer
        self.batch_seq = 0

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--task", default=DEFAULT_TASK, help="a shipped task's name, or a task file (YAML)"
        )
        parser.add_argument("--sequence", required=True, help="actions, comma-separated")
        parser.add_argument("--wearer", default="operator")
        parser.add_argument(
            "--person",
            type=int,
            default=DEMO_PERSON,
            help=f"who performs (0-{MAX_PERSON}; default {DEMO_PERSON}, held out of HAR's "
            "training; docs/human.md)",
        )
        parser.add_argument("--seed", type=int, default=0, help="seed of this run's variation")

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace, clock: Clock) -> HumanService:
        task = load_task(find_task(arguments.task))  # a TaskError stops it: exit code 2
        motions = load_motions(find_motions(task), task)  # so does a MotionFileError
        person = draw_person(arguments.person)
        now = clock.now()
        actor = Actor(person, CellView(), arguments.seed, now)
        # in a simulated cell the wearable's stamps are the cell's time
        started = 0.0 if clock.simulated else now
        wearable = Wearable(actor, WristImu(person.sensor, arguments.seed), started, now)
        performer = Performer(
            parse_sequence(arguments.sequence, task_gestures(task), task_hyperarcs(task)),
            human_agents(task),
            motions,
            actor,
            wearable,
        )
        return cls(bus, performer, arguments.wearer, task.settings.min_confidence, clock)

    def setup(self) -> None:
        self.imu = self.bus.publisher(TOPICS.imu, wearer=self.wearer)
        self.hand = self.bus.publisher(TOPICS.human_hand)
        self.on(TOPICS.planner_state, self.on_state)
        self.on(TOPICS.gesture, self.on_gesture)
        self.on(TOPICS.world_objects, self.on_objects)
        with suppress(NoReply):  # the planner is not up yet: its first published state will do
            self.performer.on_state(self.bus.query_one(TOPICS.planner_state_query, STATE_QUERY_S))
        try:
            self.on_description(self.bus.query_one(TOPICS.describe, DESCRIBE_QUERY_S))
        except NoReply:
            log.warning("no backend described the cell: the person knows no seats")
        now = self.clock.now()  # the person is in the cell from the start
        self.performer.actor.step(now)
        self.hand.put(self.performer.wearable.hand(now))

    def on_state(self, state: PlannerState, key: str) -> None:
        self.performer.on_state(state)

    def on_gesture(self, gesture: Gesture, key: str) -> None:
        """A gesture of this wearer counts as seen by the cell only at the task's
        ``min_confidence`` or above (the planner ignores the others): otherwise the person,
        seeing no response, performs the action again."""
        if gesture.wearer == self.wearer and gesture.confidence >= self.min_confidence:
            self.performer.on_gesture(gesture.label, gesture.stream, gesture.seq)

    def on_objects(self, objects: WorldObjects, key: str) -> None:
        self.view.on_objects(objects)

    def on_description(self, description: BackendDescription) -> None:
        self.view.on_description(description)
        known = set(description.objects)
        if not description.seats and all(
            {seat.object, seat.on} <= known for seat in SCREWING_SEATS
        ):  # a backend that describes no seats (older than seats) of the screwing cell
            log.warning("the backend describes no seats: taking the screwing cell's")
            self.view.seats.update({seat.name: seat for seat in SCREWING_SEATS})
        objects, seats = self.performer.motions.names()
        missing_objects = objects - set(description.objects)
        missing_seats = seats - {seat.name for seat in description.seats}
        if missing_objects or missing_seats:
            log.warning(
                "the %s backend lacks %s: the motions that need them will not be performed",
                description.backend,
                ", ".join(sorted(missing_objects | missing_seats)),
            )

    def health(self) -> Health:
        return dict(self.performer.progress())

    def tick(self) -> None:
        now = self.clock.now()
        batches = self.performer.step(now)
        for hand in self.performer.wearable.hands_due(now):
            self.hand.put(hand)
        for batch in batches:
            self.imu.put(
                ImuBatch(
                    wearer=self.wearer,
                    rate_hz=RATE_HZ,
                    stamps=tuple(batch.stamps.tolist()),
                    acceleration=tuple(tuple(row) for row in batch.acceleration.tolist()),
                    seq=self.batch_seq,
                    wrist=self.performer.actor.person.body.handedness,
                )
            )
            self.batch_seq += 1
