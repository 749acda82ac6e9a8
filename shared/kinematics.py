"""Baxter's links in the world frame, from joint states: forward kinematics with Pinocchio
for the services that only show the robot (recordings, the console)."""

from __future__ import annotations

import pinocchio as pin

from tandem.baxter import urdf_path
from tandem.messages import JointState

__all__ = ["BaxterLinks"]


class BaxterLinks:
    """Baxter's links in the world frame from joint states (the URDF's root is the world's
    origin, as in the controller's and the simulator's models)."""

    def __init__(self) -> None:
        self.model = pin.buildModelFromUrdf(str(urdf_path()))
        self.data = self.model.createData()
        self.q = pin.neutral(self.model)
        self.links = [
            (index, frame.name)
            for index, frame in enumerate(self.model.frames)
            if frame.type == pin.FrameType.BODY
        ]
        self._index = {
            name: self.model.joints[self.model.getJointId(name)].idx_q
            for name in self.model.names[1:]
            if self.model.joints[self.model.getJointId(name)].nq == 1
        }

    def poses(self, state: JointState) -> list[tuple[str, pin.SE3]]:
        """(link, pose in the world) of every link; joints the model lacks are ignored,
        those the state lacks keep their last value (neutral at first)."""
        for name, position in zip(state.names, state.positions, strict=True):
            index = self._index.get(name)
            if index is not None:
                self.q[index] = position
        pin.framesForwardKinematics(self.model, self.data, self.q)
        return [(name, self.data.oMf[index]) for index, name in self.links]
