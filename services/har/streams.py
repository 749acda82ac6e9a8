"""HAR on continuous streams: each recording of a folder streamed online, scored by events.

Every native recording of the folder with a ground-truth file beside it
(:func:`tandem.human.streams.truth_path`, written by ``tandem har generate``) is pushed
through a :class:`Recogniser` of the models, wrist from the recording's metadata, in batches
of :data:`~.evaluation.BATCH_SAMPLES` as the service would. The detections are scored by
:mod:`.events`; besides:

- ``insertions_per_min``: inserted detections over the minutes without a gesture (idling,
  non-task motion, handovers);
- latency: for each true event found, from its true end to the stream time of the batch at
  which its first detection came out [ms] (negative: before the end);
- calibration of the detections' confidence: the hits (:mod:`.events`) per bin of
  confidence, and the expected calibration error (the bins' gap between mean confidence and
  share of hits, weighted by their counts).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from tandem.human.errors import HumanError
from tandem.human.streams import StreamTruth, read_truth, truth_path
from tandem.recordings import Recording, RecordingError, read_recording

from .errors import HarError
from .evaluation import BATCH_SAMPLES
from .events import EventCounts, Interval, count_events, events_f1, match_events, total
from .model import ModelSet
from .mounting import DEFAULT_MOUNTING, MountConfig
from .recogniser import Recogniser

__all__ = ["CONFIDENCE_BINS", "EmittedDetection", "evaluate_streams", "find_streams"]

CONFIDENCE_BINS = 10
"""Bins of equal width over [0, 1] of the reliability table."""


class EmittedDetection(NamedTuple):
    """A detection and the stream time of the batch it came out of [s]."""

    label: str
    confidence: float
    t_start: float
    t_end: float
    emitted: float


def find_streams(folder: str | Path) -> list[Path]:
    """The recordings of ``folder`` that have a ground-truth file, sorted by name.

    Raises:
        HarError: ``folder`` is not a folder, or holds no such recording.
    """
    path = Path(folder)
    if not path.is_dir():
        raise HarError(f"{path}: not a folder")
    found = sorted(p for p in path.glob("*.csv") if truth_path(p).is_file())
    if not found:
        raise HarError(f"{path}: no recordings with a ground-truth file (*.csv + .truth.json)")
    return found


def stream_detections(recogniser: Recogniser, recording: Recording) -> list[EmittedDetection]:
    """Streams ``recording`` in batches; each detection with the time of its batch's last
    sample (the last sample of the stream for those its end gives)."""
    stamps, acceleration = recording.stamps, recording.acceleration
    recogniser.reset()
    out: list[EmittedDetection] = []
    for first in range(0, len(stamps), BATCH_SAMPLES):
        last = min(first + BATCH_SAMPLES, len(stamps))
        step = recogniser.push(stamps[first:last], acceleration[first:last])
        now = float(stamps[last - 1])
        out.extend(
            EmittedDetection(d.label, d.confidence, d.t_start, d.t_end, now)
            for d in step.detections
        )
    end = float(stamps[-1])
    out.extend(
        EmittedDetection(d.label, d.confidence, d.t_start, d.t_end, end)
        for d in recogniser.finish()
    )
    return out


class _Scored(NamedTuple):
    counts: dict[str, EventCounts]
    latencies_ms: list[float]
    confidences: list[tuple[float, bool]]
    negative_s: float
    duration_s: float


def _score_stream(truth: StreamTruth, detections: Sequence[EmittedDetection]) -> _Scored:
    true = [Interval(g.label or "", g.t_start, g.t_end) for g in truth.gestures]
    found = [Interval(d.label, d.t_start, d.t_end) for d in detections]
    match = match_events(true, found)
    latencies = [
        (detections[index].emitted - event.t_end) * 1e3
        for event, index in zip(true, match.first, strict=True)
        if index is not None
    ]
    confidences = [(d.confidence, hit) for d, hit in zip(detections, match.hits, strict=True)]
    return _Scored(
        count_events(true, found, match),
        latencies,
        confidences,
        truth.negative_s,
        truth.duration_s,
    )


def _figures(scored: Sequence[_Scored]) -> dict[str, Any]:
    overall = total(entry for s in scored for entry in s.counts.values())
    minutes = sum(s.negative_s for s in scored) / 60.0
    latencies = [value for s in scored for value in s.latencies_ms]
    return {
        "events_f1": events_f1(overall),
        "true_events": overall.true_events,
        "detections": overall.detections,
        "found": overall.found,
        "insertions": overall.insertions,
        "insertions_per_min": overall.insertions / minutes if minutes > 0 else None,
        "latency_ms_median": float(np.median(latencies)) if latencies else None,
        "latency_ms_p95": float(np.percentile(latencies, 95)) if latencies else None,
    }


def _reliability(pairs: Sequence[tuple[float, bool]]) -> tuple[list[dict[str, Any]], float | None]:
    """The reliability table and the expected calibration error."""
    table = []
    gap = 0.0
    for index in range(CONFIDENCE_BINS):
        low, high = index / CONFIDENCE_BINS, (index + 1) / CONFIDENCE_BINS
        inside = [
            (c, hit)
            for c, hit in pairs
            if low <= c < high or (index == CONFIDENCE_BINS - 1 and c == high)
        ]
        mean = float(np.mean([c for c, _ in inside])) if inside else None
        correct = float(np.mean([hit for _, hit in inside])) if inside else None
        if mean is not None and correct is not None:
            gap += len(inside) * abs(mean - correct)
        table.append(
            {
                "bin": [low, high],
                "mean_confidence": mean,
                "fraction_correct": correct,
                "count": len(inside),
            }
        )
    return table, (gap / len(pairs) if pairs else None)


def evaluate_streams(
    models: ModelSet,
    folder: str | Path,
    progress: Callable[[int, int], None] | None = None,
    mounting: MountConfig | None = DEFAULT_MOUNTING,
) -> dict[str, Any]:
    """Scores every stream of ``folder`` (:func:`find_streams`) through ``models``, with
    the recogniser's estimate of the sensor's mounting (``mounting``; None: without).

    Returns the figures over all streams (with the counts per label and overall, and the
    reliability table), and per person (``wearer`` of the metadata).

    Raises:
        HarError: A bad folder, recording, ground-truth file or wrist.
    """
    paths = find_streams(folder)
    scored: dict[str, list[_Scored]] = {}
    spreads = set()
    for count, path in enumerate(paths, start=1):
        try:
            recording = read_recording(path)
            truth = read_truth(truth_path(path))
        except (RecordingError, HumanError) as error:
            raise HarError(str(error)) from error
        wrist = recording.metadata.get("wrist", "right")
        try:
            recogniser = Recogniser(models, wrist=wrist, mounting=mounting)  # type: ignore[arg-type]
        except ValueError as error:
            raise HarError(f"{path}: metadata {error}") from error
        wearer = recording.metadata.get("wearer", path.stem)
        spreads.add(recording.metadata.get("spread", "?"))
        result = _score_stream(truth, stream_detections(recogniser, recording))
        scored.setdefault(wearer, []).append(result)
        if progress is not None:
            progress(count, len(paths))
    every = [s for entries in scored.values() for s in entries]
    per_label: dict[str, EventCounts] = {}
    for s in every:
        for label, entry in s.counts.items():
            per_label.setdefault(label, EventCounts()).add(entry)
    table, ece = _reliability([pair for s in every for pair in s.confidences])
    return {
        "folder": str(folder),
        "streams": len(paths),
        "spread": ",".join(sorted(spreads)),
        "minutes": sum(s.duration_s for s in every) / 60.0,
        "minutes_without_gesture": sum(s.negative_s for s in every) / 60.0,
        **_figures(every),
        "counts": total(per_label.values()).to_dict(),
        "per_label": {label: per_label[label].to_dict() for label in sorted(per_label)},
        "reliability": table,
        "expected_calibration_error": ece,
        "per_person": {wearer: _figures(entries) for wearer, entries in sorted(scored.items())},
    }
