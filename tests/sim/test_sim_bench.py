"""``tandem bench sim`` runs and reports what it measured (figures are not asserted)."""

from __future__ import annotations

import pytest

from tandem.sim.bench import format_report, run_benchmark

pytestmark = pytest.mark.slow


def test_benchmark_report() -> None:
    report = run_benchmark(rounds=1, round_s=0.2, rate_s=1.0)
    for key in (
        "realtime_factor",
        "cpu_realtime_factor",
        "physics_realtime_factor",
        "physics_cpu_realtime_factor",
        "joint_state_rate_hz",
    ):
        assert report[key] > 0, key
    assert 0 <= report["awake_trees"] <= report["trees"]
    text = format_report(report)
    assert "realtime_factor" in text and "joint_state_rate_hz" in text
    with pytest.raises(ValueError, match="rounds >= 1"):
        run_benchmark(rounds=0)
