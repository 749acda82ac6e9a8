"""The kinematic backend: commanded velocities integrated within the URDF limits, no physics.

Joints move exactly as commanded (clamped to their position limits), grippers move towards
their set-points at :data:`GRIPPER_RATE_PER_S`, and an object follows the first gripper (or
the hand) that holds it, rigidly. Released objects stay where they were let go.
"""

from __future__ import annotations

import numpy as np

from tandem.baxter import GRIPPERS

from .backend import Backend
from .grasp import HUMAN, GraspEvent
from .kinematics import ARM_JOINT_NAMES, BaxterKinematics
from .scene import Scene
from .spatial import Transform

__all__ = ["GRIPPER_RATE_PER_S", "KinematicBackend"]

GRIPPER_RATE_PER_S = 2.0
MAX_STEP_S = 0.005


class KinematicBackend(Backend):
    """Baxter and the cell as pure kinematics (integration step at most 5 ms)."""

    name = "kinematic"

    def __init__(self, scene: Scene, kinematics: BaxterKinematics | None = None) -> None:
        super().__init__(scene, kinematics)
        self._time_s = 0.0
        self._positions = np.array([scene.home[name] for name in ARM_JOINT_NAMES])
        self._velocities = np.zeros(len(ARM_JOINT_NAMES))
        self._closures = dict.fromkeys(GRIPPERS.values(), 0.0)
        self._objects = {item.name: Transform.from_pose(item.pose) for item in scene.objects}
        self._offsets: dict[str, Transform] = {}  # object -> pose in its carrier's frame

    @property
    def time_s(self) -> float:
        return self._time_s

    def joint_positions(self) -> np.ndarray:
        return self._positions.copy()

    def joint_velocities(self) -> np.ndarray:
        return self._velocities.copy()

    def gripper_closures(self) -> dict[str, float]:
        return dict(self._closures)

    def object_poses(self) -> dict[str, Transform]:
        return dict(self._objects)

    def _hold(self) -> None:
        self._velocities = np.zeros(len(ARM_JOINT_NAMES))

    def _advance(self, duration_s: float) -> None:
        remaining = duration_s
        while remaining > 1e-12:
            step = min(MAX_STEP_S, remaining)
            previous = self._positions
            self._positions = np.clip(
                previous + self.velocity_command * step, self.lower, self.upper
            )
            self._velocities = (self._positions - previous) / step
            for gripper, setpoint in self.closure_setpoints.items():
                closure = self._closures[gripper]
                reach = GRIPPER_RATE_PER_S * step
                self._closures[gripper] = closure + float(
                    np.clip(setpoint - closure, -reach, reach)
                )
            self.hand.step(step)
            self._time_s += step
            remaining -= step
            self._carry()
            self._update_grasps()

    def _carry(self) -> None:
        frames = self._holder_frames()
        for name, offset in self._offsets.items():
            carrier = self.holdings.carrier(name)
            if carrier is not None:
                self._objects[name] = frames[carrier].compose(offset)

    def _on_grasp(self, event: GraspEvent) -> None:
        carrier = self.holdings.carrier(event.object)
        if carrier is None:
            self._offsets.pop(event.object, None)
            return
        frame = self._holder_frames()[carrier]
        self._offsets[event.object] = frame.inverse().compose(self._objects[event.object])

    def _holder_frames(self) -> dict[str, Transform]:
        return {**self.gripper_poses(), HUMAN: self.hand.pose}
