"""ProxQP (proxsuite): a primal-dual proximal augmented-Lagrangian solver, dense backend."""

from __future__ import annotations

from proxsuite import proxqp

from .errors import QPSolverError
from .solver import QPProblem, QPSolution, QPSolver

__all__ = ["ProxqpSolver"]


class ProxqpSolver(QPSolver):
    """ProxQP's one-shot ``dense.solve`` with box constraints.

    Args:
        eps_abs: Absolute tolerance on the primal and dual residuals.
        initial_guess: ProxQP's initial guess; ``NO_INITIAL_GUESS`` avoids some of 0.8.0's
            false "primal infeasible" reports, not all (see docs/controller.md).
    """

    name = "proxqp"

    def __init__(
        self,
        eps_abs: float = 1e-9,
        initial_guess: proxqp.InitialGuess = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS,
    ) -> None:
        if not eps_abs > 0:
            raise QPSolverError(f"eps_abs {eps_abs}: must be positive")
        self.eps_abs = eps_abs
        self.initial_guess = initial_guess

    def solve(self, problem: QPProblem) -> QPSolution:
        H, c, A, b, G, g_lower, g_upper, lower, upper = problem
        results = proxqp.dense.solve(
            H=H,
            g=c,
            A=A if A.shape[0] else None,
            b=b if A.shape[0] else None,
            C=G if G.shape[0] else None,
            l=g_lower if G.shape[0] else None,
            u=g_upper if G.shape[0] else None,
            l_box=lower,
            u_box=upper,
            eps_abs=self.eps_abs,
            eps_rel=0.0,
            initial_guess=self.initial_guess,
        )
        status = results.info.status
        solved = status == proxqp.QPSolverOutput.PROXQP_SOLVED
        name = "solved" if solved else status.name.removeprefix("PROXQP_").lower()
        return QPSolution(results.x.copy() if solved else None, name, int(results.info.iter))
