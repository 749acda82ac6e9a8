"""Joint acceleration limits: how far the commanded velocity may move in one step."""

from __future__ import annotations

import numpy as np

from .errors import ControlTaskError

__all__ = ["ACCELERATION_LIMIT", "STOP_ACCELERATION_LIMIT", "AccelerationLimit"]

ACCELERATION_LIMIT = 4.0
"""Default joint acceleration limit [rad/s^2]. Baxter's URDF and SDK give none; at this rate
a joint stops from 0.6 rad/s, about the fastest the pose task's 0.25 m/s cap asks of an arm
joint, within the separation monitoring's stopping time of 0.15 s."""

STOP_ACCELERATION_LIMIT = 15.0
"""Default deceleration of a stop [rad/s^2]: a joint under a ``stop`` command, or braking for
the person (the separation monitoring's slow-down, a protective stop), may slow towards zero
this fast (from 0.6 rad/s in 40 ms), and speed up no faster than :data:`ACCELERATION_LIMIT`.
A stop trades smoothness for a shorter stopping distance."""


class AccelerationLimit:
    """Bounds each joint's velocity to within ``limit * dt`` of the previous command's.

    Intersected with the joint-limit level's velocity bounds, it applies at every level, so
    no task switch, stop or hold makes the velocity jump. Where the two do not meet (a joint
    limit asks to brake harder than the limit allows), the acceleration limit wins and the
    velocity is the one nearest the joint-limit bounds.

    Joints marked in :attr:`stopping` may in addition slow towards zero at up to
    ``stop_limit``: an operator's stop. So may the joints a task asks to brake in a step
    (``braking`` of :meth:`bounds`: the separation monitoring's protective stop).

    Args:
        limit: [rad/s^2], one for every joint or one per joint.
        stop_limit: [rad/s^2], the stopping joints' deceleration; at least ``limit``.

    Raises:
        ControlTaskError: On a limit that is not finite and > 0, or a stop limit under it.
    """

    name = "acceleration"

    def __init__(
        self,
        limit: float | np.ndarray = ACCELERATION_LIMIT,
        stop_limit: float = STOP_ACCELERATION_LIMIT,
    ) -> None:
        self.limit = np.asarray(limit, dtype=float)
        if self.limit.ndim > 1 or not np.all(np.isfinite(self.limit)) or np.any(self.limit <= 0):
            raise ControlTaskError(f"acceleration limit {limit}: need finite values > 0 rad/s^2")
        if not np.isfinite(stop_limit) or np.any(stop_limit < self.limit):
            raise ControlTaskError(
                f"stop acceleration limit {stop_limit}: need a finite value at least the "
                f"acceleration limit {limit} rad/s^2"
            )
        self.stop_limit = float(stop_limit)
        self.stopping: np.ndarray | None = None  # joints under a stop (bool per joint)
        self.braking: np.ndarray | None = None  # joints a task asked to brake, last step

    def bounds(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        previous: np.ndarray,
        dt: float,
        braking: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``[lower, upper]`` [rad/s] narrowed to within one step of ``previous`` [rad/s];
        the joints of ``braking`` (bool per joint) may slow towards zero as stopping ones."""
        self.braking = braking
        reach = self.limit * dt
        slowest, fastest = previous - reach, previous + reach
        stopping = self._stopping()
        if stopping is not None:  # a stopping joint may also reach the speed nearest 0
            stop_reach = self.stop_limit * dt
            nearest_zero = np.clip(0.0, previous - stop_reach, previous + stop_reach)
            slowest = np.where(stopping, np.minimum(slowest, nearest_zero), slowest)
            fastest = np.where(stopping, np.maximum(fastest, nearest_zero), fastest)
        narrowed_lower = np.minimum(np.maximum(lower, slowest), fastest)
        narrowed_upper = np.maximum(np.minimum(upper, fastest), slowest)
        return narrowed_lower, np.maximum(narrowed_upper, narrowed_lower)

    def brake(self, previous: np.ndarray, dt: float) -> np.ndarray:
        """A protective stop's step from ``previous`` [rad/s]: the velocity nearest zero that
        every joint reaches slowing at the stop limit (and the joints count as braking)."""
        self.braking = np.ones(previous.shape, dtype=bool)
        reach = self.stop_limit * dt
        return np.clip(0.0, previous - reach, previous + reach)

    def ratios(self, velocity: np.ndarray, previous: np.ndarray, dt: float) -> np.ndarray:
        """Each joint's acceleration from ``previous`` to ``velocity`` [rad/s] over ``dt``
        [s], as a share of the limit that applies to it: the stop limit for a joint slowing
        towards zero under a stop or the last :meth:`bounds`' braking, the limit otherwise
        (1: at the limit)."""
        stopping = self._stopping()
        limit = self.limit
        if stopping is not None:
            slowing = (np.abs(velocity) <= np.abs(previous)) & (velocity * previous >= 0)
            limit = np.where(slowing & stopping, self.stop_limit, self.limit)
        return np.abs(velocity - previous) / dt / limit

    def _stopping(self) -> np.ndarray | None:
        """The joints that may slow at the stop limit: under a stop, or braking."""
        if self.braking is None:
            return self.stopping
        if self.stopping is None:
            return self.braking
        return self.stopping | self.braking
