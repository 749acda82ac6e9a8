"""Relative pose of the two hands (equality): an object held with both keeps its shape."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import ControlTaskError
from .model import RobotModel
from .pose_task import pose_error
from .task import EqualityTask, TaskRows

__all__ = ["RelativePoseTask"]


class RelativePoseTask(EqualityTask):
    """Keeps frame ``follower`` at placement ``relative`` in frame ``leader``.

    The six rows are the error of ``follower`` from ``leader * relative`` (position [m/s],
    rotation [rad/s], world axes); their Jacobian involves both arms, so the QP shares the
    correction between them.

    Args:
        leader: Reference frame (e.g. ``left_gripper``).
        follower: Frame kept relative to it (e.g. ``right_gripper``).
        relative: Placement of ``follower`` in ``leader``; :meth:`capture` sets it from the
            current configuration.
        gain: Rate of convergence [1/s].
    """

    def __init__(
        self, leader: str, follower: str, relative: pin.SE3 | None = None, gain: float = 5.0
    ) -> None:
        if leader == follower or not gain > 0:
            raise ControlTaskError(
                f"relative pose {leader}->{follower}: need two frames and gain > 0"
            )
        self.name = f"relative:{leader}->{follower}"
        self.leader = leader
        self.follower = follower
        self.gain = gain
        self.relative = pin.SE3.Identity() if relative is None else relative.copy()

    def capture(self, model: RobotModel) -> None:
        """Holds the relative placement the two frames have now."""
        self.relative = model.frame_pose(self.leader).actInv(model.frame_pose(self.follower))

    def error(self, model: RobotModel) -> np.ndarray:
        desired = model.frame_pose(self.leader) * self.relative
        return pose_error(model.frame_pose(self.follower), desired)

    def rows(self, model: RobotModel, dt: float) -> TaskRows:
        leader_pose, leader_jacobian = model.frame(self.leader)
        follower_pose, follower_jacobian = model.frame(self.follower)
        desired = leader_pose * self.relative
        lever = desired.translation - leader_pose.translation  # leader origin -> desired origin
        jacobian = follower_jacobian - leader_jacobian
        jacobian[:3] += pin.skew(lever) @ leader_jacobian[3:]
        velocity = pose_error(follower_pose, desired)
        velocity *= self.gain
        return TaskRows(jacobian, velocity, velocity, _ACTIVE)


_ACTIVE = np.ones(6)
