"""The paper's robot commands on top of the dual-arm hierarchy: validation, pre-emption,
phases and feedback.

A :class:`Commander` is driven by the control loop: every step it takes the new commands and
the measured state (:class:`Snapshot`), moves the actions on, sets the targets of the
:class:`~tandem.controller.dual_arm.DualArmController` and the gripper set-points, and
returns the feedback to publish. An arm with nothing to do holds the gripper pose it had
when its last action ended.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from tandem.baxter import ARMS, GRIPPER_FRAMES, GRIPPERS
from tandem.messages import FeedbackStatus, ObjectPose, RobotCommand

from .cell import Cell, se3_from_pose
from .dual_arm import DualArmController
from .errors import CellError, ControllerError, RobotCommandRejected
from .pose_task import pose_error
from .reach import ReachChecker

__all__ = [
    "CLOSED",
    "OPEN",
    "Commander",
    "Report",
    "Snapshot",
    "Tolerances",
]

CLOSED = 1.0  # gripper closure set-points
OPEN = 0.0
GRASPED = 0.8  # measured closure at which a grasp holds (the backend's rule)
RELEASED = 0.5  # measured closure below which it lets go
RETREAT_M = 0.10  # how far a gripper backs off along its approach axis after letting go
HISTORY = 4096  # command ids remembered for re-sent commands


"""The statuses of :class:`~tandem.messages.RobotFeedback`."""


class Report(NamedTuple):
    """Feedback to publish: ``status`` of command ``id``, and why."""

    id: str
    status: FeedbackStatus
    reason: str = ""


class Snapshot(NamedTuple):
    """The measured state one control step works on.

    Attributes:
        q: Joint positions of the model's joints [rad].
        grippers: Gripper name -> measured closure in [0, 1].
        objects: Object name -> pose on ``world/objects`` (empty until the backend sends it).
        now: Wall clock [s, monotonic].
    """

    q: np.ndarray
    grippers: Mapping[str, float]
    objects: Mapping[str, ObjectPose]
    now: float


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


@dataclass
class _Action:
    """A command being carried out."""

    command: RobotCommand
    arms: tuple[str, ...]
    deadline: float
    phase: str
    targets: dict[str, pin.SE3] = field(default_factory=dict)
    object: str | None = None


class Commander:
    """Carries out :class:`~tandem.messages.RobotCommand` messages.

    Args:
        controller: The dual-arm hierarchy (its model is updated by :meth:`step`).
        cell: Named poses, objects and table of the backend.
        reach: Reachability check of new targets.
        default_timeout_s: Time allowed to a command that gives none [s].
        tolerances: Arrival tolerances.
    """

    def __init__(
        self,
        controller: DualArmController,
        cell: Cell,
        reach: ReachChecker,
        default_timeout_s: float = 30.0,
        tolerances: Tolerances = DEFAULT_TOLERANCES,
    ) -> None:
        if not default_timeout_s > 0:
            raise ControllerError(f"default_timeout_s {default_timeout_s} must be > 0")
        self.controller = controller
        self.model = controller.model
        self.cell = cell
        self.reach = reach
        self.default_timeout_s = default_timeout_s
        self.tolerances = tolerances
        self.running: dict[str, _Action] = {}  # arm -> action (one action may hold both)
        self.closure = {gripper: OPEN for gripper in GRIPPERS.values()}
        self.held: dict[str, str | None] = dict.fromkeys(ARMS)
        self.history: OrderedDict[str, Report] = OrderedDict()
        self._indices = {arm: self.model.arm_indices(arm) for arm in ARMS}
        self._started = False
        self._held_known = False

    # --- the control loop's entry points ---------------------------------------------------

    def step(self, snapshot: Snapshot, commands: list[RobotCommand]) -> list[Report]:
        """Takes ``commands``, advances the running actions; returns feedback to publish."""
        self.model.update(snapshot.q)
        if not self._started:  # first state: hold where the arms are, grippers as they are
            self._started = True
            self.closure = {
                g: CLOSED if c >= GRASPED else OPEN for g, c in snapshot.grippers.items()
            }
            for arm in ARMS:
                self._hold(arm)
        if not self._held_known and snapshot.objects:  # a restarted controller: who holds what
            self._held_known = True
            for arm in ARMS:
                self.held[arm] = next(
                    (o.name for o in snapshot.objects.values() if o.held_by == GRIPPERS[arm]), None
                )
            self.controller.hold_object(self._shared_object() is not None)
        reports: list[Report] = []
        for command in commands:
            reports += self._submit(command, snapshot)
        for action in {id(a): a for a in self.running.values()}.values():
            outcome = self._advance(action, snapshot)
            if outcome is not None:
                reports.append(self._finish(action, *outcome))
        return reports

    def fail_running(self, reason: str) -> list[Report]:
        """Fails every running action (stale joint state, ...); the arms then hold."""
        reports = []
        for action in {id(a): a for a in self.running.values()}.values():
            reports.append(self._finish(action, "failed", reason))
        return reports

    def hold_all(self) -> None:
        """Every arm holds its current gripper pose (after the state came back)."""
        for arm in ARMS:
            if arm not in self.running:
                self._hold(arm)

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
            return [*reports, self._record(Report(command.id, "succeeded"))]
        try:
            action = self._plan(command, arms, snapshot)
        except (RobotCommandRejected, CellError) as error:
            return [self._record(Report(command.id, "failed", f"rejected: {error}"))]
        reports = self._cancel(action.arms, f"pre-empted by {command.id}")
        for arm in action.arms:
            self.running[arm] = action
        self._apply_targets(action)
        reports.append(self._record(Report(command.id, "accepted")))
        reports.append(self._record(Report(command.id, "running")))
        return reports

    def _plan(self, command: RobotCommand, arms: tuple[str, ...], snapshot: Snapshot) -> _Action:
        """Validates ``command`` and builds its action; raises RobotCommandRejected or CellError."""
        timeout = command.timeout_s if command.timeout_s is not None else self.default_timeout_s
        action = _Action(command, arms, snapshot.now + timeout, phase="move")
        kind = command.command
        if kind == "initialise":
            return action
        if kind == "hold":
            action.phase = "close"
            action.object = command.object
            return action
        if kind == "position":
            action.arms, action.targets = self._position_targets(command, arms)
        elif kind == "grasp":
            if command.object is None:
                raise RobotCommandRejected("grasp needs an object")
            self.cell.check_object(command.object)
            pose = snapshot.objects.get(command.object)
            if pose is None:
                raise RobotCommandRejected(f"no pose of {command.object!r} from the backend yet")
            action.object = command.object
            for arm in arms:
                gripper = self.model.frame_pose(GRIPPER_FRAMES[arm]).translation
                action.targets[arm] = self.cell.grasp(command.object, pose, gripper).target
        elif kind == "leave":
            action.phase = "open"
        elif kind == "handover":
            if len(arms) != 1:
                raise RobotCommandRejected("handover is done by one arm")
            held = command.object or self.held[arms[0]]
            if held is None or self.held[arms[0]] != held:
                raise RobotCommandRejected(
                    f"the {arms[0]} gripper does not hold {held or 'anything'}"
                )
            action.object = held
            action.targets[arms[0]] = self.cell.pose(arms[0], "handover")
        for arm, target in action.targets.items():
            reach = self.reach.check(arm, target, snapshot.q[self._indices[arm]])
            if not reach.reachable:
                raise RobotCommandRejected(
                    f"{arm} arm cannot reach the target (stops {reach.position_error * 1e3:.0f}"
                    f" mm, {reach.rotation_error:.2f} rad short within the limits)"
                )
        return action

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

    # --- phases ----------------------------------------------------------------------------

    def _advance(self, action: _Action, snapshot: Snapshot) -> tuple[FeedbackStatus, str] | None:
        """Moves ``action`` on; returns (final status, reason) when it is over."""
        kind = action.command.command
        if snapshot.now > action.deadline:
            return "failed", f"timeout in phase {action.phase}: {self._progress(action)}"
        if action.phase == "move":
            if not self._arrived(action):
                return None
            if kind == "grasp":
                action.phase = "close"
            elif kind == "handover":
                action.phase = "offer"
            else:
                return "succeeded", ""
        if action.phase == "close":
            for arm in action.arms:
                self.closure[GRIPPERS[arm]] = CLOSED
            holding = action.object is not None and all(
                self.held[arm] == action.object for arm in action.arms
            )
            if kind == "hold" and holding:
                return "succeeded", ""  # held since its grasp: fingers on a tab may read < 0.8
            if not all(snapshot.grippers.get(GRIPPERS[arm], 0.0) >= GRASPED for arm in action.arms):
                return None
            if kind == "grasp":
                holder = snapshot.objects.get(action.object or "")
                held_by = None if holder is None else holder.held_by
                if held_by not in {GRIPPERS[arm] for arm in action.arms}:
                    return None  # the backend has not reported the grasp yet
                for arm in action.arms:
                    self.held[arm] = action.object
            if kind == "hold" and action.object is not None:
                for arm in action.arms:
                    self.held[arm] = action.object
            self.controller.hold_object(self._shared_object() is not None)
            return "succeeded", ""
        if action.phase == "offer":
            holder = snapshot.objects.get(action.object or "")
            if holder is None or holder.held_by != "human":
                return None
            action.phase = "open"
        if action.phase == "open":
            for arm in action.arms:
                self.closure[GRIPPERS[arm]] = OPEN
                self.held[arm] = None
            self.controller.hold_object(False)
            if any(snapshot.grippers.get(GRIPPERS[arm], 1.0) >= RELEASED for arm in action.arms):
                return None
            action.phase = "retreat"
            for arm in action.arms:
                action.targets[arm] = self._retreat(arm, kind)
            self._apply_targets(action)
            return None
        if action.phase == "retreat" and self._arrived(action):
            return "succeeded", ""
        return None

    def _retreat(self, arm: str, kind: str) -> pin.SE3:
        """Where ``arm`` goes after letting go: back along its approach axis by
        :data:`RETREAT_M`, or, after a handover (the arm is stretched out to the human), to
        the cell's ``retreat`` pose when it has one."""
        if kind == "handover" and self.cell.has_pose(arm, "retreat"):
            return self.cell.pose(arm, "retreat")
        gripper = self.model.frame_pose(GRIPPER_FRAMES[arm])
        back = gripper.rotation @ np.array([0.0, 0.0, -RETREAT_M])  # along -approach
        return pin.SE3(gripper.rotation, gripper.translation + back)

    def _arrived(self, action: _Action) -> bool:
        if action.command.command == "initialise":
            home = self.model.home()
            indices = np.concatenate([self._indices[arm] for arm in action.arms])
            return bool(np.abs(self.model.q - home)[indices].max() < self.tolerances.posture)
        for arm, target in action.targets.items():
            error = pose_error(self.model.frame_pose(GRIPPER_FRAMES[arm]), target)
            if (
                np.linalg.norm(error[:3]) > self.tolerances.position
                or np.linalg.norm(error[3:]) > self.tolerances.rotation
            ):
                return False
        return True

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
        """``arm`` stays where it is: gripper pose and, in its null space, joints."""
        self.controller.track(arm, self.model.frame_pose(GRIPPER_FRAMES[arm]))
        self.controller.rest(arm, self.model.q[self._indices[arm]])

    def _shared_object(self) -> str | None:
        left, right = self.held["left"], self.held["right"]
        return left if left is not None and left == right else None

    def _record(self, report: Report) -> Report:
        self.history[report.id] = report
        self.history.move_to_end(report.id)
        while len(self.history) > HISTORY:
            self.history.popitem(last=False)
        return report
