"""``tandem run planner``: the cooperation planner on the bus.

Gestures from HAR become human events, feedback from the controller robot events; every one
that is accepted is journaled before it is applied. After each change the planner publishes
its state and its suggestion for the human, dispatches the robot actions the plan asks for as
controller commands (journaled first, too), and stops those that a change of context made
unnecessary.

Faults: the planner watches the liveliness of the robot's services (:data:`ROBOT_SERVICES`).
While one it has seen alive is gone it is paused: it sends no robot command (stops aside),
and every command in flight counts as unacknowledged. When all are back it sends those again
under their ids (a controller that knows an id reports its latest status, a restarted one
starts it) and goes on. A failed robot step is offered again only after
:data:`RETRY_DELAY_S`, longer than the liveliness lease, so that a frozen backend is noticed
before the retry goes out; a step that failed because the robot's state was unavailable
(:data:`UNAVAILABLE`) is withdrawn rather than failed, so it uses up no retry.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

from tandem.bus import Bus
from tandem.messages import (
    TOPICS,
    Gesture,
    PlannerState,
    RobotCommand,
    RobotFeedback,
    Suggestion,
)
from tandem.messages import NextAction as NextActionMessage
from tandem.service import Health, Service
from tandem.services import DEFAULT_TASK

from .journal import Journal, JournalError, Record, task_digest
from .planner import Event, NextAction, Outcome, Planner, Result
from .shipped import find_task
from .task import AgentKind, Task, TaskError, load_task

log = logging.getLogger("tandem.planner")

ARMS = ("left", "right", "both")


RESEND_S = 1.0
"""A command no controller acknowledged is sent again after this long [s] (ids make it safe)."""

RETRY_DELAY_S = 1.5
"""After a robot step failed, no robot command is dispatched for this long [s]."""

ROBOT_SERVICES = ("sim", "controller")
"""Liveliness names of the services without which robot commands are pointless."""

UNAVAILABLE = "joint state stale"
"""A failure whose reason says this was the robot's state missing, not the action failing:
the action is withdrawn and offered again, without using up a retry."""


@dataclass
class Dispatched:
    """A robot command sent and not finished yet; ``sent_at`` is a monotonic time [s]."""

    action: NextAction
    command: RobotCommand
    status: str = "sent"
    sent_at: float = 0.0


class PlannerService(Service):
    """Follows the human through the task and tells the robot what to do next."""

    name = "planner"

    def __init__(self, bus: Bus, task: Task, journal: Journal) -> None:
        super().__init__(bus)
        self.task = task
        self.journal = journal
        self.planner = Planner(task)
        self.human = _human_agents(task)
        self.dispatched: dict[str, Dispatched] = {}
        self.pending_stops: list[RobotCommand] = []
        self.last_gesture_seq: dict[str, int] = {}
        self.ignored_gestures = 0
        # microseconds since the epoch: a restarted planner's states follow its predecessor's
        self.state_seq = time.time_ns() // 1000
        self.alive: set[str] = set()
        self.seen: set[str] = set()  # robot services seen alive since the start
        self.pauses = 0
        self._retry_at = 0.0  # monotonic time before which nothing is dispatched [s]
        self._deferred = False  # a dispatch was held back (paused or retry delay)
        self._state_message = self._state_now()
        self._replay(journal.records)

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
    def create(cls, bus: Bus, arguments: argparse.Namespace) -> PlannerService:
        path = find_task(arguments.task)
        try:
            task = load_task(path)
        except TaskError as error:
            raise ValueError(str(error)) from None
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
        return cls(bus, task, journal)

    # --- bus ------------------------------------------------------------------------------

    def setup(self) -> None:
        self.state_publisher = self.bus.publisher(TOPICS.planner_state)
        self.suggestion_publisher = self.bus.publisher(TOPICS.suggestion)
        self.command_publisher = self.bus.publisher(TOPICS.robot_command)
        self.bus.queryable(TOPICS.planner_state_query, lambda: self._state_message)
        self.on(TOPICS.gesture, self.on_gesture)
        self.on(TOPICS.robot_feedback, self.on_feedback)
        self.on_liveliness(self.on_alive)
        self._after_change()

    def tick(self) -> None:
        """Sends again the commands no controller acknowledged: they were sent before it was
        up, the previous run died between journaling and sending them, or the controller or
        the backend went away meanwhile. Command ids are unique, so a controller that has one
        already only reports it again. Dispatches what was held back, once it may."""
        if self.paused:
            return
        now = time.monotonic()
        for dispatched in self.dispatched.values():
            if dispatched.status == "sent" and now - dispatched.sent_at > RESEND_S:
                self._send(dispatched)
        if self._deferred and now >= self._retry_at:
            self._after_change()

    @property
    def missing(self) -> list[str]:
        """Robot services seen alive earlier and not alive now."""
        return sorted(self.seen - self.alive)

    @property
    def paused(self) -> bool:
        """Whether robot commands are held back (a robot service is missing)."""
        return bool(self.missing)

    def on_alive(self, alive: bool, name: str) -> None:
        """A liveliness token appeared or vanished: pauses or resumes the robot's part."""
        if name not in ROBOT_SERVICES:
            return
        was_paused = self.paused
        if alive:
            self.alive.add(name)
            self.seen.add(name)
        else:
            self.alive.discard(name)
        if self.paused and not was_paused:
            self.pauses += 1
            for dispatched in self.dispatched.values():
                dispatched.status = "sent"  # to be sent again: it may be lost with the peer
            log.warning(
                "paused: %s not alive; %d commands in flight",
                ", ".join(self.missing),
                len(self.dispatched),
            )
        elif was_paused and not self.paused:
            log.info("resumed: %s alive again", ", ".join(ROBOT_SERVICES))
            for dispatched in self.dispatched.values():
                self._send(dispatched)
            self._after_change()

    def health(self) -> Health:
        state = self._state_message
        return {
            "task": self.task.name,
            "mode": state.mode,
            "solved": state.solved,
            "remaining_cost": state.remaining_cost,
            "journal": str(self.journal.path),
            "journal_records": float(len(self.journal.records)),
            "ignored_gestures": float(self.ignored_gestures),
            "commands_in_flight": float(len(self.dispatched)),
            "paused": self.paused,
            "paused_for": ",".join(self.missing),
            "pauses": float(self.pauses),
        }

    # --- inputs ---------------------------------------------------------------------------

    def on_gesture(self, gesture: Gesture, key: str) -> None:
        """A recognised gesture: a human event, unless no action of the task uses its label."""
        stream = f"{gesture.source}/{gesture.wearer}"
        if gesture.seq <= self.last_gesture_seq.get(stream, -1):
            log.info("gesture %s seq %d from %s seen already", gesture.label, gesture.seq, stream)
            return
        if not any(meaning.gesture == gesture.label for meaning in self.task.actions.values()):
            self.ignored_gestures += 1
            log.info("gesture %s is used by no action of %s", gesture.label, self.task.name)
            return
        data = {
            "label": gesture.label,
            "agent": self.human.get(gesture.wearer, self.human[""]),
            "stream": stream,
            "gesture_seq": gesture.seq,
        }
        self._apply(self.journal.append("gesture", data))
        self._after_change()

    def on_feedback(self, feedback: RobotFeedback, key: str) -> None:
        """Progress of a robot command; only the end of a command changes the task."""
        dispatched = self.dispatched.get(feedback.id)
        if dispatched is None:
            return  # not ours, or finished already (a cancelled command reporting)
        if feedback.status in ("accepted", "running"):
            dispatched.status = feedback.status
            return
        data: dict[str, object] = {
            "id": feedback.id,
            "status": feedback.status,
            "reason": feedback.reason,
        }
        if feedback.status == "failed":
            self._retry_at = time.monotonic() + RETRY_DELAY_S
            if UNAVAILABLE in feedback.reason:
                data["withdrawn"] = True
        self._apply(self.journal.append("feedback", data))
        self._after_change()

    # --- the journal is the only way events reach the planner ------------------------------

    def _replay(self, records: list[Record]) -> None:
        for record in records:
            self._apply(record)
        if records:
            log.info(
                "resumed after %d records: mode %s, %d commands in flight",
                len(records),
                self.planner.mode,
                len(self.dispatched),
            )

    def _apply(self, record: Record) -> None:
        """Applies one journaled record to the planner and the command book-keeping."""
        data = record.data
        try:
            if record.kind == "gesture":
                self.last_gesture_seq[data["stream"]] = data["gesture_seq"]
                outcome = self.planner.apply(Event(data["agent"], data["label"]))
                self._log(f"{data['agent']}: {data['label']}", outcome)
                self._cancel(outcome)
            elif record.kind == "dispatch":
                action = NextAction(data["agent"], data["action"], data["hyperarc"])
                self.planner.start(action)
                self.dispatched[data["id"]] = Dispatched(
                    action, RobotCommand.from_dict(data["command"])
                )
            elif record.kind == "feedback":
                dispatched = self.dispatched.pop(data["id"])
                action = dispatched.action
                event = Event(action.agent, action.action, action.hyperarc)
                if data["status"] == "succeeded":
                    outcome = self.planner.apply(event)
                elif data.get("withdrawn"):
                    outcome = self.planner.withdraw(event, data["reason"])
                else:
                    outcome = self.planner.fail(event, f"{data['status']}: {data['reason']}")
                self._log(f"{action.agent}: {action.action} {data['status']}", outcome)
                self._cancel(outcome)
            else:  # cancel: the stop was sent
                self.pending_stops = [c for c in self.pending_stops if c.id != data["id"]]
        except (KeyError, TypeError, ValueError) as error:
            raise JournalError(
                f"{self.journal.path}: record {record.seq} ({record.kind}) does not fit the task: "
                f"{type(error).__name__}: {error}"
            ) from error

    def _cancel(self, outcome: Outcome) -> None:
        """Journals the withdrawal of robot commands the new context no longer needs."""
        for action in outcome.cancelled:
            for command_id, dispatched in list(self.dispatched.items()):
                if dispatched.action == action:
                    self.dispatched.pop(command_id)
                    self.pending_stops.append(dispatched.command)

    # --- outputs --------------------------------------------------------------------------

    def _after_change(self) -> None:
        """Stops withdrawn commands, dispatches what the plan asks of the robot, publishes."""
        while self.pending_stops:
            command = self.pending_stops.pop(0)
            self.journal.append("cancel", {"id": command.id})
            self.command_publisher.put(
                RobotCommand(id=f"{command.id}-stop", command="stop", arm=command.arm)
            )
            log.info("stopped %s (%s): the human changed the context", command.id, command.command)
        self._deferred = self.paused or time.monotonic() < self._retry_at
        busy = {dispatched.action.agent for dispatched in self.dispatched.values()}
        for action in () if self._deferred else self.planner.next_actions():
            if self.task.kind(action.agent) != AgentKind.ROBOT or action.agent in busy:
                continue
            command = self._command_for(action)
            if command is None:
                continue
            record = self.journal.append(
                "dispatch",
                {
                    "id": command.id,
                    "agent": action.agent,
                    "action": action.action,
                    "hyperarc": action.hyperarc,
                    "command": command.to_dict(),
                },
            )
            self._apply(record)
            busy.add(action.agent)
            self._send(self.dispatched[command.id])
            log.info(
                "robot: %s by %s on %s -> %s",
                action.action,
                action.agent,
                action.hyperarc,
                command.command,
            )
        self._publish_state()

    def _send(self, dispatched: Dispatched) -> None:
        dispatched.sent_at = time.monotonic()
        self.command_publisher.put(dispatched.command)

    def _command_for(self, action: NextAction) -> RobotCommand | None:
        command = self.task.command(action.agent, action.action)
        if command is None:
            log.error(
                "%s has no controller command in %s's vocabulary", action.action, self.task.name
            )
            return None
        parameters = command.parameters
        arm = str(parameters.get("arm", "both"))
        if arm not in ARMS:
            log.error("agent %s: arm %r is not one of %s", action.agent, arm, ARMS)
            return None
        return RobotCommand(
            id=f"{self.task.name}-{self.journal.next_seq}",
            command=command.name,  # type: ignore[arg-type]  (checked by encode)
            arm=arm,  # type: ignore[arg-type]
            object=_optional_text(parameters.get("object")),
            pose=_optional_text(parameters.get("pose")),
        )

    def _state_now(self) -> PlannerState:
        state = self.planner.state()
        return PlannerState(
            task=state.task,
            seq=self.state_seq,
            solved=state.solved,
            mode=state.mode.value,  # type: ignore[arg-type]
            remaining_cost=-1.0 if state.remaining_cost is None else state.remaining_cost,
            plan=state.plan,
            next=tuple(NextActionMessage(*action) for action in state.next),
            hypotheses=state.hypotheses,
            nodes=state.nodes,
            hyperarcs=state.hyperarcs,
            reason=state.reason,
        )

    def _publish_state(self) -> None:
        self.state_seq += 1
        state = self._state_now()
        self._state_message = state
        self.state_publisher.put(state)
        human = tuple(
            action for action in state.next if self.task.kind(action.agent) == AgentKind.HUMAN
        )
        text = (
            "your turn: " + " or ".join(action.action for action in human)
            if human
            else ("task solved" if state.solved else "the robot is working")
        )
        self.suggestion_publisher.put(Suggestion(seq=self.state_seq, actions=human, text=text))

    def _log(self, what: str, outcome: Outcome) -> None:
        level = logging.WARNING if outcome.result == Result.REJECTED else logging.INFO
        log.log(
            level, "%s -> %s (%s); mode %s", what, outcome.result, outcome.reason, self.planner.mode
        )


def _human_agents(task: Task) -> dict[str, str]:
    """Wearer -> human agent (``wearer`` parameter of an agent); ``""`` -> the first human."""
    humans = [agent for agent in task.agents.values() if agent.kind == AgentKind.HUMAN]
    if not humans:
        raise ValueError(f"{task.source}: the task has no human agent to follow")
    mapping = {
        str(agent.parameters["wearer"]): agent.name
        for agent in humans
        if "wearer" in agent.parameters
    }
    mapping[""] = humans[0].name
    return mapping


def _optional_text(value: object) -> str | None:
    return None if value is None else str(value)
