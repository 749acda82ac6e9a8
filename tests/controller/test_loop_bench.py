"""``tandem bench loop`` on a real cell: commands reach-checked while the loop's periods are
read from the controller's health."""

from __future__ import annotations

import pytest

from tandem.controller.bench_loop import PHASES, format_report, run_benchmark


@pytest.mark.slow
def test_the_loop_bench_reads_periods_while_checked_commands_run() -> None:
    report = run_benchmark(rounds=1, windows=1)
    assert set(report["phases"]) == set(PHASES)
    idle, loaded = report["phases"]["idle"], report["phases"]["commands"]
    assert idle["commands_sent"] == 0 and loaded["commands_sent"] >= 4
    for figures in (idle, loaded):
        assert figures["windows"] == 1
        assert 0 < figures["period_us_median"] <= figures["period_us_p99_median"]
        assert figures["rate_hz_lowest"] > 0
    # every command passed its reach check (running), the next superseded it on its arm
    assert report["feedback"].get("running", 0) >= loaded["commands_sent"] - 1
    assert report["feedback"].get("failed", 0) == 0
    assert "commands" in format_report(report)
