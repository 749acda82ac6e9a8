"""The bus benchmark runs end to end (small counts; the figures themselves are not judged)."""

from __future__ import annotations

import pytest

from tandem.bench.bus import IMPLEMENTATIONS, format_report, run_bus_benchmark


@pytest.mark.slow
def test_bus_benchmark_measures_both_implementations() -> None:
    report = run_bus_benchmark(count=3000, size=200, rounds=1)
    for implementation in IMPLEMENTATIONS:
        figures = report[implementation]
        assert 0 < figures["latency_ms_median"] <= figures["latency_ms_p99"]
        assert figures["msgs_per_s"] > 0
        assert figures["send_us"] > 0
        assert figures["sender_cpu_us"] > 0 and figures["receiver_cpu_us"] > 0
    assert report["latency_ratio"] > 0 and report["throughput_ratio"] > 0
    assert report["sender_cpu_ratio"] > 0 and report["receiver_cpu_ratio"] > 0
    assert "tandem/zenoh" in format_report(report)
