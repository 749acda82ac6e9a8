"""Reachability of a gripper target, checked on the model before a command moves the robot."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from tandem.baxter import ARM_JOINTS, GRIPPER_FRAMES

from .cascade import Cascade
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
    """Runs the arm's strict hierarchy (joint limits, table and dexterity, gripper pose,
    posture) on a private one-arm model from the current configuration, in large steps, and
    reports whether it converges: the target is reachable within the joint limits, above the
    table and without losing dexterity.

    Args:
        solver: QP solver (its own instance: the checker runs on the service thread).
        table_height: World z of the table top [m].
        position_tolerance: Success distance [m].
        rotation_tolerance: Success rotation [rad].
        iterations: Steps of the check (each a cascade solve of about 30 us).
        manipulability_minimum: Dexterity threshold, as in the live hierarchy.
    """

    def __init__(
        self,
        solver: QPSolver,
        table_height: float,
        position_tolerance: float = 2e-3,
        rotation_tolerance: float = 2e-2,
        iterations: int = 150,
        manipulability_minimum: float = 0.01,
    ) -> None:
        self.models = {arm: RobotModel(ARM_JOINTS[arm]) for arm in ARM_JOINTS}
        self.cascade = Cascade(solver)
        self.table_height = table_height
        self.position_tolerance = position_tolerance
        self.rotation_tolerance = rotation_tolerance
        self.iterations = iterations
        self.manipulability_minimum = manipulability_minimum

    def check(self, arm: str, target: pin.SE3, q: np.ndarray) -> Reach:
        """Whether ``arm``'s gripper can reach ``target`` from its joints ``q`` [rad]."""
        model = self.models[arm]
        dt = 0.05
        frame = GRIPPER_FRAMES[arm]
        pose = PoseTask(frame, target, gain=0.5 / dt)
        safety = [
            TableTask(frame, self.table_height, clearance=0.0),
            ManipulabilityTask(model, arm, frame, self.manipulability_minimum),
        ]
        hierarchy = Hierarchy(
            [safety, [pose], [PostureTask(model, q, 0.1)]], JointLimitTask(band=0.1, gain=0.5 / dt)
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
