"""``tandem bench controller``: the report's shape and the properties it must show."""

from __future__ import annotations

import json

import pytest

from tandem.controller.bench import format_report, run_benchmark


@pytest.mark.slow
def test_benchmark_reports_exact_convergence_and_no_failure() -> None:
    report = run_benchmark(solvers=("daqp",), scenarios=("nominal",), rounds=1)
    json.dumps(report)  # the --json output
    for key in (
        "step_us_median",
        "step_us_p99",
        "reached",
        "targets",
        "failures",
        "full_stack_step_us_median",
    ):
        assert key in report
    assert report["reached"] == report["targets"] == 10
    assert report["failures"] == 0 and report["full_stack_failures"] == 0
    nominal = report["scenarios"]["nominal"]["daqp"]
    assert nominal["max_final_position_error_m"] < 1e-6
    assert nominal["max_speed_over_limit"] <= 1.0 and nominal["min_joint_limit_margin_rad"] >= 0
    text = format_report(report)
    assert "[nominal]" in text and "full dual-arm hierarchy" in text


def test_unknown_solver_or_scenario_is_named() -> None:
    with pytest.raises(ValueError, match="unknown solvers"):
        run_benchmark(solvers=("gurobi",))
    with pytest.raises(ValueError, match="scenario 'sideways'"):
        run_benchmark(solvers=("daqp",), scenarios=("sideways",))
