"""End-effector pose (equality): a frame of the robot to a target placement in the world."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .errors import ControlTaskError
from .model import RobotModel
from .task import EqualityTask, TaskRows

__all__ = ["PoseTask", "pose_error", "saturate"]

_ACTIVE = np.ones(6)


class PoseTask(EqualityTask):
    """``frame`` to ``target``: six rows, linear [m/s] then angular [rad/s] in world axes.

    Args:
        frame: Frame name in the model.
        target: Target placement in the world frame; set later with :meth:`set_target`.
        gain: Rate of convergence [1/s] (``1 / dt`` closes the error in one step).
        max_linear_speed: Cap on the commanded frame speed [m/s].
        max_angular_speed: Cap on the commanded angular speed [rad/s].
    """

    def __init__(
        self,
        frame: str,
        target: pin.SE3 | None = None,
        gain: float = 2.0,
        max_linear_speed: float = np.inf,
        max_angular_speed: float = np.inf,
    ) -> None:
        if not gain > 0 or not max_linear_speed > 0 or not max_angular_speed > 0:
            raise ControlTaskError(f"pose task {frame}: gain and speed caps must be > 0")
        self.name = f"pose:{frame}"
        self.frame = frame
        self.gain = gain
        self.max_linear_speed = max_linear_speed
        self.max_angular_speed = max_angular_speed
        self._capped = max_linear_speed < np.inf or max_angular_speed < np.inf
        self.set_target(pin.SE3.Identity() if target is None else target)

    def set_target(self, target: pin.SE3) -> None:
        """Sets the target placement (world frame)."""
        if not (np.all(np.isfinite(target.translation)) and np.all(np.isfinite(target.rotation))):
            raise ControlTaskError(f"{self.name}: target is not finite")
        self.target = target.copy()
        self._position = target.translation.copy()
        self._rotation = target.rotation.copy()

    def error(self, model: RobotModel) -> np.ndarray:
        return pose_error(model.frame_pose(self.frame), self.target)

    def rows(self, model: RobotModel, dt: float) -> TaskRows:
        pose, jacobian = model.frame(self.frame)
        velocity = _error(self._position, self._rotation, pose) * self.gain
        if self._capped:
            velocity = saturate(velocity, self.max_linear_speed, self.max_angular_speed)
        return TaskRows(jacobian, velocity, velocity, _ACTIVE)


def pose_error(current: pin.SE3, target: pin.SE3) -> np.ndarray:
    """(target - current position [m], rotation vector from current to target [rad]), both in
    world axes: the twist that closes the error in unit time, to first order."""
    return _error(target.translation, target.rotation, current)


def _error(position: np.ndarray, rotation: np.ndarray, current: pin.SE3) -> np.ndarray:
    """:func:`pose_error` to the target ``position`` [m] and ``rotation`` (world frame);
    ``ndarray.dot`` is the cheapest 3 x 3 product NumPy offers (``@`` dispatches more)."""
    return np.concatenate(
        (position - current.translation, pin.log3(rotation.dot(current.rotation.T)))
    )


def saturate(twist: np.ndarray, max_linear: float, max_angular: float) -> np.ndarray:
    """``twist`` with its linear and angular parts scaled down to the caps, direction kept."""
    linear = math.sqrt(twist[:3] @ twist[:3])  # np.linalg.norm costs several times more
    angular = math.sqrt(twist[3:] @ twist[3:])
    if linear <= max_linear and angular <= max_angular:
        return twist
    scaled = twist.copy()
    if linear > max_linear:
        scaled[:3] *= max_linear / linear
    if angular > max_angular:
        scaled[3:] *= max_angular / angular
    return scaled
