"""The robot backend contract (``docs/backends.md``) as an abstract base.

A backend takes joint velocity commands for Baxter's 14 arm joints and gripper closure
set-points, advances its own clock, and reports joint states (with what each gripper senses)
and object poses. The base does what every backend does the same way: command validation, the
deadman, the grasp rules (:mod:`.grasp`), the person's hand (:mod:`.hand`), seats and
fastening (:mod:`.seats`) and the description; a backend implements the motion, senses its
fingers' touch and carries, places and frees objects.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar, NamedTuple

import numpy as np

from tandem.messages import (
    BackendDescription,
    GripperState,
    HumanHand,
    JointCommand,
    JointLimits,
    JointState,
    ObjectPose,
    WorldObjects,
)

from .errors import BackendError, JointCommandRejected
from .grasp import GRIPPER_NAMES, HUMAN, GraspEvent, GraspRules, Holdings
from .hand import PersonHand
from .kinematics import ARM_JOINT_NAMES, BaxterKinematics
from .scene import Scene
from .seats import Fastenings
from .spatial import Transform

__all__ = ["DEADMAN_S", "Backend", "CheckedCommand"]

DEADMAN_S = 0.1


class CheckedCommand(NamedTuple):
    """A joint command a backend accepted (:meth:`Backend.check`), ready to apply."""

    velocities: np.ndarray
    """Velocity of every arm joint, in :data:`~.kinematics.ARM_JOINT_NAMES` order [rad/s]."""
    grippers: dict[str, float]
    """Closure set-point of each gripper the command names, in [0, 1]."""


class Backend(ABC):
    """A robot and its work cell behind the backend contract.

    Args:
        scene: The work cell.
        kinematics: Baxter's URDF kinematics (built when omitted).

    Raises:
        BackendError: The scene's home configuration is outside the URDF's joint limits.
    """

    name: ClassVar[str]

    def __init__(self, scene: Scene, kinematics: BaxterKinematics | None = None) -> None:
        self.scene = scene
        self.kinematics = kinematics or BaxterKinematics()
        self.limits = {limit.name: limit for limit in self.kinematics.limits}
        for joint, value in scene.home.items():
            limit = self.limits[joint]
            if not limit.lower <= value <= limit.upper:
                raise BackendError(
                    f"{scene.source}: home.{joint} = {value} rad is outside the URDF limits "
                    f"[{limit.lower}, {limit.upper}]"
                )
        self.lower = np.array([self.limits[name].lower for name in ARM_JOINT_NAMES])
        self.upper = np.array([self.limits[name].upper for name in ARM_JOINT_NAMES])
        self.velocity_limit = np.array([self.limits[name].velocity for name in ARM_JOINT_NAMES])
        self.rules = GraspRules(scene)
        self.holdings = Holdings(tuple(item.name for item in scene.movable))
        self.fastenings = Fastenings(scene)
        self.hand = PersonHand(scene.human_hand, self.holdings.names)
        self.touching: dict[str, str | None] = dict.fromkeys(GRIPPER_NAMES)
        self._tips = {item.name: item.tip for item in scene.movable if item.tip is not None}
        self.velocity_command = np.zeros(len(ARM_JOINT_NAMES))
        self.closure_setpoints = dict.fromkeys(GRIPPER_NAMES, 0.0)
        self.holding = True
        self.held_since_s = 0.0
        self.deadman_holds = 0
        self.rejected_commands = 0
        self.last_rejection = ""
        self._index = {name: index for index, name in enumerate(ARM_JOINT_NAMES)}
        self._last_command_s = -math.inf

    # --- what a backend implements -------------------------------------------------------

    @property
    @abstractmethod
    def time_s(self) -> float:
        """Backend time [s]: the stamp of what it publishes."""

    @abstractmethod
    def _advance(self, duration_s: float) -> None:
        """Moves the cell for ``duration_s`` [s] under :attr:`velocity_command` (or holding,
        when :attr:`holding`), updating grasps as it goes (:meth:`_update_grasps`)."""

    @abstractmethod
    def _hold(self) -> None:
        """Stops: from now on, keeps the current joint positions."""

    @abstractmethod
    def joint_positions(self) -> np.ndarray:
        """Positions of the 14 arm joints [rad], in :data:`ARM_JOINT_NAMES` order."""

    @abstractmethod
    def joint_velocities(self) -> np.ndarray:
        """Velocities of the 14 arm joints [rad/s]."""

    @abstractmethod
    def gripper_closures(self) -> dict[str, float]:
        """Measured closure of each gripper in [0 open, 1 closed]."""

    @abstractmethod
    def object_poses(self) -> dict[str, Transform]:
        """Pose of every object's body frame in the world frame."""

    @abstractmethod
    def _refresh(self, name: str) -> None:
        """Object ``name``'s holders or seat changed: from now on it moves with its seat's
        object (seated), else with its carrier (held), else it is free."""

    @abstractmethod
    def _place(self, name: str, pose: Transform) -> None:
        """Puts object ``name`` at ``pose``, at rest."""

    @abstractmethod
    def _move_hand(self) -> None:
        """Puts the person's hand and forearm where :attr:`hand` says (a new message came)."""

    # --- the contract --------------------------------------------------------------------

    def command(self, command: JointCommand) -> None:
        """Applies a joint command: named joints move at their velocity, the others hold.

        Raises:
            JointCommandRejected: Unknown joint or gripper, a velocity that is not finite or over
                its URDF limit, a closure outside [0, 1]; the command is not applied and the
                previous one stays in force.
        """
        self.apply(self.check(command))

    def check(self, command: JointCommand) -> CheckedCommand:
        """The joint command as the backend would apply it, without applying it.

        Raises:
            JointCommandRejected: As :meth:`command` (the rejection is counted).
        """
        velocities = np.zeros(len(ARM_JOINT_NAMES))
        for name, velocity in zip(command.names, command.velocities, strict=True):
            index = self._index.get(name)
            if index is None:
                raise self.reject(
                    f"unknown joint {name!r}; arm joints: {', '.join(ARM_JOINT_NAMES)}"
                )
            if not math.isfinite(velocity):
                raise self.reject(f"{name} velocity {velocity} rad/s is not finite")
            if abs(velocity) > self.velocity_limit[index]:
                raise self.reject(
                    f"{name} velocity {velocity} rad/s exceeds the limit "
                    f"{self.velocity_limit[index]} rad/s"
                )
            velocities[index] = velocity
        for gripper, closure in command.grippers.items():
            if gripper not in self.closure_setpoints:
                raise self.reject(
                    f"unknown gripper {gripper!r}; grippers: {', '.join(GRIPPER_NAMES)}"
                )
            if not 0.0 <= closure <= 1.0:
                raise self.reject(f"{gripper} closure {closure} is not in [0, 1]")
        return CheckedCommand(velocities, dict(command.grippers))

    def apply(self, command: CheckedCommand) -> None:
        """Applies a command :meth:`check` accepted."""
        self.velocity_command = command.velocities.copy()
        self.closure_setpoints.update(command.grippers)
        self.holding = False
        self._last_command_s = self.time_s

    @property
    def last_command_s(self) -> float | None:
        """Backend time of the last valid command [s] (``None`` before the first)."""
        return None if self._last_command_s == -math.inf else self._last_command_s

    def step(self, duration_s: float) -> None:
        """Advances the backend by ``duration_s`` [s]; holds once no valid command came for
        :data:`DEADMAN_S` of backend time."""
        if not duration_s >= 0:
            raise ValueError(f"duration_s must be >= 0, got {duration_s}")
        if not self.holding:
            before_deadman = self._last_command_s + DEADMAN_S - self.time_s
            if before_deadman < duration_s:
                if before_deadman > 0:
                    self._advance(before_deadman)
                    duration_s -= before_deadman
                self.holding = True
                self.held_since_s = self.time_s
                self.deadman_holds += 1
                self.velocity_command = np.zeros(len(ARM_JOINT_NAMES))
                self._hold()
        if duration_s > 0:
            self._advance(duration_s)

    def human_hand(self, message: HumanHand) -> None:
        """Moves the person's hand and forearm to ``message``'s pose; the hand takes hold of
        an object, lets go of it, or turns what it drives (:mod:`.grasp`, :mod:`.seats`).

        Raises:
            HandActionRejected: An unusable message (:meth:`PersonHand.check`); nothing
                changes.
        """
        turn = self.hand.accept(message, self.time_s)
        self._move_hand()
        objects = self.object_poses()
        events = self.rules.hand_changes(
            self.holdings,
            objects,
            self.hand.palm.position,
            self.hand.closed,
            message.object,
            self.fastenings.seated(),
        )
        self._apply(events)
        held = self.holdings.held(HUMAN)
        if held is None or turn == 0.0:
            return
        objects = self.object_poses()
        driven = held if self.fastenings.seat_of(held) is not None else None
        tip = self._tips.get(held)
        if driven is None and tip is not None:
            driven = self.fastenings.driven_by(objects[held].apply(np.asarray(tip)), objects)
        rotation = turn * self.hand.wrist.rotation[:, 0]
        if driven is not None and self.fastenings.turn(driven, rotation, objects):
            self._refresh(driven)

    def joint_state(self) -> JointState:
        """The joint state now."""
        return JointState(
            stamp=self.time_s,
            names=ARM_JOINT_NAMES,
            positions=tuple(self.joint_positions().tolist()),
            velocities=tuple(self.joint_velocities().tolist()),
            grippers={
                gripper: GripperState(
                    closure=closure,
                    contact=self._in_contact(gripper),
                    pulled=self._pulled(gripper),
                )
                for gripper, closure in self.gripper_closures().items()
            },
        )

    def _in_contact(self, gripper: str) -> bool:
        """Both fingers touch an object, or the gripper holds one: a held object is welded
        between the fingers, whose contacts with it come and go under the weld's compliance."""
        return self.touching[gripper] is not None or self.holdings.held(gripper) is not None

    def _pulled(self, gripper: str) -> bool:
        held = self.holdings.held(gripper)
        return held is not None and HUMAN in self.holdings.holders(held)

    def world_objects(self) -> WorldObjects:
        """Every object's pose, holder, seat and fastening now (the sim's stand-in for
        perception)."""
        poses = self.object_poses()
        return WorldObjects(
            stamp=self.time_s,
            objects=tuple(
                ObjectPose(
                    name=item.name,
                    position=tuple(pose.position.tolist()),
                    orientation=pose.to_pose()[3:],
                    held_by=None if item.static else self.holdings.held_by(item.name),
                    attached_to=self._attached_to(item.name),
                    driven=self.fastenings.driven.get(item.name, 0.0),
                )
                for item in self.scene.objects
                for pose in (poses[item.name],)
            ),
        )

    def _attached_to(self, name: str) -> str | None:
        seat = self.fastenings.seat_of(name)
        return None if seat is None else seat.on

    def describe(self) -> BackendDescription:
        """Joints and limits, grippers, frames, objects, named poses, the table height and
        the seats."""
        home = self.kinematics.gripper_poses(self.scene.home)
        named = {f"{gripper.split('_')[0]}/home": pose.to_pose() for gripper, pose in home.items()}
        return BackendDescription(
            backend=self.name,
            joints=tuple(JointLimits(*limit) for limit in self.kinematics.limits),
            grippers=GRIPPER_NAMES,
            frames=self.kinematics.frame_names,
            objects=tuple(item.name for item in self.scene.objects),
            named_poses={**self.scene.named_poses, **named},
            table_height=self.scene.table.height,
            seats=self.scene.seats,
            grasp_points={
                item.name: item.grasp_points for item in self.scene.objects if item.grasp_points
            },
        )

    def gripper_poses(self) -> dict[str, Transform]:
        """Pose of each gripper frame, from the measured joint positions."""
        positions = dict(zip(ARM_JOINT_NAMES, self.joint_positions(), strict=True))
        return self.kinematics.gripper_poses(positions)

    # --- for the implementations ---------------------------------------------------------

    def _update_grasps(self, touching: dict[str, str | None]) -> None:
        """Applies the grippers' grasps and releases, ``touching`` being the object both
        fingers of each gripper touch now (or None)."""
        self.touching = touching
        events = self.rules.gripper_changes(self.holdings, touching, self.closure_setpoints)
        self._apply(events)

    def reject(self, reason: str) -> JointCommandRejected:
        """Counts a rejected command; returns the exception to raise."""
        self.rejected_commands += 1
        self.last_rejection = reason
        return JointCommandRejected(reason)

    def _apply(self, events: list[GraspEvent]) -> None:
        """Applies grasps and releases; an object its last holder lets go of is seated, goes
        back to its initial pose, or is free (:meth:`Fastenings.settle`)."""
        for event in events:
            self.holdings.apply(event)
            name = event.object
            if (
                event.kind == "release"
                and self.holdings.carrier(name) is None
                and self.fastenings.seat_of(name) is None
            ):
                settling = self.fastenings.settle(name, self.object_poses())
                if settling.kind == "home":
                    self._place(name, self.fastenings.home(name))
            self._refresh(name)
