"""Strict priorities: one QP per level, each keeping what the levels above achieved."""

from __future__ import annotations

from functools import cache
from typing import NamedTuple

import numpy as np

from .hierarchy import Hierarchy
from .model import RobotModel
from .solver import QPProblem, QPSolver
from .task import EqualityTask, Task, TaskRows

__all__ = ["Cascade", "CascadeResult"]


class CascadeResult(NamedTuple):
    """One control step.

    Attributes:
        velocity: Joint velocities [rad/s], inside the bounds of the joint-limit level.
        solved_levels: Levels solved (all of them unless a QP failed).
        failed_level: Index (1-based, as in :meth:`Hierarchy.describe`) of the level whose QP
            failed, if any; the velocity is then the solution of the levels above it.
        status: The failing solver's status, or ``solved``.
    """

    velocity: np.ndarray
    solved_levels: int
    failed_level: int | None
    status: str


class Cascade:
    """Solves a :class:`Hierarchy` level by level with one QP solver.

    Level ``k`` minimises the squared residual of its equality rows plus the squared slack of
    its inequality rows (``lower <= J x + w <= upper``), plus ``damping * |x|^2``, subject to
    the joint velocity bounds and to every row of the levels above staying where that level
    put it: within its own bounds if the level met them, else no worse than achieved
    (``[min(lower, J x_k), max(upper, J x_k)]``). Rows whose activation is 0 are left out,
    and a level with no row costs nothing.

    Args:
        solver: The QP solver.
        damping: Tikhonov regularisation of every level [dimensionless, relative to the task
            scale]; keeps the QPs strictly convex near singularities.
        tolerance: Width added to the kept rows, so that solver round-off in one level cannot
            make the next infeasible (task units per second).
    """

    def __init__(self, solver: QPSolver, damping: float = 1e-6, tolerance: float = 1e-7) -> None:
        if not damping > 0 or not tolerance > 0:
            raise ValueError(f"cascade: damping {damping} and tolerance {tolerance} must be > 0")
        self.solver = solver
        self.damping = damping
        self.tolerance = tolerance
        self.failures = 0

    def solve(self, hierarchy: Hierarchy, model: RobotModel, dt: float) -> CascadeResult:
        """Joint velocities for the configuration of ``model`` and a step of ``dt`` [s]."""
        if not dt > 0:
            raise ValueError(f"cascade: dt {dt} must be > 0")
        n = model.size
        lower, upper = hierarchy.joint_limits.velocity_bounds(model, dt)
        x = np.minimum(np.maximum(0.0, lower), upper)  # zero, unless a limit is violated
        kept: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        last = len(hierarchy.levels)
        for index, level in enumerate(hierarchy.levels, start=1):
            equality, inequality = _level_rows(level, model, dt)
            if equality is None and inequality is None:
                continue
            solution = self.solver.solve(self._problem(n, equality, inequality, lower, upper, kept))
            if solution.x is None:
                self.failures += 1
                x = np.minimum(np.maximum(x, lower), upper)
                return CascadeResult(x, index - 1, index, solution.status)
            x = solution.x[:n]
            if index < last:
                for jacobian, row_lower, row_upper in (equality, inequality):
                    if jacobian is not None:
                        achieved = jacobian @ x
                        kept.append(
                            (
                                jacobian,
                                np.minimum(row_lower, achieved) - self.tolerance,
                                np.maximum(row_upper, achieved) + self.tolerance,
                            )
                        )
        # The solver meets the bounds to its tolerance (DAQP: about 1e-7); the limits are
        # never exceeded, so the answer is projected onto them exactly.
        return CascadeResult(np.minimum(np.maximum(x, lower), upper), last, None, "solved")

    def _problem(
        self,
        n: int,
        equality: _Rows,
        inequality: _Rows,
        lower: np.ndarray,
        upper: np.ndarray,
        kept: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    ) -> QPProblem:
        """The QP of one level: variables x, then one slack per inequality row."""
        slacks = 0 if inequality[0] is None else inequality[0].shape[0]
        size = n + slacks
        if equality[0] is not None:
            jacobian, reference, _ = equality
            hessian = jacobian.T @ jacobian
            hessian.flat[:: n + 1] += self.damping
            linear = -(reference @ jacobian)
        else:
            hessian, linear = self.damping * np.eye(n), np.zeros(n)
        if not slacks and len(kept) < 2:
            G, g_low, g_up = kept[0] if kept else (_empty_rows(size), _EMPTY, _EMPTY)
            return QPProblem(
                hessian, linear, _empty_rows(size), _EMPTY, G, g_low, g_up, lower, upper
            )
        kept_rows = [rows for rows, _, _ in kept]
        g_lower = [row_lower for _, row_lower, _ in kept]
        g_upper = [row_upper for _, _, row_upper in kept]
        if slacks:
            jacobian, row_lower, row_upper = inequality
            hessian = np.block(
                [[hessian, np.zeros((n, slacks))], [np.zeros((slacks, n)), np.eye(slacks)]]
            )
            linear = np.concatenate((linear, np.zeros(slacks)))
            kept_rows = [np.hstack((jacobian, np.eye(slacks)))] + [
                np.hstack((rows, np.zeros((rows.shape[0], slacks)))) for rows in kept_rows
            ]
            g_lower.insert(0, row_lower)
            g_upper.insert(0, row_upper)
            free = np.full(slacks, np.inf)
            lower, upper = np.concatenate((lower, -free)), np.concatenate((upper, free))
        G, g_low, g_up = np.concatenate(kept_rows), np.concatenate(g_lower), np.concatenate(g_upper)
        return QPProblem(hessian, linear, _empty_rows(size), _EMPTY, G, g_low, g_up, lower, upper)


_EMPTY = np.zeros(0)


@cache
def _empty_rows(size: int) -> np.ndarray:
    return np.zeros((0, size))


_Rows = tuple[np.ndarray, np.ndarray, np.ndarray] | tuple[None, None, None]


def _level_rows(level: tuple[Task, ...], model: RobotModel, dt: float) -> tuple[_Rows, _Rows]:
    """(Jacobian, reference, reference) of the equality rows and (Jacobian, lower, upper) of
    the active inequality rows of one level; ``(None, None, None)`` for a part with no row."""
    equalities: list[TaskRows] = []
    inequalities: list[TaskRows] = []
    for task in level:
        rows = task.rows(model, dt)
        if isinstance(task, EqualityTask):
            equalities.append(rows)
        elif rows.activation.max() > 0.0:
            active = rows.activation > 0.0
            if not active.all():
                rows = TaskRows(
                    rows.jacobian[active], rows.lower[active], rows.upper[active], _EMPTY
                )
            inequalities.append(rows)
    return _stack(equalities, equality=True), _stack(inequalities, equality=False)


def _stack(parts: list[TaskRows], equality: bool) -> _Rows:
    if not parts:
        return None, None, None
    if len(parts) == 1:
        jacobian, lower, upper, _ = parts[0]
        return jacobian, lower, lower if equality else upper
    jacobian = np.concatenate([part.jacobian for part in parts])
    lower = np.concatenate([part.lower for part in parts])
    upper = lower if equality else np.concatenate([part.upper for part in parts])
    return jacobian, lower, upper
