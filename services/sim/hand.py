"""The simulated human hand: moves towards its target pose at a bounded speed."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from tandem.messages import Pose

from .spatial import Transform

__all__ = ["HAND_SPEED_M_S", "HandMotion"]

HAND_SPEED_M_S = 0.5


class HandMotion:
    """Pose of the hand and its target; the orientation turns in step with the translation.

    Args:
        pose: Initial pose (x, y, z [m], qw, qx, qy, qz) in the world frame.
        speed_m_s: Translation speed towards the target [m/s].
    """

    def __init__(self, pose: Pose, speed_m_s: float = HAND_SPEED_M_S) -> None:
        if not speed_m_s > 0:
            raise ValueError(f"speed_m_s must be positive, got {speed_m_s}")
        self.speed_m_s = speed_m_s
        self.pose = Transform.from_pose(pose)
        self.target = self.pose

    def move_to(self, pose: Pose) -> None:
        """Sets the target pose."""
        self.target = Transform.from_pose(pose)

    def step(self, duration_s: float) -> Transform:
        """Moves for ``duration_s`` [s]; returns the new pose."""
        if self.pose is self.target:
            return self.pose
        offset = self.target.position - self.pose.position
        distance = float(np.linalg.norm(offset))
        reach = self.speed_m_s * duration_s
        if distance <= reach:
            self.pose = self.target
            return self.pose
        fraction = reach / distance
        start = pin.Quaternion(self.pose.rotation)
        end = pin.Quaternion(self.target.rotation)
        rotation = start.slerp(fraction, end).toRotationMatrix()
        self.pose = Transform(self.pose.position + fraction * offset, rotation)
        return self.pose
