"""HAR benchmark: the shipped models on continuous streams of held-out simulated persons.

- cost per incoming sample of the shipped models (:data:`~.defaults.DEFAULT_MODELS`) over
  continuous streams of held-out persons (:func:`tandem.human.streams.record_stream`, their
  50 Hz wearable), pushing one sample at a time and batches of 8, in runs side by side (each
  run times both); per run the mean over the samples (all time over all samples: at 50 Hz in
  and 32 Hz model rate, a third of the one-sample pushes give the models nothing to do) and
  the median and 95th percentile per push, after the first models' window; the medians over
  the runs, and the load average before and after;
- the recognition figures of the same streams (:func:`~.streams.evaluate_streams`: event
  metrics, insertions per minute, latency);
- where the WHARF data set is present, the cost of 7 models trained on it, without and with
  a decision layer, over a stream of its trials, and with the turned layer over the same
  trials from a sensor mounted otherwise.
"""

from __future__ import annotations

import math
import os
import statistics
import tempfile
import time
from collections import defaultdict
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from tandem.human.population import HELD_OUT_START, Spread
from tandem.human.streams import Stream, record_stream, truth_path, write_truth
from tandem.recordings import Recording, write_native

from .dataset import load_dataset
from .model import ModelSet
from .modelfile import DEFAULT_MODELS, load_models
from .recogniser import Recogniser
from .stacking import DecisionConfig, train_with_decision
from .streams import evaluate_streams
from .synthetic import Span
from .training import TrainingConfig, train

__all__ = [
    "WHARF_CLASSES",
    "WHARF_DIR",
    "format_report",
    "match_events",
    "run_benchmark",
    "stream_cost",
]

WHARF_DIR = Path(__file__).resolve().parents[3] / "shared" / "data" / "wharf"
"""Where the WHARF data set is looked for (beside the project, never inside it)."""

WHARF_CLASSES = (
    "Climb_stairs",
    "Drink_glass",
    "Getup_bed",
    "Pour_water",
    "Sitdown_chair",
    "Standup_chair",
    "Walk",
)
"""The 7 gestures WHARF provides models for."""

TURNED_MOUNTING_ROTVEC = (1.2092, 1.2092, 1.2092)
"""The sensor mounted otherwise in the turned-layer cost [rad]: 120 degrees about (1, 1, 1),
which takes x to y, y to z, z to x (standing, WHARF's volunteer f6 reads gravity about so)."""

BATCHES = (1, 8)
"""Samples per push of the cost measurement."""
TARGET_MS = 0.5
"""The target cost of one sample at a time [ms] (issue 18)."""


def run_benchmark(
    persons: range = range(HELD_OUT_START, HELD_OUT_START + 5),
    spread: Spread = "wide",
    minutes: float = 2.0,
    runs: int = 3,
    seed: int = 0,
    wharf_dir: Path = WHARF_DIR,
) -> dict[str, Any]:
    """Streams of ``minutes`` [min] of held-out ``persons`` of ``spread`` (``seed``), the
    cost over ``runs`` runs and the recognition figures; the WHARF costs if its data set is
    in ``wharf_dir``."""
    if not (len(persons) and runs >= 1):
        raise ValueError(f"need persons and runs >= 1, got {persons} and {runs}")
    models = load_models(DEFAULT_MODELS)
    streams = [record_stream(person, spread, minutes, seed) for person in persons]
    load_before = os.getloadavg()
    per_run = [
        {f"batch_{batch}": stream_cost(models, streams, batch) for batch in BATCHES}
        for _ in range(runs)
    ]
    load_after = os.getloadavg()
    cost = {
        key: {
            figure: statistics.median(run[key][figure] for run in per_run)
            for figure in per_run[0][key]
        }
        for key in per_run[0]
    }
    with tempfile.TemporaryDirectory() as folder:
        for stream in streams:
            path = Path(folder) / f"{stream.person.name}.csv"
            write_native(path, stream.recording)
            write_truth(truth_path(path), stream.truth)
        figures = evaluate_streams(models, folder)
    result: dict[str, Any] = {
        "models": {
            "labels": list(models.labels),
            "scales": len(models.models[0].scales),
            "decision_layer": models.decision is not None,
            "calibration": models.calibration is not None,
        },
        "streams": {
            "persons": f"{persons.start}-{persons.stop - 1}",
            "spread": spread,
            "seed": seed,
            "minutes": sum(s.truth.duration_s for s in streams) / 60.0,
            "samples": sum(len(s.recording.stamps) for s in streams),
        },
        "load_average_1min": [load_before[0], load_after[0]],
        "cost_ms": cost,
        "cost_ms_per_run": per_run,
        "under_target_one_at_a_time": cost["batch_1"]["mean"] < TARGET_MS,
        "recognition": {
            key: figures[key]
            for key in (
                "events_f1",
                "true_events",
                "detections",
                "found",
                "insertions",
                "insertions_per_min",
                "latency_ms_median",
                "latency_ms_p95",
            )
        },
        "wharf_ms": _wharf_costs(wharf_dir, 2000),
    }
    return result


def stream_cost(models: ModelSet, streams: list[Stream], batch: int) -> dict[str, float]:
    """Cost [ms] per incoming sample of ``models`` pushed ``batch`` samples at a time over
    every stream (a fresh recogniser each, of the wearer's wrist): the mean over the samples,
    and the median and 95th percentile per push, after the first models' window of each."""
    total_s, samples, timings = 0.0, 0, []
    for stream in streams:
        recording = stream.recording
        recogniser = Recogniser(models, wrist=stream.person.body.handedness)
        rate = float(recording.metadata.get("rate_hz", "50"))
        warm = math.ceil(models.history_length / models.rate_hz * rate)
        stamps, acceleration = recording.stamps, recording.acceleration
        for start in range(0, len(stamps), batch):
            began = time.perf_counter()
            recogniser.push(stamps[start : start + batch], acceleration[start : start + batch])
            took = time.perf_counter() - began
            if start >= warm:
                count = len(stamps[start : start + batch])
                total_s += took
                samples += count
                timings.append(took * 1e3 / count)
    return {
        "mean": total_s * 1e3 / samples,
        "median": statistics.median(timings),
        "p95": float(np.percentile(timings, 95)),
    }


def _wharf_costs(wharf_dir: Path, samples: int) -> dict[str, dict[str, float] | None]:
    """The WHARF costs (None each without the data set)."""
    names = ("wharf_7_models", "wharf_7_models_decision", "wharf_7_models_turned_sensor")
    if not (wharf_dir / "Walk").is_dir():
        return dict.fromkeys(names)
    groups, wearers = defaultdict(list), defaultdict(list)
    for example in load_dataset(wharf_dir, WHARF_CLASSES):
        groups[example.label].append(example.recording)
        wearers[example.label].append(example.wearer)
    # the activities themselves, one trial of each label in turn: the layer is asked
    trials = [trial for turn in zip(*groups.values(), strict=False) for trial in turn]
    activity = _joined(trials)
    wharf_models = train(groups, TrainingConfig())
    decided = train_with_decision(groups, wearers, decision=DecisionConfig(turned=True))
    # the same trials from a sensor mounted otherwise: the turned layer decides
    mounting = Rotation.from_rotvec(TURNED_MOUNTING_ROTVEC).as_matrix()
    turned = Recording(activity.stamps, activity.acceleration @ mounting.T)
    return {
        names[0]: _step_cost(wharf_models, activity, samples),
        names[1]: _step_cost(replace(decided, turned_decision=None), activity, samples),
        names[2]: _step_cost(decided, turned, samples),
    }


def match_events(
    spans: list[Span], events: list[tuple[str, float, float]]
) -> tuple[list[int | None], int]:
    """Pairs events (label, t_start, t_end) with gestures: an event matches a gesture of its
    label that more than half of its window overlaps. Returns, per gesture, the index of its
    first event (None if missed), and the number of events that match no gesture or repeat
    one."""
    matched: list[int | None] = [None] * len(spans)
    false = 0
    for index, (label, start, end) in enumerate(events):
        hits = [
            number
            for number, span in enumerate(spans)
            if span.label == label
            and min(end, span.t_end) - max(start, span.t_start) > 0.5 * (end - start)
        ]
        if hits and matched[hits[0]] is None:
            matched[hits[0]] = index
        else:
            false += 1
    return matched, false


def _step_cost(models: ModelSet, recording: Recording, samples: int) -> dict[str, float]:
    """Cost per sample [ms] over the first ``samples`` samples of ``recording``, pushing one
    sample at a time and batches of 8: the median and the mean over the pushes (the layer
    is not asked at every push, so the two differ), after the first window."""
    stamps, acceleration = recording.stamps[:samples], recording.acceleration[:samples]
    costs: dict[str, float] = {}
    for batch in (1, 8):
        recogniser = Recogniser(models)
        timings = []
        for start in range(0, len(stamps), batch):
            began = time.perf_counter()
            recogniser.push(stamps[start : start + batch], acceleration[start : start + batch])
            timings.append((time.perf_counter() - began) * 1e3 / len(stamps[start : start + batch]))
        warm = timings[models.history_length // batch :] or timings
        costs[f"batch_{batch}"] = statistics.median(warm)
        costs[f"batch_{batch}_mean"] = statistics.fmean(warm)
    return costs


def _joined(recordings: list[Recording]) -> Recording:
    """One stream of ``recordings`` one after the other, each starting a sample period after
    the previous one ends."""
    stamps, start = [], 0.0
    for recording in recordings:
        period = float(np.median(np.diff(recording.stamps)))
        stamps.append(recording.stamps - recording.stamps[0] + start)
        start = float(stamps[-1][-1]) + period
    return Recording(np.concatenate(stamps), np.vstack([r.acceleration for r in recordings]))


def format_report(report: dict[str, Any]) -> str:
    """The report for a person."""
    streams, models, cost = report["streams"], report["models"], report["cost_ms"]
    runs = len(report["cost_ms_per_run"])
    load = report["load_average_1min"]
    lines = [
        f"shipped models ({len(models['labels'])} models, {models['scales']} time scales, "
        f"decision layer {'on' if models['decision_layer'] else 'none'}) over "
        f"{streams['minutes']:.1f} min of continuous streams of held-out persons "
        f"{streams['persons']} ({streams['spread']} spread, seed {streams['seed']}, "
        f"{streams['samples']} samples at 50 Hz)",
        f"cost per sample, medians of {runs} runs (load average {load[0]:.1f} before, "
        f"{load[1]:.1f} after):",
    ]
    for batch in BATCHES:
        part = cost[f"batch_{batch}"]
        lines.append(
            f"  batches of {batch}: mean {part['mean']:.3f} ms per sample, per push median "
            f"{part['median']:.3f} ms, p95 {part['p95']:.3f} ms"
        )
    verdict = "under" if report["under_target_one_at_a_time"] else "over"
    lines.append(f"  one sample at a time: {verdict} the {TARGET_MS} ms target (mean)")
    figures = report["recognition"]
    lines.append(
        f"recognition: events_f1 {figures['events_f1']:.3f} ({figures['found']} of "
        f"{figures['true_events']} events found, {figures['insertions']} insertions, "
        f"{_number(figures['insertions_per_min'])} per min without gesture), latency median "
        f"{_number(figures['latency_ms_median'])} ms, p95 {_number(figures['latency_ms_p95'])} ms"
    )
    for name, part in report["wharf_ms"].items():
        if part is None:
            lines.append(f"step cost {name}: skipped (no WHARF data set)")
        else:
            lines.append(
                f"step cost {name}: {part['batch_1']:.3f} ms per sample (one at a time), "
                f"{part['batch_8']:.3f} ms (batches of 8), medians; means "
                f"{part['batch_1_mean']:.3f} and {part['batch_8_mean']:.3f} ms"
            )
    return "\n".join(lines)


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"
