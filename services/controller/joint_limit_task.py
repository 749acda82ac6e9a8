"""Joint position limits (inequality, top priority): velocity bounds for every level."""

from __future__ import annotations

import numpy as np

from .errors import ControlTaskError
from .model import RobotModel
from .task import InequalityTask, TaskRows

__all__ = ["JointLimitTask"]

_Sides = tuple[
    np.ndarray, np.ndarray, list[float], np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]
]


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
            raise ControlTaskError(f"joint limits: margin {margin} must be >= 0")
        self.margin = margin
        self._model: RobotModel | None = None
        self._constants: _Sides | None = None

    def velocity_bounds(self, model: RobotModel, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint velocity bounds [rad/s] for a step of ``dt`` [s].

        Both sides of every joint at once, as margins ``[q - lower; upper - q]`` [rad]. A
        side outside the band has activation 0, so its lowest rate is the velocity limit,
        capped so that one step cannot cross the limit: a few vector operations for all of
        them. The sides inside the band (usually a few) get the activation bound of
        :meth:`~tandem.controller.task.InequalityTask.scalar_bound` in Python floats, which
        costs less than a dozen more NumPy calls on the whole vector.
        """
        selection, offset, limits, negative_limit, limit, free = self._sides(model)
        margin = selection.dot(model.q)
        margin += offset
        band = self.band
        if np.minimum.reduce(margin) >= band >= dt * model.velocity_limit_max:
            return free  # every row inactive, and no step can reach a limit
        step = -1.0 / dt  # the rate that reaches the limit in one step, per radian of margin
        rate = margin * step
        np.maximum(rate, negative_limit, out=rate)
        np.minimum(rate, limit, out=rate)  # a violated limit: back at most at full speed
        inside = np.flatnonzero(margin < band).tolist()
        if inside:
            margins = margin.tolist()
            for side in inside:
                cap = limits[side]
                value = max(self.scalar_bound(margins[side], cap)[0], margins[side] * step)
                rate[side] = cap if value > cap else (-cap if value < -cap else value)
        n = model.size
        lower, upper = rate[:n], -rate[n:]
        return lower, np.maximum(upper, lower)

    def _sides(self, model: RobotModel) -> _Sides:
        """For ``model`` (computed once): the 2n x n map and the offset from ``q`` to the
        margins of both sides, the velocity limit of each side (as floats, negated, and as it
        is), and the bounds far from every limit (the velocity limits)."""
        constants = self._constants
        if constants is None or self._model is not model:
            n = model.size
            limit = np.concatenate((model.velocity_limit, model.velocity_limit))
            constants = (
                np.vstack((np.eye(n), -np.eye(n))),
                np.concatenate((-(model.lower + self.margin), model.upper - self.margin)),
                limit.tolist(),
                -limit,
                limit,
                (-model.velocity_limit, model.velocity_limit.copy()),
            )
            self._model, self._constants = model, constants
        return constants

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
