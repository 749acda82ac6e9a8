"""DAQP (Arnström, Bemporad, Axehill): a dual active-set solver, exact on small dense QPs."""

from __future__ import annotations

import daqp
import numpy as np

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


class DaqpSolver(QPSolver):
    """DAQP through ``daqp.solve`` (its default settings); equality rows get DAQP's equality
    sense, infinite bounds are DAQP's "no bound"."""

    name = "daqp"

    def __init__(self) -> None:
        self._senses: dict[tuple[int, int, int], np.ndarray] = {}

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
        if sense is None:  # daqp.solve reads the array and leaves it as it was
            sense = self._senses[key] = np.zeros(key[2], dtype=np.int32)
            sense[n : n + equalities] = _EQUALITY
        x, _, exitflag, info = daqp.solve(H, c, rows, upper_bounds, lower_bounds, sense)
        if exitflag >= 1:
            return QPSolution(x, "solved", int(info["iterations"]))
        return QPSolution(
            None, _STATUS.get(exitflag, f"exit flag {exitflag}"), int(info["iterations"])
        )
