"""The QP interface every level of the cascade is solved through."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from .errors import QPSolverError

__all__ = ["QPProblem", "QPSolution", "QPSolver"]


class QPProblem(NamedTuple):
    """``min 1/2 x'Hx + c'x  s.t.  A x = b,  g_lower <= G x <= g_upper,  lower <= x <= upper``.

    Infinite bounds are allowed; ``A`` and ``G`` may have no rows.
    """

    H: np.ndarray
    c: np.ndarray
    A: np.ndarray
    b: np.ndarray
    G: np.ndarray
    g_lower: np.ndarray
    g_upper: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def check(self) -> None:
        """Raises QPSolverError naming the first field of a wrong shape or with NaN."""
        n = self.c.shape[0]
        shapes = {
            "H": (n, n),
            "A": (self.b.shape[0], n),
            "G": (self.g_lower.shape[0], n),
            "g_upper": self.g_lower.shape,
            "lower": (n,),
            "upper": (n,),
        }
        for name, shape in shapes.items():
            value = getattr(self, name)
            if value.shape != shape:
                raise QPSolverError(f"QP field {name}: shape {value.shape}, expected {shape}")
        for name in self._fields:
            if np.isnan(getattr(self, name)).any():
                raise QPSolverError(f"QP field {name}: NaN")


class QPSolution(NamedTuple):
    """What a solver returns.

    Attributes:
        x: The solution, or ``None`` when the solver failed.
        status: Solver-specific status text (``solved`` on success).
        iterations: Iterations the solver took.
    """

    x: np.ndarray | None
    status: str
    iterations: int

    @property
    def solved(self) -> bool:
        return self.x is not None


class QPSolver(ABC):
    """A dense QP solver; instances may keep workspace between calls, so one per cascade."""

    name: str

    @abstractmethod
    def solve(self, problem: QPProblem) -> QPSolution:
        """Solves ``problem``; a failure is reported in the solution, never raised."""
