"""``tandem run human``: the simulated person on the bus.

Moves messages only: the planner's state and the recognised gestures of its wearer go to a
:class:`~tandem.human.performer.Performer`, and the samples it releases go out as
:class:`~tandem.messages.ImuBatch` messages. It reports how far it got in its status.
"""

from __future__ import annotations

import argparse
import time
from contextlib import suppress

from tandem.bus import Bus, NoReply
from tandem.messages import TOPICS, Gesture, ImuBatch, PlannerState
from tandem.planner import find_task, load_task
from tandem.service import Health, Service
from tandem.services import DEFAULT_TASK

from .performer import Performer
from .sequence import human_agents, parse_sequence, task_gestures
from .wearable import RATE_HZ, Wearable

__all__ = ["HumanService"]

STATE_QUERY_S = 2.0


class HumanService(Service):
    """Performs a sequence of the task's human actions through the wearable."""

    name = "human"
    tick_s = 0.01

    def __init__(self, bus: Bus, performer: Performer, wearer: str) -> None:
        super().__init__(bus)
        self.performer = performer
        self.wearer = wearer
        self.batch_seq = 0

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
        task = load_task(find_task(arguments.task))  # a TaskError stops it: exit code 2
        performer = Performer(
            parse_sequence(arguments.sequence, task_gestures(task)),
            human_agents(task),
            Wearable(arguments.seed, time.monotonic()),
            arguments.seed,
            horizon_s=2 * cls.tick_s + 1.0 / RATE_HZ,
        )
        return cls(bus, performer, arguments.wearer)

    def setup(self) -> None:
        self.imu = self.bus.publisher(TOPICS.imu, wearer=self.wearer)
        self.on(TOPICS.planner_state, self.on_state)
        self.on(TOPICS.gesture, self.on_gesture)
        with suppress(NoReply):  # the planner is not up yet: its first published state will do
            self.performer.on_state(self.bus.query_one(TOPICS.planner_state_query, STATE_QUERY_S))

    def on_state(self, state: PlannerState, key: str) -> None:
        self.performer.on_state(state)

    def on_gesture(self, gesture: Gesture, key: str) -> None:
        if gesture.wearer == self.wearer:
            self.performer.on_gesture(gesture.label)

    def health(self) -> Health:
        return dict(self.performer.progress())

    def tick(self) -> None:
        for stamps, acceleration in self.performer.step(time.monotonic()):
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
