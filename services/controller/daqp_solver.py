"""DAQP (Arnström, Bemporad, Axehill): a dual active-set solver, exact on small dense QPs."""

from __future__ import annotations

import daqp
import numpy as np

from .hierarchical_solver import HierarchicalProblem, HierarchicalSolver
from .solver import QPProblem, QPSolution, QPSolver

__all__ = ["DaqpSolver"]

_EQUALITY = 5  # DAQP's sense flag of an equality row
_STATUS = {
    1: "solved",
    2: "solved (soft constraints relaxed)",
    -1: "primal infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "non-convex",
    -6: "initial point infeasible",
}


class DaqpSolver(QPSolver, HierarchicalSolver):
    """DAQP through ``daqp.solve`` (its default settings); equality rows get DAQP's equality
    sense, infinite bounds are DAQP's "no bound".

    :meth:`solve_hierarchy` uses DAQP's hierarchical mode (``break_points``): every level is
    a block of soft constraints whose slack DAQP minimises, then fixes, before the next
    level, all in one C call. DAQP scales each row to unit norm first, so the slack of a
    level is measured on normalised rows.
    """

    name = "daqp"

    def __init__(self) -> None:
        # sense flags and break points by problem structure; daqp.solve only reads them
        self._senses: dict[tuple[int, int, int], np.ndarray] = {}
        self._hierarchies: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._identity: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def solve(self, problem: QPProblem) -> QPSolution:
        H, c, A, b, G, g_lower, g_upper, lower, upper = problem
        n, equalities = c.shape[0], b.shape[0]
        if equalities:
            rows = np.concatenate((A, G))
            upper_bounds = np.concatenate((upper, b, g_upper))
            lower_bounds = np.concatenate((lower, b, g_lower))
        elif G.shape[0]:
            rows = G
            upper_bounds = np.concatenate((upper, g_upper))
            lower_bounds = np.concatenate((lower, g_lower))
        else:
            rows, upper_bounds, lower_bounds = G, upper, lower
        key = (n, equalities, upper_bounds.shape[0])
        sense = self._senses.get(key)
        if sense is None:
            sense = self._senses[key] = np.zeros(key[2], dtype=np.int32)
            sense[n : n + equalities] = _EQUALITY
        x, _, exitflag, info = daqp.solve(H, c, rows, upper_bounds, lower_bounds, sense)
        return _solution(x, exitflag, info)

    def solve_hierarchy(self, problem: HierarchicalProblem) -> QPSolution:
        A, lower, upper, levels = problem
        n = A.shape[1]
        key = (n, levels)
        cached = self._hierarchies.get(key)
        if cached is None:
            cached = self._hierarchies[key] = _sense_and_breaks(n, levels)
        sense, breaks = cached
        cost = self._identity.get(n)
        if cost is None:  # minimum-norm regularisation of every level
            cost = self._identity[n] = (np.eye(n), np.zeros(n))
        x, _, exitflag, info = daqp.solve(cost[0], cost[1], A, upper, lower, sense, breaks)
        return _solution(x, exitflag, info)


def _sense_and_breaks(n: int, levels: tuple[tuple[int, int], ...]) -> tuple[np.ndarray, np.ndarray]:
    """DAQP's sense flags (equality rows marked) and break points (end of each level, the
    bounds being the first level)."""
    sense = np.zeros(n + sum(e + i for e, i in levels), dtype=np.int32)
    breaks = [n]
    for equalities, inequalities in levels:
        sense[breaks[-1] : breaks[-1] + equalities] = _EQUALITY
        breaks.append(breaks[-1] + equalities + inequalities)
    return sense, np.array(breaks, dtype=np.int32)


def _solution(x: np.ndarray, exitflag: int, info: dict) -> QPSolution:
    if exitflag >= 1:
        return QPSolution(x, "solved", int(info["iterations"]))
    return QPSolution(None, _STATUS.get(exitflag, f"exit flag {exitflag}"), int(info["iterations"]))
