"""The dual-arm hierarchy of the service: the person, safety, held object, hands, posture."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from tandem.baxter import ARMS, GRIPPER_FRAMES

from .acceleration_limit import ACCELERATION_LIMIT, STOP_ACCELERATION_LIMIT, AccelerationLimit
from .arm_clearance_task import ArmClearanceTask
from .cascade import Cascade, CascadeResult
from .hierarchy import Hierarchy
from .joint_limit_task import JointLimitTask
from .link_table_task import LinkTableTask
from .manipulability_task import ManipulabilityTask
from .model import RobotModel
from .pose_task import PoseTask
from .posture_task import PostureTask
from .relative_pose_task import RelativePoseTask
from .robot_spheres import ROBOT_SPHERES
from .separation import DEFAULT_SEPARATION, SeparationLimits
from .separation_task import SeparationTask
from .solver import QPSolver
from .table_task import TableTask
from .task import ControlTask
from .transition import TRANSITION_S, TransitionBlend

__all__ = ["DualArmController", "DualArmGains"]


class DualArmGains(NamedTuple):
    """Tuning of the dual-arm hierarchy.

    Attributes:
        pose_gain: Hand pose convergence rate [1/s].
        max_linear_speed: Cap on each hand's commanded speed [m/s].
        max_angular_speed: Cap on each hand's commanded angular speed [rad/s].
        relative_gain: Convergence rate of the two-hand relative pose [1/s].
        posture_gain: Posture convergence rate [1/s].
        manipulability_minimum: Threshold of Yoshikawa's measure of each gripper frame.
        table_clearance: Height kept between a gripper frame, or the bottom of a link's
            sphere, and the table top [m].
        arm_clearance: Gap kept between the two arms' spheres [m].
        joint_margin: Distance kept from the URDF joint limits [rad].
        max_joint_acceleration: Every joint's acceleration limit [rad/s^2].
        stop_acceleration: A stopping arm's joints' deceleration towards zero [rad/s^2].
    """

    pose_gain: float = 4.0
    max_linear_speed: float = 0.25
    max_angular_speed: float = 1.0
    relative_gain: float = 5.0
    posture_gain: float = 0.5
    manipulability_minimum: float = 0.01
    table_clearance: float = 0.02
    arm_clearance: float = 0.03
    joint_margin: float = 0.02
    max_joint_acceleration: float = ACCELERATION_LIMIT
    stop_acceleration: float = STOP_ACCELERATION_LIMIT


DEFAULT_GAINS = DualArmGains()


class DualArmController:
    """Both arms of Baxter under one strict hierarchy, rebuilt when the active tasks change
    (the change ramped in: :mod:`tandem.controller.transition`).

    Levels, highest first: joint limits (velocity bounds, with the velocity limits and the
    acceleration limits around the last commanded velocity); speed
    and separation monitoring against the person's hand and forearm (inequalities, while a
    person is tracked); table clearance of both gripper frames and of every link's sphere, the
    two arms apart, and manipulability of both gripper frames (inequalities); the relative
    pose of the grippers while an object is held with both; the gripper poses of the arms
    that have a target; the posture of every joint.

    Args:
        model: A model whose controlled joints include both arms.
        solver: QP solver of the cascade.
        table_height: World z of the table top [m].
        gains: Tuning.
        separation: The protective separation distance's parameters.
        transition_s: Time a pose or relative-pose task takes to ramp in or out when
            :meth:`track`, :meth:`release` or :meth:`hold_object` switch it (0: at once)
            [s]; see :mod:`tandem.controller.transition`.
    """

    def __init__(
        self,
        model: RobotModel,
        solver: QPSolver,
        table_height: float,
        gains: DualArmGains = DEFAULT_GAINS,
        separation: SeparationLimits = DEFAULT_SEPARATION,
        transition_s: float = TRANSITION_S,
    ) -> None:
        self.model = model
        self.gains = gains
        self.cascade = Cascade(solver)
        self.separation = SeparationTask(model, limits=separation)
        self.halted = ""
        self.joint_limits = JointLimitTask(margin=gains.joint_margin)
        self.acceleration = AccelerationLimit(gains.max_joint_acceleration, gains.stop_acceleration)
        self._stopping = np.zeros(model.size, dtype=bool)  # joints under an operator's stop
        self.acceleration.stopping = self._stopping
        self.velocity = np.zeros(model.size)  # the last commanded [rad/s]
        self.safety: list[ControlTask] = []
        self.poses: dict[str, PoseTask] = {}
        for arm in ARMS:
            frame = GRIPPER_FRAMES[arm]
            self.safety.append(TableTask(frame, table_height, gains.table_clearance))
            self.safety.append(ManipulabilityTask(model, arm, frame, gains.manipulability_minimum))
            self.poses[arm] = PoseTask(
                frame,
                gain=gains.pose_gain,
                max_linear_speed=gains.max_linear_speed,
                max_angular_speed=gains.max_angular_speed,
            )
        self.safety.append(
            LinkTableTask(
                model, ROBOT_SPHERES, GRIPPER_FRAMES.values(), table_height, gains.table_clearance
            )
        )
        self.safety.append(
            ArmClearanceTask(
                model,
                [sphere for sphere in ROBOT_SPHERES if sphere.arm == "left"],
                [sphere for sphere in ROBOT_SPHERES if sphere.arm == "right"],
                gains.arm_clearance,
            )
        )
        self.relative = RelativePoseTask(
            GRIPPER_FRAMES["left"], GRIPPER_FRAMES["right"], gain=gains.relative_gain
        )
        self.posture = PostureTask(model, model.home(), gain=gains.posture_gain)
        self.tracking: set[str] = set()
        self.holding_with_both = False
        self.transitions = TransitionBlend(self._build(), transition_s)

    def track(self, arm: str, target: pin.SE3, smooth: bool = True) -> None:
        """Drives ``arm``'s gripper frame to ``target`` (world frame); a pose task switched
        on ramps in, unless not ``smooth`` (a hold: braking is never softened). A new
        target of a task already on takes effect at once."""
        self.poses[arm].set_target(target)
        if arm not in self.tracking:
            self.tracking.add(arm)
            self.transitions.switch(self._build(), smooth)

    def release(self, arm: str) -> None:
        """Stops driving ``arm``'s gripper pose (the posture task then moves it); the pose
        task ramps out."""
        if arm in self.tracking:
            self.tracking.discard(arm)
            self.transitions.switch(self._build())

    def hold_object(self, held: bool) -> None:
        """Turns on (capturing the current relative placement) or off the relative-pose task."""
        if held:
            self.relative.capture(self.model)
        if held != self.holding_with_both:
            self.holding_with_both = held
            self.transitions.switch(self._build())

    def rest(self, arm: str, posture: np.ndarray | None = None) -> None:
        """Sets the posture reference of ``arm``'s joints to ``posture`` [rad] (its seven
        joints), or to the home posture when omitted."""
        indices = self.model.arm_indices(arm)
        target = self.posture.target.copy()
        target[indices] = self.model.home()[indices] if posture is None else posture
        self.posture.set_target(target)

    def stop(self, arm: str, stopping: bool = True) -> None:
        """While ``stopping``, ``arm``'s joints may slow towards zero at the stop
        deceleration (an operator's stop); the other limits still apply."""
        self._stopping[self.model.arm_indices(arm)] = stopping

    @property
    def hierarchy(self) -> Hierarchy:
        """The hierarchy of the last switch (the one ramping in, during a transition)."""
        return self.transitions.newest

    def halt(self, reason: str) -> None:
        """A protective stop while ``reason`` is not empty: every step brakes towards zero
        at the stop deceleration."""
        self.halted = reason

    def stopped(self) -> None:
        """The arms were stopped from outside (a stale joint state commanded zero)."""
        self.velocity = np.zeros(self.model.size)

    def step(self, q: np.ndarray, dt: float) -> CascadeResult:
        """Joint velocities [rad/s] at configuration ``q`` [rad] for a step of ``dt`` [s]."""
        self.model.update(q)
        if self.halted:
            velocity = self.acceleration.brake(self.velocity, dt)
            result = CascadeResult(velocity, 0, None, "halted")
        else:
            if self.separation.person is not None:
                reach = np.abs(self.velocity) + self.acceleration.limit * dt
                self.separation.limit_speeds(np.minimum(reach, self.model.velocity_limit))
            result = self.transitions.solve(self.cascade, self.model, dt, self.velocity)
        self.velocity = result.velocity.copy()
        return result

    def _build(self) -> Hierarchy:
        relative = [self.relative] if self.holding_with_both else []
        poses = [self.poses[arm] for arm in ARMS if arm in self.tracking]
        return Hierarchy(
            [[self.separation], self.safety, relative, poses, [self.posture]],
            self.joint_limits,
            self.acceleration,
        )
