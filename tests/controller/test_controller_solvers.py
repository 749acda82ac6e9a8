"""The QP solvers behind one interface, on problems with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from tandem.controller import (
    DaqpSolver,
    HierarchicalProblem,
    ProxqpSolver,
    QPProblem,
    QPSolverError,
)

SOLVERS = [DaqpSolver, ProxqpSolver]


def problem(rng: np.random.Generator, n: int = 7) -> QPProblem:
    jacobian = rng.normal(size=(6, n))
    reference = rng.normal(size=6)
    H = jacobian.T @ jacobian + 1e-3 * np.eye(n)
    G = rng.normal(size=(2, n))
    return QPProblem(
        H=H,
        c=-jacobian.T @ reference,
        A=rng.normal(size=(1, n)),
        b=np.array([0.1]),
        G=G,
        g_lower=np.array([-np.inf, -0.2]),
        g_upper=np.array([0.3, np.inf]),
        lower=-0.4 * np.ones(n),
        upper=0.4 * np.ones(n),
    )


def kkt_residual(qp: QPProblem, x: np.ndarray) -> float:
    """Largest constraint violation of ``x``."""
    g = qp.G @ x
    return float(
        max(
            np.abs(qp.A @ x - qp.b).max(),
            np.maximum(qp.g_lower - g, 0).max(),
            np.maximum(g - qp.g_upper, 0).max(),
            np.maximum(qp.lower - x, 0).max(),
            np.maximum(x - qp.upper, 0).max(),
        )
    )


@pytest.mark.parametrize("seed", range(5))
def test_daqp_and_proxqp_agree_and_respect_every_constraint(seed: int) -> None:
    qp = problem(np.random.default_rng(seed))
    qp.check()
    solutions = [solver().solve(qp) for solver in SOLVERS]
    for solution in solutions:
        assert solution.solved, solution.status
        assert kkt_residual(qp, solution.x) < 1e-7
    np.testing.assert_allclose(solutions[0].x, solutions[1].x, atol=1e-5)


def test_daqp_optimum_is_better_than_feasible_perturbations() -> None:
    rng = np.random.default_rng(11)
    qp = problem(rng)
    x = DaqpSolver().solve(qp).x
    cost = 0.5 * x @ qp.H @ x + qp.c @ x
    for _ in range(200):
        trial = x + 1e-3 * rng.normal(size=x.shape)
        if kkt_residual(qp, trial) <= 1e-12:
            assert 0.5 * trial @ qp.H @ trial + qp.c @ trial >= cost - 1e-12


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_problem_is_reported_not_raised(solver) -> None:
    n = 2
    qp = QPProblem(
        H=np.eye(n),
        c=np.zeros(n),
        A=np.array([[1.0, 0.0]]),
        b=np.array([2.0]),  # x0 = 2 but x0 <= 1
        G=np.zeros((0, n)),
        g_lower=np.zeros(0),
        g_upper=np.zeros(0),
        lower=-np.ones(n),
        upper=np.ones(n),
    )
    solution = solver().solve(qp)
    assert not solution.solved and solution.x is None
    assert solution.status != "solved"


def test_malformed_problems_name_the_field() -> None:
    qp = problem(np.random.default_rng(0))
    with pytest.raises(QPSolverError, match="QP field H: shape"):
        qp._replace(H=np.eye(3)).check()
    with pytest.raises(QPSolverError, match="QP field c: NaN"):
        qp._replace(c=np.full(7, np.nan)).check()


def test_warm_started_hierarchy_matches_a_cold_solve_on_every_call() -> None:
    """One DaqpSolver keeps a warm-started workspace per structure; over a drifting sequence
    of hierarchies (switching between two structures) each answer is a fresh solver's."""
    rng = np.random.default_rng(11)
    n = 7
    pose, posture = rng.normal(size=(6, n)), np.eye(n)
    table = rng.normal(size=(1, n))
    warm = DaqpSolver()
    for k in range(60):
        drift = 0.02 * k
        rows, lower, upper, levels = [pose + drift, posture], [], [], [(6, 0), (n, 0)]
        reference = np.sin(drift + np.arange(6))
        bounds = 0.5 + 0.4 * np.cos(drift + np.arange(n))  # often active
        lower += [-bounds, reference, np.zeros(n)]
        upper += [bounds, reference, np.zeros(n)]
        if k % 3 == 0:  # an active inequality level on top
            rows.insert(0, table)
            lower.insert(1, np.array([0.2]))
            upper.insert(1, np.array([np.inf]))
            levels.insert(0, (0, 1))
        problem = HierarchicalProblem(
            np.concatenate(rows), np.concatenate(lower), np.concatenate(upper), tuple(levels)
        )
        x = warm.solve_hierarchy(problem).x
        expected = DaqpSolver().solve_hierarchy(problem).x
        assert x is not None and expected is not None
        np.testing.assert_allclose(x, expected, atol=1e-6)
