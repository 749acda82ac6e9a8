"""The benchmark runs, and its report says what it measured."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tandem.har.bench import _joined, format_report, match_events, run_benchmark
from tandem.har.synthetic import Span
from tandem.recordings import Recording


@pytest.mark.slow
def test_a_short_benchmark(tmp_path: Path) -> None:
    report = run_benchmark(held_out=3, streams=1, cost_samples=300, wharf_dir=tmp_path)
    assert report["synthetic"]["held_out_per_label"] == 3
    assert sum(map(sum, report["synthetic"]["confusion"])) == 9
    assert report["streams"]["gestures"] == 6
    cost = report["step_ms"]["assembly_3_models"]
    assert cost["batch_1"] > 0.0 and cost["batch_8_mean"] > 0.0
    assert report["step_ms"]["wharf_7_models"] is None
    assert report["step_ms"]["wharf_7_models_decision"] is None
    assert report["step_ms"]["wharf_7_models_turned_sensor"] is None
    text = format_report(report)
    assert "continuous streams: 6 gestures in 1 streams" in text
    assert "skipped (no WHARF data set)" in text and "medians; means" in text


def test_trials_are_joined_into_one_stream() -> None:
    first = Recording(np.arange(4) / 32.0 + 5.0, np.zeros((4, 3)))
    second = Recording(np.arange(3) / 32.0, np.ones((3, 3)))
    joined = _joined([first, second])
    np.testing.assert_allclose(joined.stamps, np.arange(7) / 32.0)
    np.testing.assert_array_equal(joined.acceleration[3:5], [[0, 0, 0], [1, 1, 1]])


def test_events_are_matched_once_by_overlap() -> None:
    spans = [Span("a", 0.0, 2.0), Span("b", 5.0, 7.0)]
    events = [("a", 0.2, 2.1), ("a", 1.5, 3.5), ("b", 5.5, 7.5), ("b", 10.0, 12.0)]
    matched, false = match_events(spans, events)
    assert matched == [0, 2]
    assert false == 2  # the repeat of a (overlap 0.5 of 2 s is not more than half) and late b
