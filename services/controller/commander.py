"""The paper's robot commands on top of the dual-arm hierarchy: validation, pre-emption,
phases and feedback.

A :class:`Commander` is driven by the control loop: every step it takes the new commands and
the measured state (:class:`Snapshot`), follows what each gripper holds, moves the actions
on, sets the targets of the :class:`~tandem.controller.dual_arm.DualArmController` and the
gripper set-points, and returns the feedback to publish. An arm with nothing to do holds the
gripper pose it had when its last action ended.

Outcomes rest on what the grippers sense (:class:`~tandem.messages.GripperState`): a grasp or
a hold is made when the gripper reports contact, missed when the fingers close fully without
it; a grasp of what the grippers already hold is made at once, without moving; a gripper
that loses contact no longer holds its object. ``world/objects`` (the simulation's stand-in
for perception) only says *where* objects are: grasp targets, the object in the person's
hand, and which object a gripper found in contact at start-up holds.
"""

from __future__ import annotations

import itertools
import logging
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from tandem.baxter import ARMS, GRIPPER_FRAMES, GRIPPERS
from tandem.messages import FeedbackStatus, GripperState, HumanHand, ObjectPose, RobotCommand

from .cell import Cell, se3_from_pose
from .dual_arm import DualArmController
from .errors import CellError, ControllerError, RobotCommandRejected
from .handover import DEFAULT_HANDOVER_LIMITS, Follower, HandoverLimits, offer_point, palm_position
from .pose_task import pose_error
from .reach import Reach
from .reach_worker import ReachAnswer, ReachCheck, ReachJob, ReachWorker

__all__ = [
    "CLOSED",
    "CLOSED_FULLY",
    "CONTACT_LOST_AFTER_S",
    "OPEN",
    "RELEASED",
    "Commander",
    "Report",
    "Snapshot",
    "Tolerances",
]

log = logging.getLogger("tandem.controller")

CLOSED = 1.0  # gripper closure set-points
OPEN = 0.0
GRASPED = 0.8  # at start-up, a gripper measured at least this closed is kept closed
CLOSED_FULLY = 0.95
"""Measured closure at which closing fingers that report no contact have missed the object
(once they stayed so for :data:`MISSED_AFTER_S`)."""
MISSED_AFTER_S = 0.1
"""How long closed fingers must report no contact to count as a missed grasp [s]: fingers
closing fast overshoot soft contacts for a moment before they settle on the object."""
RELEASED = 0.5
"""Measured closure below which a gripper counts as open."""
CONTACT_LOST_AFTER_S = 0.03
"""A held object is lost after the gripper reported no contact for this long [s] (a report
that flickers for a step or two loses nothing)."""
IDENTIFY_DISTANCE_M = 0.05
"""At start-up, a gripper in contact holds the object with a grasp point this close [m]."""
RETREAT_M = 0.10  # how far a gripper backs off along its approach axis after letting go
BRAKING_RAD_S = 1e-3  # a holding arm whose joints all move slower than this [rad/s] is at rest
SETTLE_S = 0.05
"""A braked arm keeps holding where the joint states say it is for this long after its
commanded velocity reached zero [s]: a state may be up to the loop's ``STALE_AFTER_S`` old,
and the hold is then anchored where the arm stopped, not short of it (which the pose task
would pull it back to)."""
APPROACH_M = 0.10  # person to robot: the pre-grasp point, this far back along the approach axis
HISTORY = 4096  # command ids remembered for re-sent commands
NO_HAND = "no fresh hand pose on world/human_hand"


class Report(NamedTuple):
    """Feedback to publish: ``status`` of command ``id``, and why."""

    id: str
    status: FeedbackStatus
    reason: str = ""


class Snapshot(NamedTuple):
    """The measured state one control step works on.

    Attributes:
        q: Joint positions of the model's joints [rad].
        grippers: Gripper name -> what it senses (a gripper missing here senses nothing: open,
            no contact).
        objects: Object name -> pose on ``world/objects`` (empty until the backend sends it).
        now: Wall clock [s, monotonic].
        hand: The person's hand, if a fresh one arrived (the loop's staleness rule).
    """

    q: np.ndarray
    grippers: Mapping[str, GripperState]
    objects: Mapping[str, ObjectPose]
    now: float
    hand: HumanHand | None = None


class Tolerances(NamedTuple):
    """When a motion counts as arrived.

    Attributes:
        position: Gripper position error [m].
        rotation: Gripper rotation error [rad].
        posture: Largest joint error of ``initialise`` [rad].
    """

    position: float = 3e-3
    rotation: float = 3e-2
    posture: float = 1e-2


DEFAULT_TOLERANCES = Tolerances()
NOTHING = GripperState(closure=0.0)


@dataclass
class _Action:
    """A command being carried out.

    ``follower``, ``rotation`` and ``offset`` belong to a handover: the followed point (the
    held object's origin, robot to person; the grasp point, person to robot), the gripper's
    orientation, and the held object's origin in the gripper frame; ``on_object``: person to
    robot, the followed point was on the object when last followed (the goal is computed
    only when a move is due). ``note`` says what the action waits for, for the timeout's
    reason.
    """

    command: RobotCommand
    arms: tuple[str, ...]
    deadline: float
    phase: str
    targets: dict[str, pin.SE3] = field(default_factory=dict)
    object: str | None = None
    follower: Follower | None = None
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    released_since: float | None = None
    missed_since: float | None = None
    on_object: bool = False
    note: str = ""
    checks: list[tuple[str, pin.SE3]] = field(default_factory=list)
    first: bool = False
    choose: Callable[[int | None], None] | None = None
    closures: dict[str, float] = field(default_factory=dict)
    checking: bool = False


@dataclass
class _Move:
    """A handover's move whose reach check is pending: ``point`` [m] proposed towards
    ``goal`` [m], the gripper's ``target``, in ``phase``."""

    action: _Action
    arm: str
    point: np.ndarray
    target: pin.SE3
    goal: np.ndarray
    phase: str


class Commander:
    """Carries out :class:`~tandem.messages.RobotCommand` messages.

    Args:
        controller: The dual-arm hierarchy (its model is updated by :meth:`step`).
        cell: Named poses, objects and table of the backend.
        reach: Where the reachability checks of new targets run (a worker: commands are
            accepted or rejected when their check is answered, at a later step).
        default_timeout_s: Time allowed to a command that gives none [s].
        tolerances: Arrival tolerances.
        handover: How handovers follow the person's hand.
    """

    def __init__(
        self,
        controller: DualArmController,
        cell: Cell,
        reach: ReachWorker,
        default_timeout_s: float = 30.0,
        tolerances: Tolerances = DEFAULT_TOLERANCES,
        handover: HandoverLimits = DEFAULT_HANDOVER_LIMITS,
    ) -> None:
        if not default_timeout_s > 0:
            raise ControllerError(f"default_timeout_s {default_timeout_s} must be > 0")
        box = zip(handover.box_lower, handover.box_upper, strict=True)
        if not all(lower < upper for lower, upper in box):
            raise ControllerError(
                f"handover box {handover.box_lower} to {handover.box_upper} is empty"
            )
        rates = (handover.update_period_s, handover.max_step_m, handover.deadband_m)
        if min(rates) <= 0 or handover.max_step_m < handover.deadband_m:
            raise ControllerError(
                f"handover limits: update_period_s, max_step_m and deadband_m must be > 0,"
                f" max_step_m >= deadband_m: {handover}"
            )
        self.controller = controller
        self.model = controller.model
        self.cell = cell
        self.reach = reach
        self.default_timeout_s = default_timeout_s
        self.tolerances = tolerances
        self.handover = handover
        self.running: dict[str, _Action] = {}  # arm -> action (one action may hold both)
        self.closure = {gripper: OPEN for gripper in GRIPPERS.values()}
        self.held: dict[str, str | None] = dict.fromkeys(ARMS)
        self.history: OrderedDict[str, Report] = OrderedDict()
        self._indices = {arm: self.model.arm_indices(arm) for arm in ARMS}
        self._no_contact_since: dict[str, float | None] = dict.fromkeys(ARMS)
        self._started = False
        self._braking: set[str] = set()  # holding arms not yet at rest
        self._at_rest_since: dict[str, float] = {}  # braking arms commanded to rest [s]
        self._tickets = itertools.count(1)
        self._pending: dict[int, _Action] = {}  # reach ticket -> command waiting for it
        self._moves: dict[int, _Move] = {}  # reach ticket -> handover move waiting for it
        self._now = 0.0  # the time of the current step [s, monotonic]

    # --- the control loop's entry points ---------------------------------------------------

    def step(self, snapshot: Snapshot, commands: list[RobotCommand]) -> list[Report]:
        """Takes ``commands``, advances the running actions; returns feedback to publish."""
        self.model.update(snapshot.q)
        self._now = snapshot.now
        if not self._started:  # first state: hold where the arms are, grippers as they are
            self._started = True
            for arm in ARMS:
                sensed = self._sensed(snapshot, arm)
                closed = sensed.contact or sensed.closure >= GRASPED
                self.closure[GRIPPERS[arm]] = CLOSED if closed else OPEN
                self._hold(arm)
        self._brake(snapshot.now)
        reports = self._follow_grippers(snapshot)
        for command in commands:
            if any(a.command.id == command.id for a in self._pending.values()):
                continue  # re-sent while its check is pending: answered when it is done
            reports += self._supersede(command)
            reports += self._submit(command, snapshot)
        reports += self._collect(snapshot)
        for action in {id(a): a for a in self.running.values()}.values():
            outcome = self._advance(action, snapshot)
            if outcome is not None:
                reports.append(self._finish(action, *outcome))
        return reports

    def fail_running(self, reason: str) -> list[Report]:
        """Fails every running action (stale joint state, ...); the arms then hold."""
        reports = [
            self._record(Report(action.command.id, "failed", f"rejected: {reason}"))
            for action in self._pending.values()
        ]
        self._pending.clear()
        for action in {id(a): a for a in self.running.values()}.values():
            reports.append(self._finish(action, "failed", reason))
        return reports

    @property
    def pending(self) -> list[str]:
        """Ids of the commands whose reach check is pending, in arrival order."""
        return [action.command.id for action in self._pending.values()]

    def hold_all(self) -> None:
        """Every arm holds its current gripper pose (after the state came back)."""
        for arm in ARMS:
            if arm not in self.running:
                self._hold(arm)

    # --- what the grippers hold ------------------------------------------------------------

    def _follow_grippers(self, snapshot: Snapshot) -> list[Report]:
        """Follows what each gripper holds from its contact: a held object whose contact is
        gone for :data:`CONTACT_LOST_AFTER_S` is lost (the action moving it fails); an idle
        gripper in contact with nothing known holds the nearest object (a restarted
        controller). The relative-pose task is on exactly while both hold one object."""
        reports = []
        for arm in ARMS:
            contact = self._sensed(snapshot, arm).contact
            held = self.held[arm]
            if held is None:
                self._no_contact_since[arm] = None
                if contact and arm not in self.running and snapshot.objects:
                    self.held[arm] = self._identify(arm, snapshot.objects)
                continue
            if contact:
                self._no_contact_since[arm] = None
                continue
            since = self._no_contact_since[arm]
            if since is None:
                self._no_contact_since[arm] = snapshot.now
                continue
            if snapshot.now - since < CONTACT_LOST_AFTER_S:
                continue
            self.held[arm] = None
            self._no_contact_since[arm] = None
            reason = f"the {arm} gripper lost contact with {held}"
            log.warning("%s", reason)
            action = self.running.get(arm)
            if action is not None:
                reports.append(self._finish(action, "failed", reason))
        self._update_shared()
        return reports

    def _identify(self, arm: str, objects: Mapping[str, ObjectPose]) -> str | None:
        """The object with a grasp point within :data:`IDENTIFY_DISTANCE_M` of ``arm``'s
        gripper frame, nearest first; None when there is none."""
        gripper = self.model.frame_pose(GRIPPER_FRAMES[arm]).translation
        best, nearest = None, IDENTIFY_DISTANCE_M
        for name, pose in objects.items():
            if name not in self.cell.grasp_points:
                continue
            try:
                point = self.cell.grasp(name, pose, gripper).target.translation
            except CellError:
                continue
            distance = float(np.linalg.norm(point - gripper))
            if distance <= nearest:
                best, nearest = name, distance
        if best is not None:
            log.info("the %s gripper is in contact with %s: holding it", arm, best)
        return best

    def _update_shared(self) -> None:
        shared = self._shared_object() is not None
        if shared != self.controller.holding_with_both:
            self.controller.hold_object(shared)

    @staticmethod
    def _sensed(snapshot: Snapshot, arm: str) -> GripperState:
        return snapshot.grippers.get(GRIPPERS[arm], NOTHING)

    # --- commands --------------------------------------------------------------------------

    def _submit(self, command: RobotCommand, snapshot: Snapshot) -> list[Report]:
        known = self.history.get(command.id)
        if known is not None:  # re-sent (the planner restarted): report, never start again
            return [known]
        arms = ARMS if command.arm == "both" else (command.arm,)
        if command.command == "stop":
            reports = self._cancel(arms, f"stopped by {command.id}")
            for arm in arms:
                self._hold(arm)
                self.controller.stop(arm)
            return [*reports, self._record(Report(command.id, "succeeded"))]
        try:
            action = self._plan(command, arms, snapshot)
        except (RobotCommandRejected, CellError) as error:
            return [self._record(Report(command.id, "failed", f"rejected: {error}"))]
        if not action.checks:
            return self._accept(action)
        ticket = next(self._tickets)
        self._pending[ticket] = action
        checks = tuple(
            ReachCheck(arm, target.homogeneous, snapshot.q[self._indices[arm]].copy())
            for arm, target in action.checks
        )
        self.reach.submit(ReachJob(ticket, checks, action.first, self.cell.table_height))
        return []

    def _accept(self, action: _Action) -> list[Report]:
        """Starts ``action``: pre-empts what runs on its arms, sets its targets."""
        command = action.command
        arms = ARMS if command.arm == "both" else (command.arm,)
        reports = self._cancel((*arms, *action.arms), f"pre-empted by {command.id}")
        for arm in action.arms:
            self.running[arm] = action
        self.closure.update(action.closures)
        self._apply_targets(action)
        reports.append(self._record(Report(command.id, "accepted")))
        reports.append(self._record(Report(command.id, "running")))
        return reports

    def _supersede(self, command: RobotCommand) -> list[Report]:
        """A new command (``stop`` too) cancels the commands pending on any of its arms."""
        arms = set(ARMS if command.arm == "both" else (command.arm,))
        reports = []
        for ticket, action in list(self._pending.items()):
            pending = action.command
            if arms & {*action.arms, *(ARMS if pending.arm == "both" else (pending.arm,))}:
                del self._pending[ticket]  # its answer is dropped when it comes
                reason = f"superseded by {command.id} before its reach check finished"
                reports.append(self._record(Report(pending.id, "cancelled", reason)))
        return reports

    def _collect(self, snapshot: Snapshot) -> list[Report]:
        """Answers of the reach worker: pending commands accepted or rejected, handover
        moves taken or refused; pending commands past their timeout rejected."""
        reports = []
        for answer in self.reach.poll():
            action = self._pending.pop(answer.ticket, None)
            if action is not None:
                reports += self._answered(action, answer)
                continue
            move = self._moves.pop(answer.ticket, None)
            if move is not None:
                self._moved(move, answer, snapshot)
        for ticket, action in list(self._pending.items()):
            if snapshot.now > action.deadline:
                del self._pending[ticket]
                timeout = action.command.timeout_s or self.default_timeout_s
                reason = f"rejected: the reach check did not finish within {timeout:g} s"
                reports.append(self._record(Report(action.command.id, "failed", reason)))
        return reports

    def _answered(self, action: _Action, answer: ReachAnswer) -> list[Report]:
        """Accepts or rejects a pending command on its reach check's answer."""
        command = action.command
        if answer.error:
            reason = f"rejected: reach check failed: {answer.error}"
            return [self._record(Report(command.id, "failed", reason))]
        reaches = answer.reaches
        if action.first:
            found = len(reaches) - 1 if reaches and reaches[-1].reachable else None
            if action.choose is not None:
                action.choose(found)
        elif len(reaches) < len(action.checks) or not reaches[-1].reachable:
            arm = action.checks[len(reaches) - 1][0]
            reason = f"rejected: {self._unreachable(arm, reaches[-1])}"
            return [self._record(Report(command.id, "failed", reason))]
        return self._accept(action)

    def _plan(self, command: RobotCommand, arms: tuple[str, ...], snapshot: Snapshot) -> _Action:
        """Validates ``command`` and builds its action; raises RobotCommandRejected or CellError."""
        timeout = command.timeout_s if command.timeout_s is not None else self.default_timeout_s
        action = _Action(command, arms, snapshot.now + timeout, phase="move")
        kind = command.command
        if kind == "initialise":
            return action
        if kind == "hold":
            return self._plan_hold(action)
        if kind == "position":
            action.arms, action.targets = self._position_targets(command, arms)
        elif kind == "grasp":
            self._plan_grasp(action, snapshot)
            if action.phase == "held":
                return action
        elif kind == "leave":
            action.phase = "open"
        elif kind == "handover":
            if len(arms) != 1:
                raise RobotCommandRejected("handover is done by one arm, not both")
            if command.direction == "to_human":
                self._plan_to_human(action, arms[0], snapshot)
            else:
                self._plan_from_human(action, arms[0], snapshot)
            return action
        action.checks = [*action.targets.items(), *self._follower_targets(action)]
        return action

    def _follower_targets(self, action: _Action) -> list[tuple[str, pin.SE3]]:
        """Where the arms of ``action`` without a target of their own go: they follow an arm
        with one through the relative pose of the object they share."""
        leader = next((arm for arm in action.arms if arm in action.targets), None)
        if leader is None:
            return []
        here = self.model.frame_pose(GRIPPER_FRAMES[leader])
        return [
            (arm, action.targets[leader] * here.actInv(self.model.frame_pose(GRIPPER_FRAMES[arm])))
            for arm in action.arms
            if arm not in action.targets
        ]

    def _plan_grasp(self, action: _Action, snapshot: Snapshot) -> None:
        """``grasp``: every named gripper must be empty or already hold the object (a
        gripper holding another object rejects it). A gripper that holds it is at its goal:
        it stays closed where it is. When every one does, the action is over at once (phase
        ``held``, succeeded "already held"); else it is carried out by the empty ones only,
        which approach the object with their fingers open (``both`` with one gripper on the
        object: the other grasps it too, the first keeps it). The named grippers get
        distinct grasp points (:meth:`~tandem.controller.cell.Cell.grasps`), each turned to
        the object's grasp axis."""
        name = action.command.object
        if name is None:
            raise RobotCommandRejected("grasp needs an object")
        self.cell.check_object(name)
        for arm in action.arms:
            held = self.held[arm]
            if held is not None and held != name:
                raise RobotCommandRejected(f"the {arm} gripper already holds {held}")
        action.object = name
        free = tuple(arm for arm in action.arms if self.held[arm] is None)
        for arm in action.arms:
            if arm not in free:
                action.closures[GRIPPERS[arm]] = CLOSED
        if not free:
            action.phase = "held"
            for arm in action.arms:
                action.targets[arm] = self.model.frame_pose(GRIPPER_FRAMES[arm])
            return
        pose = snapshot.objects.get(name)
        if pose is None:
            raise RobotCommandRejected(f"no pose of {name!r} from the backend yet")
        grippers = {arm: self.model.frame_pose(GRIPPER_FRAMES[arm]) for arm in action.arms}
        grasps = self.cell.grasps(name, pose, grippers)  # distinct points, holders' included
        action.arms = free
        for arm in free:  # the approach opens the fingers
            action.closures[GRIPPERS[arm]] = OPEN
            action.targets[arm] = grasps[arm].target

    def _plan_hold(self, action: _Action) -> _Action:
        """``hold``: close on the object; every arm's gripper must hold it or nothing."""
        name = action.command.object
        if name is not None:
            self.cell.check_object(name)
        for arm in action.arms:
            held = self.held[arm]
            if held is not None and name is not None and held != name:
                raise RobotCommandRejected(f"the {arm} gripper holds {held}, not {name}")
            name = name if name is not None else held
        action.object = name
        action.phase = "close"
        return action

    def _plan_to_human(self, action: _Action, arm: str, snapshot: Snapshot) -> None:
        """Robot to person: the arm must hold the object (contact); it is offered in front of
        the hand when a fresh one is known, else at the cell's ``handover`` pose (or where it
        is), the first of these the arm can reach; the gripper turned as in the ``handover``
        pose (as it is, without one)."""
        held, asked = self.held[arm], action.command.object
        if held is None:
            raise RobotCommandRejected(
                f"handover to_human: the {arm} gripper holds nothing (no contact)"
            )
        if asked is not None and asked != held:
            raise RobotCommandRejected(
                f"handover to_human: the {arm} gripper holds {held}, not {asked}"
            )
        if self._shared_object() == held:
            raise RobotCommandRejected(
                f"handover to_human: {held} is held by both grippers; the other must leave it first"
            )
        gripper = self.model.frame_pose(GRIPPER_FRAMES[arm])
        named = self.cell.pose(arm, "handover") if self.cell.has_pose(arm, "handover") else None
        action.object, action.phase = held, "offer"
        action.rotation = (gripper if named is None else named).rotation.copy()
        pose = snapshot.objects.get(held)
        if pose is not None:  # the held object's origin in the gripper frame
            placement = se3_from_pose((*pose.position, *pose.orientation), f"object {held!r}")
            action.offset = gripper.actInv(placement).translation.copy()
        here = self._held_point(action, gripper)
        candidates = []
        palm = self._palm(action, snapshot.hand)
        if palm is not None:
            candidates.append(offer_point(palm, self.handover))
        if named is not None:
            candidates.append(self._held_point(action, named))
        candidates = [self.handover.clamp(candidate) for candidate in candidates]
        action.checks = [(arm, self._offer_target(action, point)) for point in candidates]
        action.first = True

        def choose(found: int | None) -> None:
            start = here if found is None else candidates[found]
            action.follower = Follower(self.handover, start, self._now)
            action.targets[arm] = self._offer_target(action, start)

        action.choose = choose
        if not candidates:
            choose(None)

    def _plan_from_human(self, action: _Action, arm: str, snapshot: Snapshot) -> None:
        """Person to robot: the gripper must be empty; it goes above the object in the hand
        (its grasp point, the cell's grasp orientation), if it can reach it, else waits where
        it is and follows."""
        name = action.command.object
        if name is None:
            raise RobotCommandRejected("handover from_human needs the object to take")
        self.cell.check_object(name)
        held = self.held[arm]
        if held is not None:
            raise RobotCommandRejected(
                f"handover from_human: the {arm} gripper holds {held}; it cannot take {name}"
            )
        if self._sensed(snapshot, arm).contact:
            raise RobotCommandRejected(
                f"handover from_human: the {arm} gripper reports contact; it is not empty"
            )
        holder = next((other for other in ARMS if self.held[other] == name), None)
        if holder is not None:
            raise RobotCommandRejected(
                f"handover from_human: {name} is in the {holder} gripper, not the person's hand"
            )
        pose = snapshot.objects.get(name)
        if pose is None:
            raise RobotCommandRejected(f"no pose of {name!r} from the backend yet")
        gripper = self.model.frame_pose(GRIPPER_FRAMES[arm])
        grasp = self.cell.grasp(name, pose, gripper.translation, gripper.rotation).target
        action.object, action.phase, action.rotation = name, "approach", grasp.rotation.copy()
        action.closures[GRIPPERS[arm]] = OPEN  # the approach opens the fingers
        goal = self.handover.clamp(grasp.translation)
        here = gripper.translation - self._approach_offset(action)
        action.checks, action.first = [(arm, self._take_target(action, goal))], True

        def choose(found: int | None) -> None:
            start = here if found is None else goal
            action.follower = Follower(self.handover, start, self._now)
            action.targets[arm] = self._take_target(action, start)

        action.choose = choose

    def _position_targets(
        self, command: RobotCommand, arms: tuple[str, ...]
    ) -> tuple[tuple[str, ...], dict[str, pin.SE3]]:
        pose, target = command.pose, command.target
        shared = self._shared_object()
        moving = ARMS if shared is not None and any(self.held[arm] for arm in arms) else arms
        if target is not None and pose is None:
            return moving, {arm: se3_from_pose(target, "target") for arm in arms}
        if pose is not None and target is None:
            return moving, {
                arm: self.cell.pose(arm, pose)
                for arm in moving
                if arm in arms or self.cell.has_pose(arm, pose)
            }
        raise RobotCommandRejected("position needs exactly one of pose and target")

    @staticmethod
    def _unreachable(arm: str, reach: Reach) -> str:
        """Why ``arm`` cannot reach its target, from the check's ``reach``."""
        return (
            f"{arm} arm cannot reach the target (stops {reach.position_error * 1e3:.0f}"
            f" mm, {reach.rotation_error:.2f} rad short within the limits)"
        )

    # --- phases ----------------------------------------------------------------------------

    def _advance(self, action: _Action, snapshot: Snapshot) -> tuple[FeedbackStatus, str] | None:
        """Moves ``action`` on; returns (final status, reason) when it is over."""
        kind = action.command.command
        if snapshot.now > action.deadline:
            return "failed", self._timeout(action)
        if kind == "handover":
            return self._advance_handover(action, snapshot)
        if action.phase == "held":
            grippers = "gripper holds" if len(action.arms) == 1 else "grippers hold"
            return (
                "succeeded",
                f"already held: the {' and '.join(action.arms)} {grippers} {action.object}",
            )
        if action.phase == "move":
            if not self._arrived(action):
                return None
            if kind != "grasp":
                return "succeeded", ""
            if not all(self._let_go(snapshot, arm) for arm in action.arms):
                return None  # the fingers are not open yet
            action.phase = "close"
        if action.phase == "close":
            return self._close(action, snapshot)
        if action.phase == "open":
            return self._open(action, snapshot)
        if action.phase == "retreat" and self._arrived(action):
            return "succeeded", ""
        return None

    def _close(self, action: _Action, snapshot: Snapshot) -> tuple[FeedbackStatus, str] | None:
        """Closes the grippers of ``action``: made once every one reports contact, missed
        (opened again) once one stayed closed fully without it for :data:`MISSED_AFTER_S`."""
        sensed = {arm: self._sensed(snapshot, arm) for arm in action.arms}
        missed = [arm for arm, s in sensed.items() if s.closure >= CLOSED_FULLY and not s.contact]
        if not missed:
            action.missed_since = None
        elif action.missed_since is None:
            action.missed_since = snapshot.now
        if missed and snapshot.now - (action.missed_since or snapshot.now) >= MISSED_AFTER_S:
            for arm in action.arms:
                self.closure[GRIPPERS[arm]] = OPEN
            what = action.object or "anything"
            closures = ", ".join(f"{arm} {sensed[arm].closure:.2f}" for arm in missed)
            return (
                "failed",
                f"closed fully without contact with {what} (closure {closures}); opened",
            )
        for arm in action.arms:
            self.closure[GRIPPERS[arm]] = CLOSED
        if not all(s.contact for s in sensed.values()):
            return None
        for arm in action.arms:
            if self.held[arm] is None:
                self.held[arm] = action.object or self._identify(arm, snapshot.objects)
        self._update_shared()
        return "succeeded", ""

    def _open(self, action: _Action, snapshot: Snapshot) -> tuple[FeedbackStatus, str] | None:
        """Opens the grippers of ``action``; once open with no contact, backs off."""
        for arm in action.arms:
            self.closure[GRIPPERS[arm]] = OPEN
            self.held[arm] = None
        self._update_shared()
        if not all(self._let_go(snapshot, arm) for arm in action.arms):
            return None
        action.phase = "retreat"
        for arm in action.arms:
            action.targets[arm] = self._retreat(arm, action.command.command)
        self._apply_targets(action)
        return None

    def _advance_handover(
        self, action: _Action, snapshot: Snapshot
    ) -> tuple[FeedbackStatus, str] | None:
        arm = action.arms[0]
        sensed = self._sensed(snapshot, arm)
        if action.phase == "offer":  # robot to person: follow the hand until it pulls
            if not sensed.pulled:
                follower = action.follower
                if follower is not None and follower.due(snapshot.now) and not action.checking:
                    self._follow(action, arm, self._offer_goal(action, arm, snapshot), snapshot)
                return None
            action.targets[arm] = self.model.frame_pose(GRIPPER_FRAMES[arm])  # stay, open
            self.controller.track(arm, action.targets[arm])
            action.phase, action.note = "release", ""
            self.held[arm] = None
            self._update_shared()
        if action.phase == "release":
            if sensed.contact and not sensed.pulled:  # the person let go first: keep it
                self.closure[GRIPPERS[arm]] = CLOSED
                self.held[arm] = action.object
                action.phase = "offer"
                return None
            self.closure[GRIPPERS[arm]] = OPEN
            if not self._let_go(snapshot, arm):
                return None
            log.info("handover of %s: the person holds it", action.object)
            action.phase = "retreat"
            action.targets[arm] = self._retreat(arm, "handover")
            self._apply_targets(action)
            return None
        if action.phase in ("approach", "reach"):  # person to robot: go to the object
            follower = action.follower
            if follower is None:
                return None
            if follower.due(snapshot.now) and not action.checking:
                pose = snapshot.objects.get(action.object or "")
                goal = None if pose is None else self._grasp_point(action, arm, pose)
                if goal is None:
                    action.note = f"no pose of {action.object} on world/objects"
                self._follow(action, arm, goal, snapshot)
                action.on_object = goal is not None and follower.at(goal)
            if not action.on_object or not self._arrived(action, self.handover.arrived_m):
                return None
            if action.phase == "approach":
                if self._let_go(snapshot, arm):
                    action.phase = "reach"
                    action.targets[arm] = self._take_target(action, follower.point)
                    self.controller.track(arm, action.targets[arm])
                return None
            action.phase = "take"
        if action.phase == "take":
            outcome = self._close(action, snapshot)
            if outcome is None or outcome[0] == "failed":
                return outcome
            action.phase = "wait_release"  # the gripper holds it; the person still may
        if action.phase == "wait_release":
            if sensed.pulled:
                action.released_since, action.note = None, "the person still holds it"
                return None
            if action.released_since is None:
                action.released_since = snapshot.now
            if snapshot.now - action.released_since < self.handover.release_settle_s:
                return None
            log.info("handover of %s: the person let go", action.object)
            action.phase = "retreat"
            action.targets[arm] = self._retreat(arm, "handover")
            self._apply_targets(action)
            return None
        if action.phase == "retreat" and self._arrived(action):
            return "succeeded", ""
        return None

    def _follow(
        self, action: _Action, arm: str, goal: np.ndarray | None, snapshot: Snapshot
    ) -> None:
        """Proposes a move of the handover's followed point towards ``goal`` [m] within the
        limits, when one is due: its reach check goes to the worker, and the move is taken
        (or refused) when the answer comes (:meth:`_moved`)."""
        follower = action.follower
        if follower is None:
            return
        if goal is None:
            follower.wait(snapshot.now)
            return
        point = follower.propose(goal, snapshot.now)
        if point is None:
            return
        target = (
            self._offer_target(action, point)
            if action.command.direction == "to_human"
            else self._take_target(action, point)
        )
        ticket = next(self._tickets)
        self._moves[ticket] = _Move(action, arm, point, target, goal, action.phase)
        action.checking = True
        check = ReachCheck(arm, target.homogeneous, snapshot.q[self._indices[arm]].copy())
        self.reach.submit(ReachJob(ticket, (check,), False, self.cell.table_height))

    def _moved(self, move: _Move, answer: ReachAnswer, snapshot: Snapshot) -> None:
        """Takes or refuses a handover move on its reach check's answer (nothing if the
        action ended or changed phase meanwhile)."""
        action, arm = move.action, move.arm
        action.checking = False
        follower = action.follower
        if self.running.get(arm) is not action or action.phase != move.phase or follower is None:
            return
        if answer.error or not answer.reaches[-1].reachable:
            follower.refuse(snapshot.now)
            why = answer.error or self._unreachable(arm, answer.reaches[-1])
            action.note = f"the point in front of the hand is out of reach: {why}"
            return
        follower.accept(move.point, snapshot.now)
        action.targets[arm] = move.target
        self.controller.track(arm, move.target)
        action.on_object = follower.at(move.goal)
        inside = self.handover.inside(move.goal)
        action.note = "" if inside else "the hand is beyond the handover's workspace box"

    def _offer_goal(self, action: _Action, arm: str, snapshot: Snapshot) -> np.ndarray | None:
        """Where the held object should be offered now; None to stay (no fresh hand, or the
        palm already at the object, where the person closes)."""
        palm = self._palm(action, snapshot.hand)
        if palm is None:
            return None
        held = self._held_point(action, self.model.frame_pose(GRIPPER_FRAMES[arm]))
        if float(np.linalg.norm(palm - held)) <= self.handover.stop_following_m:
            action.note = "the hand is at the object"
            return None
        return offer_point(palm, self.handover)

    def _palm(self, action: _Action, hand: HumanHand | None) -> np.ndarray | None:
        """The palm of ``hand`` [m]; None (and why, in the action's note) without a usable one."""
        if hand is None:
            action.note = NO_HAND
            return None
        try:
            return palm_position(hand)
        except CellError as error:
            action.note = f"unusable hand pose: {error}"
            return None

    def _held_point(self, action: _Action, gripper: pin.SE3) -> np.ndarray:
        """The held object's origin [m] when the gripper frame is at ``gripper``."""
        return np.asarray(gripper.translation + gripper.rotation @ action.offset, dtype=float)

    def _offer_target(self, action: _Action, point: np.ndarray) -> pin.SE3:
        """The gripper placement that puts the held object's origin at ``point`` [m]."""
        return pin.SE3(action.rotation, point - action.rotation @ action.offset)

    def _take_target(self, action: _Action, point: np.ndarray) -> pin.SE3:
        """The gripper placement at grasp point ``point`` [m], or above it while approaching."""
        above = self._approach_offset(action) if action.phase == "approach" else np.zeros(3)
        return pin.SE3(action.rotation, point + above)

    @staticmethod
    def _approach_offset(action: _Action) -> np.ndarray:
        """From a grasp point to its pre-grasp point: back along the approach axis (the
        gripper frame's z, turned as the grasp)."""
        return np.asarray(action.rotation @ np.array([0.0, 0.0, -APPROACH_M]), dtype=float)

    def _grasp_point(self, action: _Action, arm: str, pose: ObjectPose) -> np.ndarray:
        gripper = self.model.frame_pose(GRIPPER_FRAMES[arm]).translation
        name = action.object or ""
        return np.asarray(self.cell.grasp(name, pose, gripper).target.translation, dtype=float)

    def _let_go(self, snapshot: Snapshot, arm: str) -> bool:
        """Whether ``arm``'s gripper is open and reports no contact."""
        sensed = self._sensed(snapshot, arm)
        return sensed.closure < RELEASED and not sensed.contact

    def _retreat(self, arm: str, kind: str) -> pin.SE3:
        """Where ``arm`` goes after letting go: back along its approach axis by
        :data:`RETREAT_M`, or, after a handover (the arm is stretched out to the human), to
        the cell's ``retreat`` pose when it has one."""
        if kind == "handover" and self.cell.has_pose(arm, "retreat"):
            return self.cell.pose(arm, "retreat")
        gripper = self.model.frame_pose(GRIPPER_FRAMES[arm])
        back = gripper.rotation @ np.array([0.0, 0.0, -RETREAT_M])  # along -approach
        return pin.SE3(gripper.rotation, gripper.translation + back)

    def _arrived(self, action: _Action, position: float | None = None) -> bool:
        if action.command.command == "initialise":
            home = self.model.home()
            indices = np.concatenate([self._indices[arm] for arm in action.arms])
            return bool(np.abs(self.model.q - home)[indices].max() < self.tolerances.posture)
        tolerance = self.tolerances.position if position is None else position
        for arm, target in action.targets.items():
            error = pose_error(self.model.frame_pose(GRIPPER_FRAMES[arm]), target)
            if (
                np.linalg.norm(error[:3]) > tolerance
                or np.linalg.norm(error[3:]) > self.tolerances.rotation
            ):
                return False
        return True

    def _timeout(self, action: _Action) -> str:
        """Why ``action`` timed out: its phase, what it waited for, how far it is."""
        timeout = action.command.timeout_s or self.default_timeout_s
        if action.phase == "offer":
            reason = (
                f"timeout in phase offer: the person did not take {action.object} within"
                f" {timeout:g} s; still holding it"
            )
        elif action.phase == "wait_release":
            reason = f"timeout in phase wait_release: the person did not let go of {action.object}"
        else:
            reason = f"timeout in phase {action.phase}: {self._progress(action)}"
        return f"{reason} ({action.note})" if action.note else reason

    def _progress(self, action: _Action) -> str:
        parts = []
        for arm, target in action.targets.items():
            error = pose_error(self.model.frame_pose(GRIPPER_FRAMES[arm]), target)
            distance, angle = np.linalg.norm(error[:3]), np.linalg.norm(error[3:])
            parts.append(f"{arm} {distance * 1e3:.0f} mm, {angle:.2f} rad from the target")
        return "; ".join(parts) or "no target"

    # --- book-keeping ----------------------------------------------------------------------

    def _apply_targets(self, action: _Action) -> None:
        for arm in action.arms:  # moving arms relax towards home in their null space
            self.controller.rest(arm)
        if action.command.command == "initialise":
            for arm in action.arms:
                self.controller.release(arm)
            return
        for arm in action.arms:
            if arm in action.targets:
                self.controller.track(arm, action.targets[arm])
            else:  # follows the other hand through the relative pose
                self.controller.release(arm)
        self.controller.hold_object(self._shared_object() is not None)

    def _finish(self, action: _Action, status: FeedbackStatus, reason: str) -> Report:
        for arm in action.arms:
            if self.running.get(arm) is action:
                del self.running[arm]
                self._hold(arm)
        return self._record(Report(action.command.id, status, reason))

    def _cancel(self, arms: tuple[str, ...], reason: str) -> list[Report]:
        actions = {id(self.running[arm]): self.running[arm] for arm in arms if arm in self.running}
        return [self._finish(action, "cancelled", reason) for action in actions.values()]

    def _hold(self, arm: str) -> None:
        """``arm`` stays where it comes to rest (it brakes at the acceleration limits)."""
        self._hold_here(arm)
        self._braking.add(arm)

    def _hold_here(self, arm: str) -> None:
        """``arm`` holds where it is now: gripper pose and, in its null space, joints (the
        pose task on at once: a hold brakes, and braking is never softened)."""
        self.controller.track(arm, self.model.frame_pose(GRIPPER_FRAMES[arm]), smooth=False)
        self.controller.rest(arm, self.model.q[self._indices[arm]])

    def _brake(self, now: float) -> None:
        """Holding arms that still move hold where they are now, until at rest and settled
        (:data:`SETTLE_S`)."""
        for arm in list(self._braking):
            moving = np.abs(self.controller.velocity[self._indices[arm]]).max() > BRAKING_RAD_S
            if moving:
                self._at_rest_since.pop(arm, None)
            at_rest_since = self._at_rest_since.setdefault(arm, now)
            if arm in self.running or (not moving and now - at_rest_since >= SETTLE_S):
                self._braking.discard(arm)
                self._at_rest_since.pop(arm, None)
                self.controller.stop(arm, False)
            else:
                self._hold_here(arm)

    def _shared_object(self) -> str | None:
        left, right = self.held["left"], self.held["right"]
        return left if left is not None and left == right else None

    def _record(self, report: Report) -> Report:
        self.history[report.id] = report
        self.history.move_to_end(report.id)
        while len(self.history) > HISTORY:
            self.history.popitem(last=False)
        return report
