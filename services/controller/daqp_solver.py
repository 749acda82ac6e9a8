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
    level is measured on normalised rows. It keeps a ``daqp.Model`` workspace per problem
    structure (allocated once, its data updated every call), warm-started from the active
    set of the previous call of that structure; a failed call discards it.
    """

    name = "daqp"

    def __init__(self) -> None:
        # sense flags and break points by problem structure; daqp.solve only reads them
        self._senses: dict[tuple[int, int, int], np.ndarray] = {}
        # one DAQP workspace (minimum-norm cost) per hierarchy structure, set up once and
        # updated with each step's rows
        self._workspaces: dict[tuple, daqp.Model] = {}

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
        model = self._workspaces.get(key)
        if model is None:
            sense, breaks = _sense_and_breaks(n, levels)
            model = daqp.Model()
            exitflag, _ = model.setup(np.eye(n), np.zeros(n), A, upper, lower, sense, breaks)
            if exitflag < 0:
                return QPSolution(None, f"setup failed (exit flag {exitflag})", 0)
            self._workspaces[key] = model
        else:
            # without sense flags DAQP starts from the previous step's active set (a warm
            # start: about half the iterations); each level's optimum is unique, so the
            # answer is that of a cold start to DAQP's tolerance (measured within 1e-7)
            exitflag = model.update(A=A, bupper=upper, blower=lower)
            if exitflag < 0:
                del self._workspaces[key]
                return QPSolution(None, f"update failed (exit flag {exitflag})", 0)
        x, _, exitflag, info = model.solve()
        if exitflag < 1:  # set up afresh next time rather than reuse a failed workspace
            del self._workspaces[key]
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
