"""Posture (equality, lowest level): joints towards a reference configuration."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import ControlTaskError
from .model import RobotModel
from .task import EqualityTask, TaskRows

__all__ = ["PostureTask"]


class PostureTask(EqualityTask):
    """Joints ``joints`` (all controlled joints by default) towards ``target`` [rad].

    Args:
        model: The model the task is for (fixes the joint order).
        target: Reference configuration, one value per controlled joint [rad].
        gain: Rate of convergence [1/s].
        joints: Names of the joints the task acts on.
    """

    def __init__(
        self,
        model: RobotModel,
        target: np.ndarray,
        gain: float = 1.0,
        joints: Sequence[str] | None = None,
    ) -> None:
        if not gain > 0:
            raise ControlTaskError(f"posture: gain {gain} must be > 0")
        self.indices = np.array(
            [model.index(joint) for joint in joints] if joints else range(model.size)
        )
        self.name = "posture" if joints is None else f"posture:{joints[0]}..{joints[-1]}"
        self.gain = gain
        self._selection = np.eye(model.size)[self.indices]
        self._every_joint = joints is None
        self._active = np.ones(self.indices.shape[0])
        self.set_target(target)

    def set_target(self, target: np.ndarray) -> None:
        """Sets the reference configuration [rad] (one value per controlled joint)."""
        target = np.asarray(target, dtype=float)
        if target.shape != (self._selection.shape[1],) or not np.all(np.isfinite(target)):
            raise ControlTaskError(
                f"{self.name}: target needs {self._selection.shape[1]} finite values"
            )
        self.target = target.copy()

    def error(self, model: RobotModel) -> np.ndarray:
        error = self.target - model.q
        return error if self._every_joint else error[self.indices]

    def rows(self, model: RobotModel, dt: float) -> TaskRows:
        velocity = self.error(model)
        velocity *= self.gain
        return TaskRows(self._selection, velocity, velocity, self._active)
