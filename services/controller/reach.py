"""Reachability of a gripper target, checked on the model before a command moves the robot."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from tandem.baxter import ARM_JOINTS, GRIPPER_FRAMES

from .cascade import Cascade
from .dual_arm import DEFAULT_GAINS, DualArmGains
from .errors import ControllerError
from .hierarchy import Hierarchy
from .joint_limit_task import JointLimitTask
from .manipulability_task import ManipulabilityTask
from .model import RobotModel
from .pose_task import PoseTask
from .posture_task import PostureTask
from .solver import QPSolver
from .table_task import TableTask

__all__ = ["Reach", "ReachChecker"]


class Reach(NamedTuple):
    """Outcome of a reachability check.

    Attributes:
        reachable: Whether the gripper got within the tolerances.
        position_error: Remaining distance [m].
        rotation_error: Remaining rotation [rad].
    """

    reachable: bool
    position_error: float
    rotation_error: float


class ReachChecker:
    """Runs the arm's part of the live hierarchy (joint limits, table clearance and
    dexterity, gripper pose with its gain and speed caps, posture towards home, as a moving
    arm's: the gains of
    :class:`~tandem.controller.dual_arm.DualArmGains`) on a private one-arm model from the
    given configuration, in steps of ``step_s``, and reports whether it converges: the
    target is reachable within the joint limits, above the table and without losing
    dexterity, by the controller as it is tuned.

    Args:
        solver: QP solver (its own instance: the checker runs off the control thread).
        table_height: World z of the table top [m].
        position_tolerance: Success distance [m].
        rotation_tolerance: Success rotation [rad].
        iterations: Most steps of the check (each a cascade solve of about 30 us).
        manipulability_minimum: Dexterity threshold; ``gains.manipulability_minimum`` when
            omitted.
        gains: The live hierarchy's tuning.
        step_s: Simulated time of one step [s]; ``iterations * step_s`` is the longest
            motion the check follows (15 s by default: 1 m at the 0.25 m/s cap and the
            settling after it fit several times).

    Raises:
        ControllerError: On tolerances, iterations or a step that are not > 0.
    """

    def __init__(
        self,
        solver: QPSolver,
        table_height: float,
        position_tolerance: float = 2e-3,
        rotation_tolerance: float = 2e-2,
        iterations: int = 150,
        manipulability_minimum: float | None = None,
        gains: DualArmGains = DEFAULT_GAINS,
        step_s: float = 0.1,
    ) -> None:
        if min(position_tolerance, rotation_tolerance, iterations, step_s) <= 0:
            raise ControllerError(
                f"reach check: tolerances {position_tolerance}, {rotation_tolerance},"
                f" iterations {iterations} and step {step_s} must be > 0"
            )
        self.models = {arm: RobotModel(ARM_JOINTS[arm]) for arm in ARM_JOINTS}
        self.cascade = Cascade(solver)
        self.table_height = table_height
        self.position_tolerance = position_tolerance
        self.rotation_tolerance = rotation_tolerance
        self.iterations = iterations
        self.gains = gains
        self.manipulability_minimum = (
            gains.manipulability_minimum
            if manipulability_minimum is None
            else manipulability_minimum
        )
        self.step_s = step_s

    def check(
        self, arm: str, target: pin.SE3, q: np.ndarray, table_height: float | None = None
    ) -> Reach:
        """Whether ``arm``'s gripper can reach ``target`` from its joints ``q`` [rad], above
        the table at ``table_height`` [m] (the checker's by default)."""
        model = self.models[arm]
        table = self.table_height if table_height is None else table_height
        gains, dt = self.gains, self.step_s
        frame = GRIPPER_FRAMES[arm]
        pose = PoseTask(
            frame,
            target,
            gain=gains.pose_gain,
            max_linear_speed=gains.max_linear_speed,
            max_angular_speed=gains.max_angular_speed,
        )
        safety = [
            TableTask(frame, table, gains.table_clearance),
            ManipulabilityTask(model, arm, frame, self.manipulability_minimum),
        ]
        posture = PostureTask(model, model.home(), gains.posture_gain)  # a moving arm's
        hierarchy = Hierarchy(
            [safety, [pose], [posture]], JointLimitTask(margin=gains.joint_margin)
        )
        q = np.asarray(q, dtype=float).copy()
        error = np.full(6, np.inf)
        for _ in range(self.iterations):
            model.update(q)
            error = pose.error(model)
            if (
                np.linalg.norm(error[:3]) < self.position_tolerance
                and np.linalg.norm(error[3:]) < self.rotation_tolerance
            ):
                break
            q = q + self.cascade.solve(hierarchy, model, dt).velocity * dt
        position, rotation = float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))
        ok = position < self.position_tolerance and rotation < self.rotation_tolerance
        return Reach(ok, position, rotation)
