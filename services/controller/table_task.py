"""End effector above the table (inequality)."""

from __future__ import annotations

import numpy as np

from .errors import ControlTaskError
from .model import RobotModel
from .task import InequalityTask, TaskRows

__all__ = ["TableTask"]


class TableTask(InequalityTask):
    """Keeps the origin of ``frame`` at least ``clearance`` above the table top.

    Args:
        frame: Frame name (a gripper frame).
        table_height: World z of the table top [m].
        clearance: Height kept above it [m].
        band: Activation band above the threshold [m].
        gain: Convergence rate inside the band [1/s].
    """

    def __init__(
        self,
        frame: str,
        table_height: float,
        clearance: float = 0.02,
        band: float = 0.05,
        gain: float = 5.0,
    ) -> None:
        super().__init__(band, gain)
        if not np.isfinite(table_height) or clearance < 0:
            raise ControlTaskError(
                f"table task {frame}: table height {table_height}, clearance {clearance}"
            )
        self.name = f"table:{frame}"
        self.frame = frame
        self.minimum = table_height + clearance

    def error(self, model: RobotModel) -> np.ndarray:
        return np.minimum(model.frame_pose(self.frame).translation[2:3] - self.minimum, 0.0)

    def rows(self, model: RobotModel, dt: float) -> TaskRows:
        pose, jacobian = model.frame(self.frame)
        row = jacobian[2:3]
        margin = float(pose.translation[2]) - self.minimum
        if margin >= self.band:  # inactive: bounds nothing
            return TaskRows(row, _UNBOUNDED_BELOW, _UNBOUNDED, _INACTIVE)
        max_rate = float(np.abs(row[0]) @ model.velocity_limit)
        lower, activation = self.scalar_bound(margin, max_rate)
        return TaskRows(row, np.array([lower]), _UNBOUNDED, np.array([activation]))


_UNBOUNDED = np.full(1, np.inf)
_UNBOUNDED_BELOW = np.full(1, -np.inf)
_INACTIVE = np.zeros(1)
