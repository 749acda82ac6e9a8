"""HAR benchmark: synthetic recognition, continuous streams, detection latency, step cost.

- held-out generated gestures (seeds never trained on), each with idle context;
- continuous streams of gestures with idle between them: events per gesture, false events,
  latency from the end of a gesture to its event (stream time, batches of 20 ms);
- cost per incoming sample for the shipped 3 models and, where the WHARF data set is
  present, for 7 models trained on it, without and with a decision layer, over a stream of
  its trials, and with the turned layer over the same trials from a sensor mounted
  otherwise (one sample per push, and batches of 8).
"""

from __future__ import annotations

import statistics
import time
from collections import defaultdict
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from tandem.recordings import Recording

from .dataset import Example, load_dataset
from .defaults import CONTEXT_S, DEFAULT_MODELS, TRAINING_SEEDS
from .evaluation import evaluate
from .model import ModelSet
from .modelfile import load_models
from .recogniser import Recogniser
from .stacking import DecisionConfig, train_with_decision
from .synthetic import ASSEMBLY_GESTURES, Span, generate, generate_stream
from .training import TrainingConfig, train

__all__ = ["WHARF_CLASSES", "WHARF_DIR", "format_report", "match_events", "run_benchmark"]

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

STREAM_RATE_HZ = 100.0
BATCH_S = 0.02


def run_benchmark(
    held_out: int = 30, streams: int = 10, cost_samples: int = 2000, wharf_dir: Path = WHARF_DIR
) -> dict[str, Any]:
    """Runs every part; ``held_out`` gestures per label, ``streams`` streams of 6 gestures,
    ``cost_samples`` samples per step-cost measurement."""
    models = load_models(DEFAULT_MODELS)
    first = TRAINING_SEEDS.stop + 1000
    examples = [
        Example(label, f"synthetic-{seed}", Path(f"{label}-{seed}"), _held_out(label, seed))
        for label in models.labels
        for seed in range(first, first + held_out)
    ]
    report = evaluate(models, examples)
    result: dict[str, Any] = {
        "synthetic": {
            "held_out_per_label": held_out,
            "accuracy": report.accuracy,
            "balanced_accuracy": report.balanced_accuracy,
            "confusion": [list(row) for row in report.confusion],
        },
        "streams": _streams(models, streams, first + held_out),
        "step_ms": {},
    }
    assembly_stream, _ = generate_stream(list(ASSEMBLY_GESTURES) * 4, models.rate_hz, 7, edges=True)
    result["step_ms"]["assembly_3_models"] = _step_cost(models, assembly_stream, cost_samples)
    if (wharf_dir / "Walk").is_dir():
        groups, wearers = defaultdict(list), defaultdict(list)
        for example in load_dataset(wharf_dir, WHARF_CLASSES):
            groups[example.label].append(example.recording)
            wearers[example.label].append(example.wearer)
        # the activities themselves, one trial of each label in turn: the layer is asked
        trials = [trial for turn in zip(*groups.values(), strict=False) for trial in turn]
        activity = _joined(trials)
        wharf_models = train(groups, TrainingConfig())
        result["step_ms"]["wharf_7_models"] = _step_cost(wharf_models, activity, cost_samples)
        decided = train_with_decision(groups, wearers, decision=DecisionConfig(turned=True))
        result["step_ms"]["wharf_7_models_decision"] = _step_cost(
            replace(decided, turned_decision=None), activity, cost_samples
        )
        # the same trials from a sensor mounted otherwise: the turned layer decides
        mounting = Rotation.from_rotvec(TURNED_MOUNTING_ROTVEC).as_matrix()
        turned = Recording(activity.stamps, activity.acceleration @ mounting.T)
        result["step_ms"]["wharf_7_models_turned_sensor"] = _step_cost(
            decided, turned, cost_samples
        )
    else:
        for name in ("wharf_7_models", "wharf_7_models_decision", "wharf_7_models_turned_sensor"):
            result["step_ms"][name] = None
    return result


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


def _held_out(label: str, seed: int) -> Recording:
    return generate(label, STREAM_RATE_HZ, seed, context_s=CONTEXT_S)


def _streams(models: ModelSet, count: int, first_seed: int) -> dict[str, Any]:
    recogniser = Recogniser(models)
    gestures = missed = false = 0
    latencies = []
    for seed in range(first_seed, first_seed + count):
        labels = list(np.random.default_rng(seed).permutation(list(ASSEMBLY_GESTURES) * 2))
        recording, spans = generate_stream(labels, STREAM_RATE_HZ, seed, edges=True)
        recogniser.reset()
        events: list[tuple[str, float, float]] = []
        emitted_at: list[float] = []
        batch = max(1, round(BATCH_S * STREAM_RATE_HZ))
        for start in range(0, len(recording.stamps), batch):
            stamps = recording.stamps[start : start + batch]
            step = recogniser.push(stamps, recording.acceleration[start : start + batch])
            for detection in step.detections:
                events.append((detection.label, detection.t_start, detection.t_end))
                emitted_at.append(float(stamps[-1]))
        matched, extra = match_events(spans, events)
        gestures += len(spans)
        missed += sum(index is None for index in matched)
        false += extra
        latencies += [
            emitted_at[index] - span.t_end
            for span, index in zip(spans, matched, strict=True)
            if index is not None
        ]
    return {
        "streams": count,
        "gestures": gestures,
        "missed": missed,
        "false_events": false,
        "latency_s_median": statistics.median(latencies) if latencies else None,
        "latency_s_max": max(latencies) if latencies else None,
    }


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
    synthetic, streams, steps = report["synthetic"], report["streams"], report["step_ms"]
    lines = [
        f"synthetic held-out gestures ({synthetic['held_out_per_label']} per label): "
        f"accuracy {synthetic['accuracy']:.3f}, balanced {synthetic['balanced_accuracy']:.3f}",
        f"continuous streams: {streams['gestures']} gestures in {streams['streams']} streams, "
        f"{streams['missed']} missed, {streams['false_events']} false events",
    ]
    if streams["latency_s_median"] is not None:
        lines.append(
            f"  latency after the gesture ends: median {streams['latency_s_median']:.3f} s, "
            f"max {streams['latency_s_max']:.3f} s"
        )
    for name, cost in steps.items():
        if cost is None:
            lines.append(f"step cost {name}: skipped (no WHARF data set)")
        else:
            lines.append(
                f"step cost {name}: {cost['batch_1']:.3f} ms per sample (one at a time), "
                f"{cost['batch_8']:.3f} ms (batches of 8), medians; means "
                f"{cost['batch_1_mean']:.3f} and {cost['batch_8_mean']:.3f} ms"
            )
    return "\n".join(lines)
