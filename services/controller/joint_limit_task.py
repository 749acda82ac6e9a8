"""Joint position limits (inequality, top priority): velocity bounds for every level."""

from __future__ import annotations

import numpy as np

from .model import RobotModel
from .task import InequalityTask, TaskRows

__all__ = ["JointLimitTask"]


class JointLimitTask(InequalityTask):
    """Keeps every joint inside its URDF range, shrunk by ``margin``.

    Each side of each joint is an inequality row with the smooth activation of
    :class:`~tandem.controller.task.InequalityTask`; its bound is further capped so that one
    step of ``dt`` cannot cross the limit, and the result is intersected with the velocity
    limits. The cascade applies these as variable bounds at every level (they are always
    feasible: 0 lies inside them whenever the joint is inside its range).

    Args:
        band: Activation band next to each limit [rad].
        gain: Convergence rate towards the limit inside the band [1/s].
        margin: Distance kept from the URDF limits [rad].
    """

    name = "joint_limits"

    def __init__(self, band: float = 0.2, gain: float = 10.0, margin: float = 0.0) -> None:
        super().__init__(band, gain)
        if margin < 0:
            raise ValueError(f"joint limits: margin {margin} must be >= 0")
        self.margin = margin

    def velocity_bounds(self, model: RobotModel, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint velocity bounds [rad/s] for a step of ``dt`` [s]."""
        vmax = model.velocity_limit
        below = model.q - (model.lower + self.margin)  # margin to the lower limit [rad]
        above = (model.upper - self.margin) - model.q
        if np.minimum(below, above).min() >= self.band >= dt * model.velocity_limit_max:
            return -vmax, vmax  # every row inactive, and no step can reach a limit
        lower, _ = self.bound(below, vmax)
        upper, _ = self.bound(above, vmax)
        lower = np.minimum(np.maximum(np.maximum(lower, -below / dt), -vmax), vmax)
        upper = -np.minimum(np.maximum(np.maximum(upper, -above / dt), -vmax), vmax)
        return lower, np.maximum(upper, lower)

    def error(self, model: RobotModel) -> np.ndarray:
        below = model.q - (model.lower + self.margin)
        above = (model.upper - self.margin) - model.q
        return np.minimum(np.minimum(below, above), 0.0)

    def rows(self, model: RobotModel, dt: float) -> TaskRows:
        """The same bounds as rows on the identity Jacobian (for use below the top level)."""
        lower, upper = self.velocity_bounds(model, dt)
        _, below = self.bound(model.q - (model.lower + self.margin), model.velocity_limit)
        _, above = self.bound((model.upper - self.margin) - model.q, model.velocity_limit)
        return TaskRows(np.eye(model.size), lower, upper, np.maximum(below, above))
