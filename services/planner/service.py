"""``tandem run planner``: the cooperation planner on the bus.

An adapter: gestures from HAR, feedback from the controller, liveliness of the robot's
services and the tick go to one :class:`~.cooperation.Cooperation`, with the cell's time;
what it returns (robot commands, then the state and the suggestion) is published. The logic,
faults included, is described there. Each robot agent whose name can be a key chunk gets an
operator's query, ``planner/unblock/<agent>``, that lifts its blocks on the service thread;
``planner/pause``, ``planner/resume`` and ``planner/restart`` (the task over, from a journal
set aside) are the operator's too.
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

    def __init__(
        self,
        bus: Bus,
        cooperation: Cooperation,
        start_over: Callable[[], Cooperation],
        clock: Clock | None = None,
    ) -> None:
        """``start_over()`` closes the journal, sets it aside and returns a new run."""
        super().__init__(bus, clock)
        self.cooperation = cooperation
        self.start_over = start_over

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
        digest = task_digest(path)
        journal = Journal.open(journal_path, task.name, digest, arguments.fresh)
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

        def start_over() -> Cooperation:
            service.cooperation.journal.close()
            fresh = Journal.open(journal_path, task.name, digest, fresh=True)
            log.info("the task starts over; the journal was set aside")
            return Cooperation(task, fresh, time.time_ns() // 1000, clock=time.perf_counter)

        service = cls(bus, cooperation, start_over, clock)
        return service

    def setup(self) -> None:
        self.state_publisher = self.bus.publisher(TOPICS.planner_state)
        self.suggestion_publisher = self.bus.publisher(TOPICS.suggestion)
        self.command_publisher = self.bus.publisher(TOPICS.robot_command)
        self.bus.queryable(TOPICS.planner_state_query, lambda: self.cooperation.state_message)
        for agent in self.cooperation.task.agents.values():
            if agent.kind == AgentKind.ROBOT and _is_key_chunk(agent.name):
                self.bus.queryable(
                    TOPICS.planner_unblock,
                    self._operator_answer(self.on_unblock, agent.name),
                    agent=agent.name,
                )
        self.bus.queryable(TOPICS.planner_pause, self._operator_answer(self.on_pause))
        self.bus.queryable(TOPICS.planner_resume, self._operator_answer(self.on_resume))
        self.bus.queryable(TOPICS.planner_restart, self._operator_answer(self.on_restart))
        self.on(TOPICS.gesture, self.on_gesture)
        self.on(TOPICS.robot_feedback, self.on_feedback)
        self.on_liveliness(self.on_alive)
        self._publish(self.cooperation.begin(self.clock.now()))

    def _operator_answer(
        self, handler: Callable[[str, str], None], argument: str = ""
    ) -> Callable[[], PlannerState]:
        """The answer to an operator's query: it queues ``handler(argument, key)`` for the
        service thread and replies with the state as it is."""

        def answer() -> PlannerState:
            self._inbox.put((handler, argument, "operator"))  # the service thread
            return self.cooperation.state_message

        return answer

    def on_unblock(self, agent: str, key: str) -> None:
        self._publish(self.cooperation.on_unblock(agent, self.clock.now()))

    def on_pause(self, _: str, key: str) -> None:
        self._publish(self.cooperation.on_pause(self.clock.now()))

    def on_resume(self, _: str, key: str) -> None:
        self._publish(self.cooperation.on_resume(self.clock.now()))

    def on_restart(self, _: str, key: str) -> None:
        stops = self.cooperation.stops_in_flight()
        self.cooperation = self.start_over()
        begun = self.cooperation.begin(self.clock.now())
        self._publish(begun._replace(commands=stops + begun.commands))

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
