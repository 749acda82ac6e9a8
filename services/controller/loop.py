"""The control step of the ``controller`` service, without the bus.

A :class:`ControlLoop` owns the :class:`~tandem.controller.commander.Commander` and the
dual-arm hierarchy. Each step takes the newest joint state (with its arrival time), the
newest object list, the newest pose of the person's hand (with its arrival time), the
commands that came since the last step and the time, and returns the feedback to publish and
one :class:`~tandem.messages.JointCommand` (or none).

The time is given, never read: ``now`` and every arrival time are seconds on one monotonic
clock (the wall clock in the service, a simulated one in tests).

Staleness rules:

- A joint state older than :data:`STALE_AFTER_S` is stale: zero velocity is commanded and
  the running actions fail. Commands that arrive meanwhile wait for a fresh state for up to
  :data:`STALE_WAIT_S` (or their timeout, if shorter), then are rejected.
- A hand pose older than :data:`HAND_STALE_AFTER_S` is no hand pose: a handover waits at
  its last target for a fresh one.
- Speed and separation monitoring: while the hand pose is fresh, the robot's approach to
  the person is limited (:class:`~tandem.controller.separation_task.SeparationTask`, the
  pose's age counted in the reaction time). Once a person has been seen, a stale pose is a
  protective stop: zero velocity until a fresh pose comes. A cell where no pose has come
  since the controller started has no tracked person (a fenced cell): nothing limits the
  robot for a person, unless ``require_person`` is set, and then it is stopped until one.
- A message of a :class:`StampedStream` whose stamp goes back while the stream is fresh is
  dropped (a replay or a foreign publisher); once the stream went stale, any stamp starts a
  new one (a restarted backend starts again at 0).
- A step that raises fails the running actions and commands nothing; the next step goes on.

Each step's cascade is solved for the time since the previous step (at least the control
period, at most :data:`LATEST_STEP_PERIODS` of them): a loop that runs late, on a loaded
machine, still brakes and accelerates at its limits per second, not per step.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, NamedTuple, TypeVar

import numpy as np

from tandem.messages import HumanHand, JointCommand, JointState, RobotCommand, WorldObjects

from .cell import Cell
from .commander import Commander, Report, Snapshot
from .dual_arm import DualArmController
from .errors import CellError
from .model import RobotModel
from .person import PersonTracker
from .reach_worker import InlineReach, ReachWorker
from .solver import QPSolver

__all__ = [
    "HAND_STALE_AFTER_S",
    "LATEST_STEP_PERIODS",
    "NO_JOINT_STATE",
    "OBJECTS_STALE_AFTER_S",
    "STALE_AFTER_S",
    "STALE_WAIT_S",
    "Arrival",
    "ControlLoop",
    "ControlStats",
    "ControlStep",
    "StampedStream",
]

log = logging.getLogger("tandem.controller")

STALE_AFTER_S = 0.050
"""Joint state older than this [s since arrival] is stale: the controller stops."""
OBJECTS_STALE_AFTER_S = 0.5
"""An object list stream is new after this long without one [s] (30 Hz nominal)."""
HAND_STALE_AFTER_S = 0.2
"""A hand pose older than this [s since arrival] is no hand pose (50 Hz nominal)."""
STALE_WAIT_S = 1.0
"""A command that arrives while the joint state is stale waits this long for a fresh one [s]."""
LATEST_STEP_PERIODS = 5
"""A step is solved for at most this many control periods of elapsed time (a longer gap, a
stall, counts as this long)."""
NO_JOINT_STATE = "no joint state yet"
"""Why the controller is stale before the first joint state."""

M = TypeVar("M", JointState, WorldObjects, HumanHand)


class Arrival(NamedTuple, Generic[M]):
    """A message and when it arrived [s, monotonic]."""

    message: M
    arrived: float


class StampedStream(Generic[M]):
    """The newest message of a stream stamped in backend time, and when it arrived.

    Args:
        fresh_s: How long after the newest arrival the stream still counts as fresh [s];
            while it is, a stamp that goes back is dropped.
    """

    def __init__(self, fresh_s: float) -> None:
        self.fresh_s = fresh_s
        self.newest: Arrival[M] | None = None

    def offer(self, message: M, now: float) -> str | None:
        """Keeps ``message``, arrived at ``now`` [s], as the newest one; or returns why it was
        dropped (its stamp is older than the newest one of a still fresh stream)."""
        newest = self.newest
        if newest is not None and now - newest.arrived <= self.fresh_s:
            last = newest.message.stamp
            if message.stamp < last:
                return f"stamp: {message.stamp} s is older than the newest one, {last} s; dropped"
        self.newest = Arrival(message, now)
        return None


class ControlStep(NamedTuple):
    """What one control step gives to publish.

    Attributes:
        reports: Feedback on the commands, in order.
        stamp: Backend time of the joint state the step worked on [s] (0 before the first);
            the stamp of the feedback.
        command: The joint command to send; None when there is no joint state yet, it lacks
            a joint, or the step failed (the backend's deadman then holds the arms).
        bad_state: Why the joint state could not be used (a joint missing: the commands that
            came with it are rejected), if so.
        failure: Why the step failed (the running actions then fail), if it did.
    """

    reports: list[Report]
    stamp: float
    command: JointCommand | None
    bad_state: str | None = None
    failure: str | None = None


@dataclass
class ControlStats:
    """Counts of control steps: ``steps`` that commanded the cascade's velocities,
    ``stale_steps`` on a stale joint state, ``qp_failures`` where a level's QP failed,
    ``protective_stops`` halted for the person's stale pose."""

    steps: int = 0
    stale_steps: int = 0
    qp_failures: int = 0
    protective_stops: int = 0


class _Waiting(NamedTuple):
    command: RobotCommand
    arrived: float  # [s, monotonic]


class ControlLoop:
    """The controller's step: staleness, commands, the commander and the cascade.

    Args:
        cell: The backend's named poses, objects and table.
        solver: QP solver of the live cascade.
        period_s: Control period [s]: the step of every cascade solve.
        model: The controlled joints (Baxter's 14 arm joints by default).
        require_person: Stop the robot until a person's pose has come (a cell whose person
            must be tracked); otherwise a cell without one is taken as fenced.
        reach: Where the reach checks of new targets run: the service's
            :class:`~tandem.controller.reach_worker.ProcessReach` (off the control thread);
            by default :class:`~tandem.controller.reach_worker.InlineReach`, at once on the
            caller's thread (in-process simulations on simulated time).

    Raises:
        CellError: The backend does not offer a joint of ``model``.
    """

    def __init__(
        self,
        cell: Cell,
        solver: QPSolver,
        period_s: float,
        model: RobotModel | None = None,
        require_person: bool = False,
        reach: ReachWorker | None = None,
    ) -> None:
        self.model = model if model is not None else RobotModel()
        missing = [joint for joint in self.model.joints if joint not in cell.joints]
        if missing:
            raise CellError(f"the backend does not offer joints {missing}")
        self.cell = cell
        self.period_s = period_s
        self.controller = DualArmController(self.model, solver, cell.table_height)
        self.reach = reach if reach is not None else InlineReach()
        self.commander = Commander(self.controller, cell, self.reach)
        self.require_person = require_person
        self.person = PersonTracker()
        self.stats = ControlStats()
        self.stale = True
        self.stale_reason = NO_JOINT_STATE
        self._waiting: list[_Waiting] = []  # commands that came while the state was stale
        self._last_step_at: float | None = None  # [s, monotonic]

    @property
    def waiting(self) -> int:
        """Commands waiting for a fresh joint state."""
        return len(self._waiting)

    def separation(self) -> float | None:
        """The smallest separation beyond the protective distance of a robot at rest [m], as
        of the last step (negative: inside it), to the millimetre; None without a person."""
        nearest = self.controller.separation.nearest
        return None if nearest is None else round(nearest, 3)

    def close(self) -> None:
        """Ends the reach worker (a process, in the service)."""
        self.reach.close()

    def running(self) -> list[str]:
        """Ids of the commands being carried out, sorted."""
        return sorted({action.command.id for action in self.commander.running.values()})

    def step(
        self,
        now: float,
        state: Arrival[JointState] | None,
        objects: WorldObjects | None,
        commands: Sequence[RobotCommand] = (),
        hand: Arrival[HumanHand] | None = None,
    ) -> ControlStep:
        """One control step at ``now`` [s] on the newest joint state, object list and hand
        pose, with the commands that came since the last step. Never raises: a failure is
        reported in the result."""
        reports: list[Report] = []
        try:
            return self._step(now, state, objects, list(commands), reports, hand)
        except Exception as error:  # a failed step must not end the control loop
            log.exception("control step failed")
            reason = f"control step failed: {type(error).__name__}: {error}"
            reports += self.commander.fail_running(reason)
            stamp = state.message.stamp if state is not None else 0.0
            return ControlStep(reports, stamp, None, failure=reason)

    def _step(
        self,
        now: float,
        arrival: Arrival[JointState] | None,
        objects: WorldObjects | None,
        commands: list[RobotCommand],
        reports: list[Report],
        hand_arrival: Arrival[HumanHand] | None,
    ) -> ControlStep:
        """:meth:`step`, adding its feedback to ``reports`` as it goes."""
        if arrival is None or now - arrival.arrived > STALE_AFTER_S:
            return self._stale_step(arrival, now, commands, reports)
        state = arrival.message
        index = {name: i for i, name in enumerate(state.names)}
        try:
            q = np.array([state.positions[index[joint]] for joint in self.model.joints])
        except KeyError as error:
            missing = f"joint state lacks joint {error.args[0]}"
            reports += [Report(c.id, "failed", f"rejected: {missing}") for c in commands]
            return ControlStep(reports, state.stamp, None, bad_state=missing)
        if self.stale:
            self.stale = False
            self.commander.hold_all()
            log.info("joint state fresh again; %d waiting commands go ahead", len(self._waiting))
            commands = [waiting.command for waiting in self._waiting] + commands
            self._waiting = []
        hand_age = None if hand_arrival is None else now - hand_arrival.arrived
        fresh = hand_age is not None and hand_age <= HAND_STALE_AFTER_S
        hand = hand_arrival.message if fresh and hand_arrival is not None else None
        poses = {pose.name: pose for pose in objects.objects} if objects is not None else {}
        snapshot = Snapshot(q, state.grippers, poses, now, hand)
        reports += self.commander.step(snapshot, commands)
        self._watch_person(hand, hand_age)
        result = self.controller.step(q, self._step_time(now))
        if result.failed_level is not None:
            self.stats.qp_failures += 1
        self.stats.steps += 1
        command = JointCommand(
            stamp=state.stamp,
            names=self.model.joints,
            velocities=tuple(float(v) for v in result.velocity),
            grippers=dict(self.commander.closure),
        )
        return ControlStep(reports, state.stamp, command)

    def _step_time(self, now: float) -> float:
        """The time [s] this step's cascade is solved for: since the previous step, within
        one and :data:`LATEST_STEP_PERIODS` control periods."""
        last, self._last_step_at = self._last_step_at, now
        if last is None:
            return self.period_s
        return min(max(now - last, self.period_s), LATEST_STEP_PERIODS * self.period_s)

    def _watch_person(self, hand: HumanHand | None, age: float | None) -> None:
        """Speed and separation monitoring for this step: the person's fresh pose, or a
        protective stop (see the module's staleness rules)."""
        separation = self.controller.separation
        if hand is not None and age is not None:
            handing = {
                arm
                for arm, action in self.commander.running.items()
                if action.command.command == "handover"
            }
            try:
                separation.see(self.person.pose(hand), age, handing)
            except CellError as error:
                reason = f"protective stop: unusable pose of the person: {error}"
            else:
                reason = ""
        elif age is not None:
            reason = (
                f"protective stop: the person's pose is {age:.2f} s old"
                f" (limit {HAND_STALE_AFTER_S:.2f} s)"
            )
        else:
            separation.see(None)
            reason = "protective stop: no pose of the person yet" if self.require_person else ""
        if reason and not self.controller.halted:
            log.warning("%s: commanding zero velocity", reason)
        elif not reason and self.controller.halted:
            log.info("the person's pose is fresh again; moving on")
        if reason:
            self.stats.protective_stops += 1
        self.controller.halt(reason)

    def _stale_step(
        self,
        arrival: Arrival[JointState] | None,
        now: float,
        commands: list[RobotCommand],
        reports: list[Report],
    ) -> ControlStep:
        """No fresh joint state: zero velocity, fail what runs; new commands wait for a fresh
        state for :data:`STALE_WAIT_S` (or their timeout, if shorter), then fail."""
        self.stats.stale_steps += 1
        age = NO_JOINT_STATE if arrival is None else f"{(now - arrival.arrived) * 1e3:.0f} ms old"
        reason = f"joint state stale ({age}; limit {STALE_AFTER_S * 1e3:.0f} ms)"
        reports += self.commander.fail_running(reason)
        waiting = self._waiting + [_Waiting(command, now) for command in commands]
        self._waiting = []
        for entry in waiting:
            timeout = entry.command.timeout_s
            limit = STALE_WAIT_S if timeout is None else min(STALE_WAIT_S, timeout)
            if now - entry.arrived <= limit:
                self._waiting.append(entry)
                continue
            waited = f"waited {now - entry.arrived:.1f} s"
            reports.append(Report(entry.command.id, "failed", f"rejected: {reason}, {waited}"))
        if not self.stale:
            log.warning("%s: commanding zero velocity", reason)
            self.stale_reason = reason
        self.stale = True
        self.controller.stopped()
        self._last_step_at = now  # zero was commanded now
        if arrival is None:
            return ControlStep(reports, 0.0, None)
        zero = JointCommand(
            stamp=arrival.message.stamp,
            names=self.model.joints,
            velocities=(0.0,) * self.model.size,
            grippers=dict(self.commander.closure),
        )
        return ControlStep(reports, arrival.message.stamp, zero)
