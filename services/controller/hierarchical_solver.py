"""The interface of solvers that take a whole strict hierarchy in one call."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from .solver import QPSolution

__all__ = ["HierarchicalProblem", "HierarchicalSolver"]


class HierarchicalProblem(NamedTuple):
    """A strict hierarchy over ``n`` variables, in the layout DAQP's hierarchical mode reads.

    Level 0 is ``lower[:n] <= x <= upper[:n]``; level ``k >= 1`` is the block of rows of
    ``A`` given by ``levels[k - 1]``: its equality rows (``lower == upper``) first, then its
    inequality rows, ``lower[n + i] <= A[i] x <= upper[n + i]``. Each level is met as well
    as it can be without making any level above it worse.

    Attributes:
        A: m x n rows of every level, highest first.
        lower: n variable bounds, then m row bounds (``-inf`` allowed).
        upper: The same, upper side (``inf`` allowed).
        levels: (equality rows, inequality rows) of each level below the bounds.
    """

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    levels: tuple[tuple[int, int], ...]


class HierarchicalSolver(ABC):
    """A solver with a native strict-hierarchy mode (one call for every level)."""

    @abstractmethod
    def solve_hierarchy(self, problem: HierarchicalProblem) -> QPSolution:
        """Solves ``problem``; a failure is reported in the solution, never raised."""
