"""Held objects above the table (inequality): what a gripper carries never goes through it."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from tandem.messages import Geom
from tandem.shapes import lowest_point, reach

from .errors import ControlTaskError
from .model import RobotModel
from .task import InequalityTask, TaskRows, inactive_rows

__all__ = ["HeldTableTask"]


class HeldTableTask(InequalityTask):
    """Keeps the lowest point of every shape of each held object at least ``clearance``
    above the table top.

    One row per shape of a held object, active inside its band (:class:`InequalityTask`):
    the rate of the shape's lowest point's height as the holding gripper moves, the point
    carried rigidly by the gripper frame (``v_z + w_x r_y - w_y r_x``, ``r`` from the frame's
    origin to the point). An object held with both hands has the rows of each gripper. The
    objects and where they are come from :meth:`hold`, every step; an object the description
    gives no shapes for has no rows, nor has one whose origin is higher above the band than
    its shapes reach (nothing is computed for it).

    Args:
        geoms: Object name -> its shapes in its body frame (the backend's description).
        table_height: World z of the table top [m].
        clearance: Gap kept between a held object and the table [m]: 0 lets a part be set
            down on the table.
        band: Activation band above the threshold [m].
        gain: Convergence rate inside the band [1/s].
    """

    def __init__(
        self,
        geoms: Mapping[str, tuple[Geom, ...]],
        table_height: float,
        clearance: float = 0.0,
        band: float = 0.03,
        gain: float = 5.0,
    ) -> None:
        super().__init__(band, gain)
        if not np.isfinite(table_height) or not clearance >= 0:
            raise ControlTaskError(
                f"held table task: table height {table_height}, clearance {clearance}"
            )
        self.name = "table:held"
        self.geoms = dict(geoms)
        self.reach = {name: max(map(reach, shapes), default=0.0) for name, shapes in geoms.items()}
        self.threshold = table_height + clearance
        self.held: dict[str, tuple[str, pin.SE3]] = {}

    def hold(self, held: Mapping[str, tuple[str, pin.SE3]]) -> None:
        """What each gripper frame holds now: frame -> (object, its pose in the world)."""
        self.held = dict(held)

    def _points(self, model: RobotModel) -> list[tuple[str, np.ndarray]]:
        """(holding frame, lowest point [m]) of every shape of every held object that could be
        inside the band."""
        return [
            (frame, lowest_point(geom, pose.rotation, pose.translation))
            for frame, (name, pose) in self.held.items()
            if pose.translation[2] - self.reach.get(name, 0.0) - self.threshold < self.band
            for geom in self.geoms.get(name, ())
        ]

    def error(self, model: RobotModel) -> np.ndarray:
        heights = np.array([point[2] for _, point in self._points(model)])
        return np.minimum(heights - self.threshold, 0.0)

    def rows(self, model: RobotModel, dt: float) -> TaskRows:
        if not self.held:
            return inactive_rows(model.size)
        active = [
            (frame, point)
            for frame, point in self._points(model)
            if point[2] - self.threshold < self.band
        ]
        if not active:
            return inactive_rows(model.size)
        rows = np.empty((len(active), model.size))
        margins = np.empty(len(active))
        for index, (frame, point) in enumerate(active):
            kinematics = model.frame(frame)
            lever = point - kinematics.pose.translation
            jacobian = kinematics.jacobian
            rows[index] = jacobian[2] + lever[1] * jacobian[3] - lever[0] * jacobian[4]
            margins[index] = point[2] - self.threshold
        max_rate = np.abs(rows) @ model.velocity_limit
        lower, activation = self.bound(margins, np.maximum(max_rate, 1e-9))
        return TaskRows(rows, lower, np.full(len(active), np.inf), activation)
