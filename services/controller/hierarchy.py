"""A task hierarchy: joint limits on top, then levels of tasks in strict priority order."""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from .acceleration_limit import AccelerationLimit
from .errors import ControlTaskError
from .joint_limit_task import JointLimitTask
from .task import ControlTask, EqualityTask

__all__ = ["Hierarchy"]


class Hierarchy:
    """Levels of tasks, highest priority first, under the joint limits.

    Args:
        levels: Each level is a sequence of tasks of equal priority; empty levels are dropped.
        joint_limits: The top level, applied as joint velocity bounds at every level (with
            the velocity limits, which are always applied).
        acceleration: Joint acceleration limits, narrowing those bounds around the previous
            step's velocity (when the cascade is given it); None: none.

    Raises:
        ControlTaskError: When a task appears twice.
    """

    def __init__(
        self,
        levels: Sequence[Sequence[ControlTask]],
        joint_limits: JointLimitTask | None = None,
        acceleration: AccelerationLimit | None = None,
    ) -> None:
        self.levels: tuple[tuple[ControlTask, ...], ...] = tuple(
            tuple(level) for level in levels if level
        )
        self.joint_limits = joint_limits or JointLimitTask()
        self.acceleration = acceleration
        # (equality tasks, inequality tasks) of each level, split once rather than per step
        self.partition: tuple[tuple[tuple[ControlTask, ...], tuple[ControlTask, ...]], ...] = tuple(
            (
                tuple(task for task in level if isinstance(task, EqualityTask)),
                tuple(task for task in level if not isinstance(task, EqualityTask)),
            )
            for level in self.levels
        )
        names = [task.name for task in self.tasks()]
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise ControlTaskError(f"hierarchy: tasks {repeated} appear more than once")

    def tasks(self) -> Iterator[ControlTask]:
        """Every task of the levels, in priority order."""
        for level in self.levels:
            yield from level

    def braking(self) -> np.ndarray | None:
        """The joints any task asks to brake at the stop deceleration, as of the tasks' last
        rows (:meth:`ControlTask.braking`); None: none."""
        joints: np.ndarray | None = None
        for task in self.tasks():
            asked = task.braking()
            if asked is not None:
                joints = asked if joints is None else joints | asked
        return joints

    def describe(self) -> str:
        """One line per level, highest first: the task names."""
        bounds = self.joint_limits.name
        if self.acceleration is not None:
            bounds += f", {self.acceleration.name}"
        lines = [f"0: {bounds} (velocity bounds)"]
        lines += [
            f"{index}: {', '.join(task.name for task in level)}"
            for index, level in enumerate(self.levels, start=1)
        ]
        return "\n".join(lines)
