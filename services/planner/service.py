"""``tandem run planner``: the cooperation planner on the bus.

An adapter: gestures from HAR, feedback from the controller, liveliness of the robot's
services and the tick go to one :class:`~.cooperation.Cooperation`, with the cell's time;
what it returns (robot commands, then the state and the suggestion) is published. The logic,
faults included, is described there. Each robot agent whose name can be a key chunk gets an
operator's query, ``planner/unblock/<agent>``, that lifts its blocks on the service thread.
"""

from __future__ import annotations

import argparse
import gc
import logging
import os
import time
from collections.abc import Callable
from pathlib import Path

from tandem.bus import Bus
from tandem.clock import Clock
from tandem.messages import TOPICS, Gesture, PlannerState, RobotFeedback
from tandem.service import Health, Service
from tandem.services import DEFAULT_TASK

from .cooperation import Cooperation, Publication
from .graph import AgentKind
from .journal import Journal, task_digest
from .shipped import find_task
from .taskfile import load_task

log = logging.getLogger("tandem.planner")


class PlannerService(Service):
    """Follows the human through the task and tells the robot what to do next."""

    name = "planner"

    def __init__(self, bus: Bus, cooperation: Cooperation, clock: Clock | None = None) -> None:
        super().__init__(bus, clock)
        self.cooperation = cooperation

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--task", default=DEFAULT_TASK, help="a shipped task's name, or a task file (YAML)"
        )
        parser.add_argument(
            "--journal",
            help="journal file (default: $TANDEM_STATE_DIR/planner/<task>.journal, "
            "TANDEM_STATE_DIR defaulting to ./var)",
        )
        parser.add_argument(
            "--fresh", action="store_true", help="set the journal aside and start over"
        )

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace, clock: Clock) -> PlannerService:
        path = find_task(arguments.task)
        task = load_task(path)
        journal_path = Path(
            arguments.journal
            or Path(os.environ.get("TANDEM_STATE_DIR", "var")) / "planner" / f"{task.name}.journal"
        )
        journal = Journal.open(journal_path, task.name, task_digest(path), arguments.fresh)
        log.info(
            "task %s from %s; journal %s (%d records)",
            task.name,
            path,
            journal_path,
            len(journal.records),
        )
        # microseconds since the epoch: a restarted planner's states follow its predecessor's
        cooperation = Cooperation(
            task, journal, first_state_seq=time.time_ns() // 1000, clock=time.perf_counter
        )
        # the task and the replayed state live as long as the process: out of the cyclic
        # collector's passes, which over a large graph took ~100 ms in the middle of an event
        gc.collect()
        gc.freeze()
        return cls(bus, cooperation, clock)

    def setup(self) -> None:
        self.state_publisher = self.bus.publisher(TOPICS.planner_state)
        self.suggestion_publisher = self.bus.publisher(TOPICS.suggestion)
        self.command_publisher = self.bus.publisher(TOPICS.robot_command)
        self.bus.queryable(TOPICS.planner_state_query, lambda: self.cooperation.state_message)
        for agent in self.cooperation.task.agents.values():
            if agent.kind == AgentKind.ROBOT and _is_key_chunk(agent.name):
                self.bus.queryable(
                    TOPICS.planner_unblock, self._unblock_answer(agent.name), agent=agent.name
                )
        self.on(TOPICS.gesture, self.on_gesture)
        self.on(TOPICS.robot_feedback, self.on_feedback)
        self.on_liveliness(self.on_alive)
        self._publish(self.cooperation.begin(self.clock.now()))

    def _unblock_answer(self, agent: str) -> Callable[[], PlannerState]:
        """The answer to ``planner/unblock/<agent>``: it queues the request for the service
        thread and replies with the state as it is."""

        def answer() -> PlannerState:
            self._inbox.put((self.on_unblock, agent, "planner/unblock"))  # the service thread
            return self.cooperation.state_message

        return answer

    def on_unblock(self, agent: str, key: str) -> None:
        self._publish(self.cooperation.on_unblock(agent, self.clock.now()))

    def tick(self) -> None:
        self._publish(self.cooperation.tick(self.clock.now()))

    def on_alive(self, alive: bool, name: str) -> None:
        self._publish(self.cooperation.on_alive(name, alive, self.clock.now()))

    def on_gesture(self, gesture: Gesture, key: str) -> None:
        self._publish(self.cooperation.on_gesture(gesture, self.clock.now()))

    def on_feedback(self, feedback: RobotFeedback, key: str) -> None:
        self._publish(self.cooperation.on_feedback(feedback, self.clock.now()))

    def health(self) -> Health:
        return dict(self.cooperation.health())

    def _publish(self, publication: Publication) -> None:
        for command in publication.commands:
            self.command_publisher.put(command)
        if publication.state is not None:
            self.state_publisher.put(publication.state)
        if publication.suggestion is not None:
            self.suggestion_publisher.put(publication.suggestion)


def _is_key_chunk(name: str) -> bool:
    return bool(name) and not any(mark in name for mark in "/*$?#")
