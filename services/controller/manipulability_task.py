"""Arm dexterity (inequality): manipulability of a hand frame above a threshold."""

from __future__ import annotations

import math

import numpy as np

from tandem.baxter import ARM_JOINTS

from .errors import ControlTaskError
from .model import RobotModel
from .task import InequalityTask, TaskRows

__all__ = ["ManipulabilityTask", "manipulability"]


class ManipulabilityTask(InequalityTask):
    """Keeps Yoshikawa's manipulability ``sqrt(det(J J^T))`` of ``frame`` above ``minimum``.

    ``J`` is the frame's 6 x 7 Jacobian over its arm. The row is the analytic gradient of the
    measure (the derivative of each Jacobian column of a serial chain is a cross product of
    columns), so the task costs one Jacobian per step.

    Args:
        model: The model (all seven joints of ``arm`` must be controlled).
        arm: ``left`` or ``right``.
        frame: Frame of that arm.
        minimum: Threshold of the measure (same units as ``sqrt(det(J J^T))``).
        band: Activation band above the threshold.
        gain: Convergence rate inside the band [1/s].
    """

    def __init__(
        self,
        model: RobotModel,
        arm: str,
        frame: str,
        minimum: float = 0.01,
        band: float = 0.005,
        gain: float = 5.0,
    ) -> None:
        super().__init__(band, gain)
        if not minimum > 0:
            raise ControlTaskError(f"manipulability {frame}: minimum {minimum} must be > 0")
        model.frame_id(frame)
        self.name = f"manipulability:{frame}"
        self.frame = frame
        self.minimum = minimum
        self.chain = np.array([model.index(joint) for joint in ARM_JOINTS[arm]])
        # the arm's Jacobian columns: a view when they are contiguous (the usual case)
        first = int(self.chain[0])
        contiguous = bool((self.chain == np.arange(first, first + self.chain.shape[0])).all())
        self._zero: np.ndarray | None = None
        self._columns = slice(first, first + self.chain.shape[0]) if contiguous else self.chain

    def error(self, model: RobotModel) -> np.ndarray:
        jacobian = model.frame(self.frame).jacobian[:, self._columns]
        return np.minimum(np.array([manipulability(jacobian)]) - self.minimum, 0.0)

    def value_and_gradient(self, model: RobotModel) -> tuple[float, np.ndarray]:
        """The measure and its gradient over the controlled joints (zero off the arm)."""
        jacobian = model.frame(self.frame).jacobian[:, self._columns]
        value = manipulability(jacobian)
        return value, self._gradient(model, jacobian, value)

    def _gradient(self, model: RobotModel, jacobian: np.ndarray, value: float) -> np.ndarray:
        # d(mu)/dq_k = mu <P, dJ/dq_k>, P = (J J^T)^-1 J. For a serial chain, column i of
        # dJ/dq_k is (w_k x v_i, w_k x w_i) for k <= i and (w_i x v_k, 0) for k > i; with
        # a.(b x c) = b.(c x a) the sum over i collapses to prefix and suffix sums:
        # d(mu)/dq_k = mu (w_k . sum_{i>=k} (w_i x Pw_i + v_i x Pv_i) + v_k . sum_{i<k} Pv_i x w_i)
        linear, angular = jacobian[:3], jacobian[3:]
        projected = np.linalg.solve(jacobian @ jacobian.T, jacobian)
        p_linear, p_angular = projected[:3], projected[3:]
        after = _cross(angular, p_angular) + _cross(linear, p_linear)
        suffix = np.cumsum(after[:, ::-1], axis=1)[:, ::-1]
        before = _cross(p_linear, angular)
        prefix = np.cumsum(before, axis=1) - before
        gradient = np.zeros(model.size)
        gradient[self.chain] = value * (
            (angular * suffix).sum(axis=0) + (linear * prefix).sum(axis=0)
        )
        return gradient

    def rows(self, model: RobotModel, dt: float) -> TaskRows:
        jacobian = model.frame(self.frame).jacobian[:, self._columns]
        value = manipulability(jacobian)
        margin = value - self.minimum
        if margin >= self.band:  # inactive: the gradient is not needed, bounds nothing
            return TaskRows(self._zero_row(model), _UNBOUNDED_BELOW, _UNBOUNDED, _INACTIVE)
        gradient = self._gradient(model, jacobian, value)
        max_rate = float(np.abs(gradient) @ model.velocity_limit)
        lower, activation = self.scalar_bound(margin, max_rate)
        return TaskRows(gradient[None, :], np.array([lower]), _UNBOUNDED, np.array([activation]))

    def _zero_row(self, model: RobotModel) -> np.ndarray:
        if self._zero is None or self._zero.shape[1] != model.size:
            self._zero = np.zeros((1, model.size))
        return self._zero


_UNBOUNDED = np.full(1, np.inf)
_UNBOUNDED_BELOW = np.full(1, -np.inf)
_INACTIVE = np.zeros(1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Column-wise cross product of two 3 x k arrays (np.cross is slow on small arrays)."""
    return a[_NEXT] * b[_LAST] - a[_LAST] * b[_NEXT]


_NEXT = [1, 2, 0]
_LAST = [2, 0, 1]


def manipulability(jacobian: np.ndarray) -> float:
    """Yoshikawa's measure ``sqrt(det(J J^T))`` of a Jacobian (0 at a singularity)."""
    return math.sqrt(max(float(np.linalg.det(jacobian @ jacobian.T)), 0.0))
