"""Baxter's kinematics from its URDF (Pinocchio): joint limits and gripper frame poses.

Both backends use it: the kinematic one to integrate and to find what a gripper holds, the
MuJoCo one to describe its joints with the URDF's limits. Joints are addressed by name.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from typing import NamedTuple

import pinocchio as pin

from tandem.baxter import ARM_JOINTS, ARMS, GRIPPER_FRAMES, HAND_FRAMES, urdf_path

from .spatial import Transform

__all__ = ["ARM_JOINT_NAMES", "BaxterKinematics", "JointLimit"]

ARM_JOINT_NAMES: tuple[str, ...] = ARM_JOINTS["left"] + ARM_JOINTS["right"]


class JointLimit(NamedTuple):
    """Limits of one joint from the URDF: positions [rad], velocity [rad/s]."""

    name: str
    lower: float
    upper: float
    velocity: float


class BaxterKinematics:
    """Forward kinematics of Baxter's 14 arm joints (other joints at zero)."""

    def __init__(self) -> None:
        self.model = _model()
        self.data = self.model.createData()
        self._q_index = {
            name: self.model.idx_qs[self.model.getJointId(name)] for name in ARM_JOINT_NAMES
        }
        self._frames = {
            frame: self.model.getFrameId(frame)
            for frame in (*GRIPPER_FRAMES.values(), *HAND_FRAMES.values())
        }
        self.frame_names: tuple[str, ...] = tuple(self._frames)
        self.limits: tuple[JointLimit, ...] = tuple(
            JointLimit(
                name,
                float(self.model.lowerPositionLimit[index]),
                float(self.model.upperPositionLimit[index]),
                float(self.model.velocityLimit[self.model.idx_vs[self.model.getJointId(name)]]),
            )
            for name, index in self._q_index.items()
        )

    def frame_poses(self, positions: Mapping[str, float]) -> dict[str, Transform]:
        """Pose of every reported frame (grippers, hands) for arm joint ``positions`` [rad]."""
        q = pin.neutral(self.model)
        for name, value in positions.items():
            q[self._q_index[name]] = value
        pin.framesForwardKinematics(self.model, self.data, q)
        return {
            frame: Transform(
                self.data.oMf[index].translation.copy(), self.data.oMf[index].rotation.copy()
            )
            for frame, index in self._frames.items()
        }

    def gripper_poses(self, positions: Mapping[str, float]) -> dict[str, Transform]:
        """Pose of each gripper frame (``left_gripper``, ``right_gripper``)."""
        poses = self.frame_poses(positions)
        return {GRIPPER_FRAMES[arm]: poses[GRIPPER_FRAMES[arm]] for arm in ARMS}


@cache
def _model() -> pin.Model:
    return pin.buildModelFromUrdf(str(urdf_path()))
