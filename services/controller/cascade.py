"""Strict priorities: one QP per level, each keeping what the levels above achieved."""

from __future__ import annotations

from functools import cache
from typing import NamedTuple

import numpy as np

from .errors import ControllerError
from .hierarchical_solver import HierarchicalProblem, HierarchicalSolver
from .hierarchy import Hierarchy
from .model import RobotModel
from .solver import QPProblem, QPSolver
from .task import ControlTask, TaskRows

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
    """Solves a :class:`Hierarchy` level by level.

    Level ``k`` minimises the squared residual of its equality rows plus the squared slack of
    its inequality rows (``lower <= J x + w <= upper``), subject to the joint velocity bounds
    and to every row of the levels above staying where that level put it: within its own
    bounds if the level met them, else no worse than achieved. Rows whose activation is 0
    are left out, and a level with no row costs nothing.

    With a :class:`HierarchicalSolver` (DAQP) the whole hierarchy is one solver call; its
    rows are normalised to unit norm and regularised by the solver's soft-constraint weight.
    If that call fails, or with any other solver, one QP is solved per level: cost
    ``|J_eq x - r|^2 + |w|^2 + damping * |x|^2``, the rows above kept within
    ``[min(lower, J x_k), max(upper, J x_k)]`` widened by ``tolerance``.

    Args:
        solver: The QP solver.
        damping: Tikhonov regularisation of every level of the level-by-level QPs
            [dimensionless, relative to the task scale]; keeps them strictly convex near
            singularities.
        tolerance: Width added to the kept rows of the level-by-level QPs, so that solver
            round-off in one level cannot make the next infeasible (task units per second).
        native: Use the solver's hierarchical mode when it has one.

    Attributes:
        failures: Steps on which a level's QP failed (the result then stops above it).
        fallbacks: Steps on which the hierarchical call failed and the levels were solved
            one by one instead.
    """

    def __init__(
        self,
        solver: QPSolver,
        damping: float = 1e-6,
        tolerance: float = 1e-7,
        native: bool = True,
    ) -> None:
        if not damping > 0 or not tolerance > 0:
            raise ControllerError(
                f"cascade: damping {damping} and tolerance {tolerance} must be > 0"
            )
        self.solver = solver
        self.damping = damping
        self.tolerance = tolerance
        self.hierarchical = solver if native and isinstance(solver, HierarchicalSolver) else None
        self.failures = 0
        self.fallbacks = 0

    def solve(
        self,
        hierarchy: Hierarchy,
        model: RobotModel,
        dt: float,
        previous: np.ndarray | None = None,
    ) -> CascadeResult:
        """Joint velocities for the configuration of ``model`` and a step of ``dt`` [s];
        ``previous``: the last step's velocities [rad/s], for the hierarchy's acceleration
        limits."""
        if not dt > 0:
            raise ControllerError(f"cascade: dt {dt} must be > 0")
        levels = [_level_rows(level, model, dt) for level in hierarchy.partition]
        lower, upper = hierarchy.joint_limits.velocity_bounds(model, dt)
        if hierarchy.acceleration is not None and previous is not None:
            lower, upper = hierarchy.acceleration.bounds(
                lower, upper, previous, dt, hierarchy.braking()
            )
        if self.hierarchical is not None:
            x = self._solve_at_once(self.hierarchical, levels, lower, upper)
            if x is not None:  # onto the bounds exactly (DAQP meets them to about 1e-6)
                np.maximum(x, lower, out=x)
                return CascadeResult(np.minimum(x, upper, out=x), len(levels), None, "solved")
            self.fallbacks += 1
        return self._solve_by_level(levels, lower, upper)

    def _solve_at_once(
        self,
        solver: HierarchicalSolver,
        levels: list[_Level],
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> np.ndarray | None:
        """Every level in one call of ``solver``; None if it fails."""
        rows, lowers, uppers, shape = [], [lower], [upper], []
        for equalities, inequalities in levels:
            counts = [0, 0]
            for kind, parts in enumerate((equalities, inequalities)):
                for part in parts:
                    rows.append(part.jacobian)
                    lowers.append(part.lower)
                    uppers.append(part.upper)
                    counts[kind] += part.lower.shape[0]
            if equalities or inequalities:
                shape.append((counts[0], counts[1]))
        if not rows:  # nothing active: stay still (or back inside a violated limit)
            return np.minimum(np.maximum(0.0, lower), upper)
        problem = HierarchicalProblem(
            np.concatenate(rows), np.concatenate(lowers), np.concatenate(uppers), tuple(shape)
        )
        return solver.solve_hierarchy(problem).x

    def _solve_by_level(
        self, levels: list[_Level], lower: np.ndarray, upper: np.ndarray
    ) -> CascadeResult:
        n = lower.shape[0]
        x = np.minimum(np.maximum(0.0, lower), upper)  # zero, unless a limit is violated
        kept: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        last = len(levels)
        for index, (equalities, inequalities) in enumerate(levels, start=1):
            if not equalities and not inequalities:
                continue
            equality = _stack(equalities, equality=True)
            inequality = _stack(inequalities, equality=False)
            solution = self.solver.solve(self._problem(n, equality, inequality, lower, upper, kept))
            if solution.x is None:
                self.failures += 1
                x = np.minimum(np.maximum(x, lower), upper)
                return CascadeResult(x, index - 1, index, solution.status)
            x = solution.x[:n]
            if index < last:
                for rows in (equality, inequality):
                    if rows is not None:
                        jacobian, row_lower, row_upper = rows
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
        slacks = 0 if inequality is None else inequality[0].shape[0]
        size = n + slacks
        if equality is not None:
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
        if inequality is not None:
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


_Rows = tuple[np.ndarray, np.ndarray, np.ndarray] | None


_Level = tuple[list[TaskRows], list[TaskRows]]


def _level_rows(
    level: tuple[tuple[ControlTask, ...], tuple[ControlTask, ...]], model: RobotModel, dt: float
) -> _Level:
    """The rows of the equality tasks and the active rows of the inequality tasks of one
    level (given as its equality and inequality tasks)."""
    equality_tasks, inequality_tasks = level
    equalities = [task.rows(model, dt) for task in equality_tasks]
    inequalities: list[TaskRows] = []
    for task in inequality_tasks:
        rows = task.rows(model, dt)
        activation = rows.activation
        if activation.shape[0] == 1:  # one row (table, dexterity): no NumPy reduction
            if activation[0] > 0.0:
                inequalities.append(rows)
        elif activation.max() > 0.0:
            active = activation > 0.0
            if not active.all():
                rows = TaskRows(
                    rows.jacobian[active], rows.lower[active], rows.upper[active], _EMPTY
                )
            inequalities.append(rows)
    return equalities, inequalities


def _stack(parts: list[TaskRows], equality: bool) -> _Rows:
    """(Jacobian, reference, reference) of equality rows or (Jacobian, lower, upper) of
    inequality rows, stacked; None for no row."""
    if not parts:
        return None
    if len(parts) == 1:
        jacobian, lower, upper, _ = parts[0]
        return jacobian, lower, lower if equality else upper
    jacobian = np.concatenate([part.jacobian for part in parts])
    lower = np.concatenate([part.lower for part in parts])
    upper = lower if equality else np.concatenate([part.upper for part in parts])
    return jacobian, lower, upper
