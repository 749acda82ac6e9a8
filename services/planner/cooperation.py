"""The cooperation around the planner: journaled events in, robot commands and states out.

:class:`Cooperation` turns gestures (human events) and controller feedback (robot events)
into planner calls; every event it accepts is journaled (flushed and fsynced) before it is
applied, so replaying the journal rebuilds it exactly. After each change it dispatches the
robot actions the plan asks for as controller commands (journaled first, too), stops those
that a change of context made unnecessary, and builds the planner's state and the
suggestion for the human. It publishes nothing and never reads the clock: every input comes
with ``now``, a monotonic time [s], and returns a :class:`Publication`.

Faults: robot commands wait while a robot service (:data:`ROBOT_SERVICES`) seen alive is gone;
every command in flight then counts as unacknowledged and is sent again under its id when all
are back (a controller that knows an id reports its latest status, a restarted one starts
it). A command no controller acknowledged is sent again after :data:`RESEND_S`. A failed
robot step is offered again only after :data:`RETRY_DELAY_S`, longer than the liveliness
lease, so that a frozen backend is noticed before the retry goes out; a step that failed
because the robot's state was unavailable (:data:`UNAVAILABLE`), or that was pre-empted
(``cancelled``), is withdrawn rather than failed, so it uses up no retry.

An operator may pause the planner (:meth:`Cooperation.on_pause`): no robot command goes out
until :meth:`Cooperation.on_resume`; the pause is not journaled.

Null mode is a pause: after an out-of-context gesture, robot commands wait at most the
task's ``null_wait_s`` for an event that explains it, then go out. Gestures under the task's
``min_confidence`` are journaled and shown as uncertain, and change nothing else.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, NamedTuple, TypeGuard, get_args

from tandem.messages import (
    CommandName,
    Gesture,
    HandoverDirection,
    NextAction,
    PlannerState,
    RobotCommand,
    RobotFeedback,
    Suggestion,
)

from .errors import JournalError, PlannerError
from .graph import AgentKind, Task
from .journal import (
    CancelRecord,
    ClearRecord,
    DispatchRecord,
    FeedbackRecord,
    GestureRecord,
    Journal,
    Record,
)
from .planner import Event, Mode, Outcome, PlannedAction, Planner, Result

__all__ = [
    "RESEND_S",
    "RETRY_DELAY_S",
    "ROBOT_SERVICES",
    "UNAVAILABLE",
    "Cooperation",
    "Publication",
]

log = logging.getLogger("tandem.planner")

Arm = Literal["left", "right", "both"]

RESEND_S = 1.0
"""A command no controller acknowledged is sent again after this long [s] (ids make it safe)."""

RETRY_DELAY_S = 1.5
"""After a robot step failed, no robot command is dispatched for this long [s]."""

ROBOT_SERVICES = ("sim", "controller")
"""Liveliness names of the services without which robot commands are pointless."""

UNAVAILABLE = "joint state stale"
"""A failure whose reason says this was the robot's state missing, not the action failing:
the action is withdrawn and offered again, without using up a retry."""


class Publication(NamedTuple):
    """What an input asks to publish, in this order.

    Attributes:
        commands: Robot commands (stops, new dispatches, commands sent again).
        state: The planner's new state, when it changed.
        suggestion: The suggestion for the human that goes with it.
    """

    commands: tuple[RobotCommand, ...] = ()
    state: PlannerState | None = None
    suggestion: Suggestion | None = None


@dataclass
class _InFlight:
    """A robot command sent and not finished yet; ``sent_at`` is a monotonic time [s]."""

    action: PlannedAction
    command: RobotCommand
    status: str = "sent"
    sent_at: float = -math.inf


class Cooperation:
    """Follows the human through one task run and tells the robot what to do next.

    Args:
        task: The task.
        journal: Its open journal; its records are replayed here.
        first_state_seq: ``seq`` of the state before the first change (later states count
            up from it); the service gives microseconds since the epoch, so that a restarted
            planner's states follow its predecessor's.
        clock: Monotonic seconds that bound each replan by the task's budget (``None``: not
            bounded); the journal is replayed without a bound.

    Raises:
        PlannerError: The task has no human agent.
        JournalError: A record does not fit the task.
    """

    def __init__(
        self,
        task: Task,
        journal: Journal,
        first_state_seq: int,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.task = task
        self.journal = journal
        self.human = _human_agents(task)
        task.steps_by_label  # noqa: B018 (indexed now, not on the first event)
        self.planner = Planner(task)
        self.in_flight: dict[str, _InFlight] = {}
        self.pending_stops: list[RobotCommand] = []
        self.last_gesture_seq: dict[str, int] = {}
        self.ignored_gestures = 0
        self.state_seq = first_state_seq
        self.alive: set[str] = set()
        self.seen: set[str] = set()  # robot services seen alive since the start
        self.pauses = 0
        self.operator_paused = False
        self.uncertain_gestures = 0
        self._retry_at = -math.inf  # monotonic time before which nothing is dispatched [s]
        self._null_until: float | None = None  # end of null mode's wait [s], once it began
        self._deferred = False  # a dispatch was held back (paused, retry delay, null mode)
        self._first_action_at: float | None = None  # monotonic [s]
        self._solved_at: float | None = None
        self._now = 0.0  # the latest time given [s]
        self._replay(journal.records)
        self.planner.clock = clock
        self.state_message = self._state_now()

    # --- state ------------------------------------------------------------------------------

    @property
    def missing(self) -> list[str]:
        """Robot services seen alive earlier and not alive now."""
        return sorted(self.seen - self.alive)

    @property
    def paused(self) -> bool:
        """Whether robot commands are held back because a robot service is missing."""
        return bool(self.missing)

    @property
    def held(self) -> bool:
        """Whether robot commands are held back: a robot service is missing, or an operator
        paused the planner."""
        return self.paused or self.operator_paused

    def health(self) -> dict[str, str | float | bool]:
        """The service's health figures."""
        state = self.state_message
        return {
            "task": self.task.name,
            "mode": state.mode,
            "solved": state.solved,
            "remaining_cost": state.remaining_cost,
            "journal": str(self.journal.path),
            "journal_records": float(len(self.journal.records)),
            "ignored_gestures": float(self.ignored_gestures),
            "uncertain_gestures": float(self.uncertain_gestures),
            "exact": state.exact,
            "commands_in_flight": float(len(self.in_flight)),
            "paused": self.paused,
            "paused_for": ",".join(self.missing),
            "operator_paused": self.operator_paused,
            "pauses": float(self.pauses),
        }

    # --- inputs -----------------------------------------------------------------------------

    def begin(self, now: float) -> Publication:
        """The first dispatches and the first state, once the outputs are ready."""
        return self._after_change(now)

    def tick(self, now: float) -> Publication:
        """Sends again the commands no controller acknowledged: they were sent before it was
        up, the previous run died between journaling and sending them, or the controller or
        the backend went away meanwhile. Command ids are unique, so a controller that has one
        already only reports it again. Dispatches what was held back, once it may."""
        if self.held:
            return Publication()
        dropped = self.planner.improve()
        if dropped is not None:
            log.info("replanned without a budget, off the event path")
            self._cancel(Outcome(Result.APPLIED, "replanned", dropped))
            self._deferred = True
        commands = [
            self._send(in_flight, now)
            for in_flight in self.in_flight.values()
            if in_flight.status == "sent" and now - in_flight.sent_at > RESEND_S
        ]
        if self._deferred and now >= self._hold_until():
            return self._after_change(now, commands)
        return Publication(tuple(commands))

    def on_alive(self, name: str, alive: bool, now: float) -> Publication:
        """A liveliness token appeared or vanished: pauses or resumes the robot's part."""
        if name not in ROBOT_SERVICES:
            return Publication()
        was_paused = self.paused
        if alive:
            self.alive.add(name)
            self.seen.add(name)
        else:
            self.alive.discard(name)
        if self.paused and not was_paused:
            self.pauses += 1
            for in_flight in self.in_flight.values():
                in_flight.status = "sent"  # to be sent again: it may be lost with the peer
            log.warning(
                "paused: %s not alive; %d commands in flight",
                ", ".join(self.missing),
                len(self.in_flight),
            )
        elif was_paused and not self.paused:
            log.info("resumed: %s alive again", ", ".join(ROBOT_SERVICES))
            resent = [self._send(in_flight, now) for in_flight in self.in_flight.values()]
            return self._after_change(now, resent)
        return Publication()

    def on_gesture(self, gesture: Gesture, now: float) -> Publication:
        """A recognised gesture: a human event, unless it was seen already or no action of
        the task uses its label."""
        stream = gesture.stream
        if gesture.seq <= self.last_gesture_seq.get(stream, -1):
            log.info("gesture %s seq %d from %s seen already", gesture.label, gesture.seq, stream)
            return Publication()
        if not any(meaning.gesture == gesture.label for meaning in self.task.actions.values()):
            self.ignored_gestures += 1
            log.info("gesture %s is used by no action of %s", gesture.label, self.task.name)
            return Publication()
        agent = self.human.get(gesture.wearer, self.human[""])
        record = GestureRecord(
            self.journal.next_seq, gesture.label, agent, stream, gesture.seq, gesture.confidence
        )
        if self._first_action_at is None:
            self._first_action_at = now
        if self._apply(self.journal.append(record)) == Result.OUT_OF_CONTEXT:
            self._null_until = now + self.task.settings.null_wait_s  # each one waits anew
        return self._after_change(now)

    def on_unblock(self, agent: str, now: float) -> Publication:
        """An operator lifts the blocks of ``agent`` (``""``: of every agent)."""
        if agent and agent not in self.task.agents:
            log.warning("unblock: unknown agent %r", agent)
            return Publication()
        self._apply(self.journal.append(ClearRecord(self.journal.next_seq, agent)))
        return self._after_change(now)

    def on_pause(self, now: float) -> Publication:
        """An operator pauses the planner: no robot command goes out (none is sent again)
        until :meth:`on_resume`; what is in flight is not stopped here."""
        if self.operator_paused:
            return Publication()
        self.operator_paused = True
        log.warning("paused by an operator; %d commands in flight", len(self.in_flight))
        return self._after_change(now)

    def on_resume(self, now: float) -> Publication:
        """An operator resumes the planner: what was held back goes out."""
        if not self.operator_paused:
            return Publication()
        self.operator_paused = False
        log.info("resumed by an operator")
        return self._after_change(now)

    def stops_in_flight(self) -> tuple[RobotCommand, ...]:
        """A stop for each command in flight, for a run that is set aside (the task starts
        over); nothing is journaled."""
        return tuple(
            RobotCommand(id=f"{f.command.id}-stop", command="stop", arm=f.command.arm)
            for f in self.in_flight.values()
        )

    def on_feedback(self, feedback: RobotFeedback, now: float) -> Publication:
        """Progress of a robot command; only the end of a command changes the task."""
        in_flight = self.in_flight.get(feedback.id)
        if in_flight is None:
            return Publication()  # not ours, or finished already (a cancelled command reporting)
        if feedback.status == "accepted" or feedback.status == "running":
            in_flight.status = feedback.status
            return Publication()
        withdrawn = feedback.status == "cancelled"
        if feedback.status == "failed":
            self._retry_at = now + RETRY_DELAY_S
            withdrawn = UNAVAILABLE in feedback.reason
        record = FeedbackRecord(
            self.journal.next_seq, feedback.id, feedback.status, feedback.reason, withdrawn
        )
        self._apply(self.journal.append(record))
        return self._after_change(now)

    # --- the journal is the only way events reach the planner -------------------------------

    def _replay(self, records: list[Record]) -> None:
        for record in records:
            self._apply(record)
        if records:
            log.info(
                "resumed after %d records: mode %s, %d commands in flight",
                len(records),
                self.planner.mode,
                len(self.in_flight),
            )

    def _apply(self, record: Record) -> Result | None:
        """Applies one journaled record to the planner and the command book-keeping; returns
        what a gesture did."""
        if isinstance(record, GestureRecord):
            self.last_gesture_seq[record.stream] = record.gesture_seq
            event = Event(record.agent, record.label)
            if record.confidence < self.task.settings.min_confidence:
                self.uncertain_gestures += 1
                outcome = self.planner.uncertain(event, record.confidence)
            else:
                outcome = self.planner.apply(event)
            self._log(f"{record.agent}: {record.label}", outcome)
            self._cancel(outcome)
            return outcome.result
        if isinstance(record, ClearRecord):
            outcome = self.planner.clear(record.agent or None)
            self._log(f"operator: unblock {record.agent or 'every agent'}", outcome)
            self._cancel(outcome)
        elif isinstance(record, DispatchRecord):
            action = PlannedAction(record.agent, record.action, record.hyperarc)
            self.planner.start(action)
            self.in_flight[record.id] = _InFlight(action, record.command)
        elif isinstance(record, FeedbackRecord):
            in_flight = self.in_flight.pop(record.id, None)
            if in_flight is None:
                raise JournalError(
                    f"{self.journal.path}: record {record.seq} (feedback) does not fit the "
                    f"task: no command {record.id!r} is in flight"
                )
            action = in_flight.action
            event = Event(action.agent, action.action, action.hyperarc)
            if record.status == "succeeded":
                outcome = self.planner.apply(event)
            elif record.withdrawn or record.status == "cancelled":
                outcome = self.planner.withdraw(event, record.reason)
            else:
                outcome = self.planner.fail(event, f"{record.status}: {record.reason}")
            self._log(f"{action.agent}: {action.action} {record.status}", outcome)
            self._cancel(outcome)
        else:  # the stop was sent
            self.pending_stops = [c for c in self.pending_stops if c.id != record.id]
        return None

    def _cancel(self, outcome: Outcome) -> None:
        """Books the withdrawal of robot commands the new context no longer needs."""
        for action in outcome.cancelled:
            for command_id, in_flight in list(self.in_flight.items()):
                if in_flight.action == action:
                    self.in_flight.pop(command_id)
                    self.pending_stops.append(in_flight.command)

    # --- outputs ----------------------------------------------------------------------------

    def _after_change(self, now: float, commands: list[RobotCommand] | None = None) -> Publication:
        """Stops withdrawn commands, dispatches what the plan asks of the robot, and builds
        the new state; ``commands`` go out first."""
        commands = [] if commands is None else commands
        stopped_arms: list[str] = []
        while self.pending_stops:
            stopped = self.pending_stops.pop(0)
            self.journal.append(CancelRecord(self.journal.next_seq, stopped.id))
            commands.append(RobotCommand(id=f"{stopped.id}-stop", command="stop", arm=stopped.arm))
            log.info("stopped %s (%s): the human changed the context", stopped.id, stopped.command)
            stopped_arms.append(stopped.arm)
        self._now = now
        if self.planner.mode != Mode.NULL:
            self._null_until = None
        elif self._null_until is None:  # null mode replayed from the journal: wait from now
            self._null_until = now + self.task.settings.null_wait_s
        self._deferred = False
        busy = {in_flight.action.agent for in_flight in self.in_flight.values()}
        for action in self.planner.next_actions():
            if (
                self.task.kind(action.agent) != AgentKind.ROBOT
                or action.started
                or action.agent in busy
            ):
                continue
            if self.held or now < self._hold_until():
                self._deferred = True
                break
            command = self._command_for(action)
            if command is None:
                continue
            record = DispatchRecord(
                self.journal.next_seq,
                command.id,
                action.agent,
                action.action,
                action.hyperarc,
                command,
            )
            self._apply(self.journal.append(record))
            if self._first_action_at is None:
                self._first_action_at = now
            busy.add(action.agent)
            commands.append(self._send(self.in_flight[command.id], now))
            log.info(
                "robot: %s by %s on %s -> %s",
                action.action,
                action.agent,
                action.hyperarc,
                command.command,
            )
        self.state_seq += 1
        state = self.state_message = self._state_now()
        return Publication(tuple(commands), state, self._suggestion(state, stopped_arms))

    def _hold_until(self) -> float:
        """Monotonic time [s] before which no robot command goes out."""
        return max(self._retry_at, -math.inf if self._null_until is None else self._null_until)

    def _suggestion(self, state: PlannerState, stopped_arms: list[str]) -> Suggestion:
        """What the person is told: in null mode what was not expected and what is; while
        ambiguous, the cheapest choice first; the arms stopped because of their choice."""
        human = tuple(
            action for action in state.next if self.task.kind(action.agent) == AgentKind.HUMAN
        )
        expected = " or ".join(dict.fromkeys(action.action for action in human))
        unexpected = self.planner.unexpected
        if state.solved:
            text = "task solved"
        elif state.mode == "stuck":
            text = f"stuck: {state.reason}"
        elif unexpected:
            text = f"not expected: {unexpected.split(' was not expected')[0]}; " + (
                f"expected: {expected}" if human else "the robot goes on with its part"
            )
        elif human and state.mode == "ambiguous":
            text = f"your turn: {expected} (cheapest: {human[0].action})"
        elif human:
            text = f"your turn: {expected}"
        else:
            text = "the robot is working"
        if stopped_arms:
            arms = ", ".join(dict.fromkeys(stopped_arms))
            text = f"the robot stopped ({arms}), holding what it holds; {text}"
        return Suggestion(seq=self.state_seq, actions=human, text=text, unexpected=unexpected)

    def _send(self, in_flight: _InFlight, now: float) -> RobotCommand:
        in_flight.sent_at = now
        return in_flight.command

    def _command_for(self, action: PlannedAction) -> RobotCommand | None:
        """The controller command for a robot action, or ``None`` (logged) when the task's
        vocabulary gives none the controller knows."""
        command = self.task.command(action.agent, action.action)
        if command is None:
            log.error(
                "%s has no controller command in %s's vocabulary", action.action, self.task.name
            )
            return None
        if not _is_command_name(command.name):
            log.error(
                "action %s: command %r is not one of %s",
                action.action,
                command.name,
                get_args(CommandName),
            )
            return None
        parameters = command.parameters
        arm = str(parameters.get("arm", "both"))
        if not _is_arm(arm):
            log.error("agent %s: arm %r is not one of %s", action.agent, arm, get_args(Arm))
            return None
        direction = str(parameters.get("direction", "to_human"))
        if not _is_direction(direction):
            log.error(
                "action %s: direction %r is not one of %s",
                action.action,
                direction,
                get_args(HandoverDirection),
            )
            return None
        run = f"{self.journal.run}-" if self.journal.run else ""
        return RobotCommand(
            id=f"{self.task.name}-{run}{self.journal.next_seq}",
            command=command.name,
            arm=arm,
            object=_optional_text(parameters.get("object")),
            pose=_optional_text(parameters.get("pose")),
            direction=direction,
        )

    def _state_now(self) -> PlannerState:
        snapshot = self.planner.state()
        if snapshot.solved and self._solved_at is None:
            self._solved_at = self._now
        wait = 0.0 if self._null_until is None else max(0.0, self._null_until - self._now)
        end = self._now if self._solved_at is None else self._solved_at
        started = self._first_action_at
        return PlannerState(
            task=snapshot.task,
            seq=self.state_seq,
            solved=snapshot.solved,
            mode=snapshot.mode.value,
            remaining_cost=-1.0 if snapshot.remaining_cost is None else snapshot.remaining_cost,
            plan=snapshot.plan,
            next=tuple(
                NextAction(
                    action.agent,
                    action.action,
                    action.hyperarc,
                    wait if action.wait_s else 0.0,
                    action.started,
                )
                for action in snapshot.next
            ),
            hypotheses=snapshot.hypotheses,
            nodes=snapshot.nodes,
            hyperarcs=snapshot.hyperarcs,
            reason=snapshot.reason,
            exact=snapshot.exact,
            blocked=tuple(NextAction(*block[:3]) for block in snapshot.blocked),
            elapsed_s=0.0 if started is None else max(0.0, end - started),
            run=self.journal.run,
            paused=self.operator_paused,
            progress=snapshot.progress,
            gestures=dict(self.last_gesture_seq),
        )

    def _log(self, what: str, outcome: Outcome) -> None:
        level = logging.WARNING if outcome.result == Result.REJECTED else logging.INFO
        log.log(
            level, "%s -> %s (%s); mode %s", what, outcome.result, outcome.reason, self.planner.mode
        )


def _human_agents(task: Task) -> dict[str, str]:
    """Wearer -> human agent (``wearer`` parameter of an agent); ``""`` -> the first human."""
    humans = [agent for agent in task.agents.values() if agent.kind == AgentKind.HUMAN]
    if not humans:
        raise PlannerError(f"{task.source}: the task has no human agent to follow")
    mapping = {
        str(agent.parameters["wearer"]): agent.name
        for agent in humans
        if "wearer" in agent.parameters
    }
    mapping[""] = humans[0].name
    return mapping


def _is_command_name(name: str) -> TypeGuard[CommandName]:
    return name in get_args(CommandName)


def _is_arm(name: str) -> TypeGuard[Arm]:
    return name in get_args(Arm)


def _is_direction(name: str) -> TypeGuard[HandoverDirection]:
    return name in get_args(HandoverDirection)


def _optional_text(value: object) -> str | None:
    return None if value is None else str(value)
