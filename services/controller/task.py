"""What every task of the hierarchy computes: rows of a velocity-level constraint."""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import cache
from typing import NamedTuple

import numpy as np

from .errors import ControlTaskError
from .model import RobotModel

__all__ = [
    "ControlTask",
    "EqualityTask",
    "InequalityTask",
    "TaskRows",
    "inactive_rows",
    "smooth_step",
]


class TaskRows(NamedTuple):
    """A task linearised at the current configuration: ``lower <= J qdot <= upper``.

    Attributes:
        jacobian: m x n task Jacobian over the controlled joints.
        lower: Lower bound on the task velocity (task units per second).
        upper: Upper bound on the task velocity; equal to ``lower`` for an equality task.
        activation: Per row in [0, 1]: 0 = the row cannot bind and is left out of the QP.
    """

    jacobian: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    activation: np.ndarray


class ControlTask(ABC):
    """A task of the hierarchy; :meth:`rows` is called once per control step."""

    name: str

    @abstractmethod
    def rows(self, model: RobotModel, dt: float) -> TaskRows:
        """The task's rows at ``model``'s current configuration, for a step of ``dt`` [s]."""

    @abstractmethod
    def error(self, model: RobotModel) -> np.ndarray:
        """The task error at ``model``'s configuration (0 when the task is satisfied)."""

    def braking(self) -> np.ndarray | None:
        """Joints (a bool per joint) that this task, as of its last :meth:`rows`, asks to
        slow towards zero at the stop deceleration: a protective stop (None: none)."""
        return None


class EqualityTask(ControlTask):
    """Drives its error to zero: ``J qdot = gain * error`` (saturated), activation 1."""


class InequalityTask(ControlTask):
    """Keeps a scalar function of the configuration on one side of a threshold.

    Each row ``value >= minimum`` is active in the band ``[minimum, minimum + band]`` with a
    smooth activation ``a`` (:func:`smooth_step`): its lower bound on the rate of the value,
    ``-(1 - a) * max_rate - a * gain * (value - minimum)``, is ``-max_rate`` (it cannot bind)
    at the edge of the band, 0 on the threshold and positive (back to the safe side) beyond
    it. The bound moves continuously with the configuration, so the commanded velocity never
    jumps when a row switches on or off.

    Args:
        band: Width of the activation band (task units).
        gain: Convergence rate towards the threshold inside the band [1/s].
    """

    def __init__(self, band: float, gain: float) -> None:
        if not band > 0 or not gain > 0:
            raise ControlTaskError(
                f"{type(self).__name__}: band {band} and gain {gain} must be > 0"
            )
        self.band = band
        self.gain = gain

    def bound(self, margin: np.ndarray, max_rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower bound on the rate of ``value`` and activation, from ``margin = value -
        minimum`` and the largest rate the velocity limits allow (``max_rate``, > 0)."""
        activation = smooth_step(1.0 - margin / self.band)
        lower = activation * (max_rate - self.gain * margin) - max_rate
        return lower, activation

    def scalar_bound(self, margin: float, max_rate: float) -> tuple[float, float]:
        """:meth:`bound` of a single row in Python floats (NumPy's per-call cost dwarfs the
        arithmetic of a one-element array)."""
        t = min(max(1.0 - margin / self.band, 0.0), 1.0)
        activation = t * t * (3.0 - 2.0 * t)
        return activation * (max_rate - self.gain * margin) - max_rate, activation


def smooth_step(t: np.ndarray) -> np.ndarray:
    """``3t^2 - 2t^3`` on [0, 1], 0 below, 1 above: continuous with its first derivative."""
    t = np.minimum(np.maximum(t, 0.0), 1.0)  # np.clip costs several times more here
    return t * t * (3.0 - 2.0 * t)


@cache
def inactive_rows(size: int) -> TaskRows:
    """One row that cannot bind (activation 0) over ``size`` joints: an inequality task with
    nothing to bound now (shared arrays: read-only)."""
    return TaskRows(np.zeros((1, size)), np.full(1, -np.inf), np.full(1, np.inf), np.zeros(1))
