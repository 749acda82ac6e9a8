"""Evaluation: recordings streamed through the online recogniser, scored per file."""

from __future__ import annotations

import multiprocessing
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from threadpoolctl import threadpool_limits

from tandem.recordings import Recording

from .dataset import Example, held_still
from .errors import HarError
from .model import ModelSet
from .recogniser import Detection, Recogniser
from .stacking import DecisionConfig, train_with_decision
from .training import TrainingConfig, train

__all__ = [
    "UNKNOWN",
    "EvaluationReport",
    "FilePrediction",
    "evaluate",
    "leave_one_wearer_out",
    "score",
    "stream_recording",
]

UNKNOWN = "unknown"
"""The prediction for a file in which no gesture was recognised."""

BATCH_SAMPLES = 8
"""Samples per pushed batch (a 32 Hz wearable publishing 4 batches a second)."""


class FilePrediction(NamedTuple):
    """What the recogniser made of one recording.

    Attributes:
        path: The recording.
        wearer: Who performed it.
        label: The true gesture.
        predicted: The label whose events cover the most time (ties: of the closest
            event), or :data:`UNKNOWN` when there was none.
        confidence: The confidence of that label's closest event (0 for unknown).
        events: Every event's label, in order.
    """

    path: str
    wearer: str
    label: str
    predicted: str
    confidence: float
    events: tuple[str, ...]


@dataclass(frozen=True)
class EvaluationReport:
    """Per-file predictions and the scores they make.

    Attributes:
        predictions: One per recording.
        labels: The true labels, in order; the confusion matrix has one more column,
            :data:`UNKNOWN`.
        confusion: confusion[i][j]: files of label i predicted as column j.
        precision: Per predicted label (no prediction of it: 0).
        recall: Per true label.
        accuracy: Files predicted right over all files.
        balanced_accuracy: Mean recall over the true labels.
        step_ms_median: Median recogniser cost per incoming sample [ms].
        folds: Per held-out wearer of a cross-validation, the scores of that fold alone
            (files, accuracy, balanced_accuracy over the labels the wearer performed,
            step_ms_median); empty for a plain evaluation.
    """

    predictions: tuple[FilePrediction, ...]
    labels: tuple[str, ...]
    confusion: tuple[tuple[int, ...], ...]
    precision: dict[str, float]
    recall: dict[str, float]
    accuracy: float
    balanced_accuracy: float
    step_ms_median: float
    folds: dict[str, dict[str, float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The report as plain JSON-ready data."""
        return {
            "files": [prediction._asdict() for prediction in self.predictions],
            "labels": list(self.labels),
            "columns": [*self.labels, UNKNOWN],
            "confusion": [list(row) for row in self.confusion],
            "precision": self.precision,
            "recall": self.recall,
            "accuracy": self.accuracy,
            "balanced_accuracy": self.balanced_accuracy,
            "step_ms_median": self.step_ms_median,
            "folds": self.folds,
        }


def stream_recording(
    recogniser: Recogniser, recording: Recording
) -> tuple[list[Detection], list[float]]:
    """Streams a recording in batches of :data:`BATCH_SAMPLES`. Returns the detections and
    the cost of each batch per sample [ms]."""
    stamps, acceleration = recording.stamps, recording.acceleration
    recogniser.reset()
    detections: list[Detection] = []
    costs = []
    for first in range(0, len(stamps), BATCH_SAMPLES):
        last = min(first + BATCH_SAMPLES, len(stamps))
        start = time.perf_counter()
        step = recogniser.push(stamps[first:last], acceleration[first:last])
        costs.append((time.perf_counter() - start) * 1e3 / (last - first))
        detections.extend(step.detections)
    detections.extend(recogniser.finish())
    return detections, costs


def evaluate(
    models: ModelSet,
    examples: Sequence[Example],
    progress: Callable[[int, int], None] | None = None,
) -> EvaluationReport:
    """Streams every example through a :class:`Recogniser` of ``models`` and scores it.

    Each example is a stream of its own, without the mounting estimate (``mounting=None``):
    a trial of some seconds holds too few gravity directions for one, and the protocol of
    the trial figures (``docs/har.md``) was fixed without it."""
    recogniser = Recogniser(models, mounting=None)
    window_s = models.history_length / models.rate_hz
    predictions = []
    costs: list[float] = []
    for count, example in enumerate(examples, start=1):
        padded = held_still(example.recording, window_s)
        detections, batch_costs = stream_recording(recogniser, padded)
        costs.extend(batch_costs)
        predictions.append(_prediction(example, detections))
        if progress is not None:
            progress(count, len(examples))
    labels = tuple(dict.fromkeys([*models.labels, *(e.label for e in examples)]))
    return score(predictions, labels, float(np.median(costs)) if costs else 0.0)


def leave_one_wearer_out(
    examples: Sequence[Example],
    config: TrainingConfig | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    decision: DecisionConfig | None = None,
    jobs: int = 1,
) -> EvaluationReport:
    """Trains without each wearer in turn and evaluates on that wearer's recordings only; the
    report pools every fold. A wearer whose removal leaves a gesture without two training
    recordings keeps that gesture's recordings in training only for the other folds; such a
    fold is skipped. With ``decision``, each fold also trains a decision layer on its
    training wearers alone (:func:`~tandem.har.stacking.train_with_decision`). With ``jobs``
    above 1, that many processes run the folds, each with one BLAS/OpenMP thread; the result
    is the same."""
    if not 1 <= jobs <= 64:
        raise HarError(f"jobs: must be in [1, 64], got {jobs}")
    config = config or TrainingConfig()
    wearers = sorted({example.wearer for example in examples})
    labels = tuple(dict.fromkeys(example.label for example in examples))
    outcomes: dict[str, EvaluationReport | None] = {}
    if jobs == 1:
        for wearer in wearers:
            outcomes[wearer] = _run_fold(examples, wearer, labels, config, decision)
            if progress is not None:
                progress(len(outcomes), len(wearers), wearer)
    else:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            min(jobs, len(wearers)), context, _start_worker, (tuple(examples),)
        ) as pool:
            pending = {
                pool.submit(_worker_fold, wearer, labels, config, decision): wearer
                for wearer in wearers
            }
            for future in as_completed(pending):
                outcomes[pending[future]] = future.result()
                if progress is not None:
                    progress(len(outcomes), len(wearers), pending[future])
    done = [(wearer, outcome) for wearer in wearers if (outcome := outcomes[wearer]) is not None]
    predictions = [p for _, outcome in done for p in outcome.predictions]
    costs = [outcome.step_ms_median for _, outcome in done]
    folds = {
        wearer: {
            "files": len(outcome.predictions),
            "accuracy": outcome.accuracy,
            "balanced_accuracy": outcome.balanced_accuracy,
            "step_ms_median": outcome.step_ms_median,
        }
        for wearer, outcome in done
    }
    report = score(predictions, labels, float(np.median(costs)) if costs else 0.0)
    return replace(report, folds=folds)


def _run_fold(
    examples: Sequence[Example],
    wearer: str,
    labels: tuple[str, ...],
    config: TrainingConfig,
    decision: DecisionConfig | None,
) -> EvaluationReport | None:
    """Trains without ``wearer`` and evaluates on their recordings; None when a label would
    have fewer than two training recordings."""
    training: dict[str, list[Recording]] = defaultdict(list)
    who: dict[str, list[str]] = defaultdict(list)
    for example in examples:
        if example.wearer != wearer:
            training[example.label].append(example.recording)
            who[example.label].append(example.wearer)
    if not all(len(training[label]) >= 2 for label in labels):
        return None
    recordings = {label: training[label] for label in labels}
    models = (
        train(recordings, config)
        if decision is None
        else train_with_decision(recordings, who, config, decision)
    )
    return evaluate(models, [e for e in examples if e.wearer == wearer])


_worker_examples: tuple[Example, ...] = ()


def _start_worker(examples: tuple[Example, ...]) -> None:
    """Keeps the examples in a fold worker, limited to one BLAS/OpenMP thread (two folds
    with a thread per core each oversubscribe the machine)."""
    global _worker_examples
    _worker_examples = examples
    threadpool_limits(1)


def _worker_fold(
    wearer: str,
    labels: tuple[str, ...],
    config: TrainingConfig,
    decision: DecisionConfig | None,
) -> EvaluationReport | None:
    return _run_fold(_worker_examples, wearer, labels, config, decision)


def score(
    predictions: Sequence[FilePrediction], labels: Sequence[str], step_ms_median: float
) -> EvaluationReport:
    """Confusion matrix, precision, recall and accuracies of per-file predictions."""
    labels = tuple(labels)
    columns = (*labels, UNKNOWN)
    confusion = np.zeros((len(labels), len(columns)), dtype=int)
    for prediction in predictions:
        row = labels.index(prediction.label)
        column = columns.index(prediction.predicted) if prediction.predicted in columns else -1
        confusion[row, column] += 1
    support = confusion.sum(axis=1)
    predicted = confusion.sum(axis=0)
    right = np.diag(confusion[:, : len(labels)])
    recall = {label: float(right[i] / support[i]) for i, label in enumerate(labels) if support[i]}
    precision = {
        label: float(right[i] / predicted[i]) if predicted[i] else 0.0
        for i, label in enumerate(labels)
    }
    total = int(support.sum())
    return EvaluationReport(
        predictions=tuple(predictions),
        labels=labels,
        confusion=tuple(tuple(int(v) for v in row) for row in confusion),
        precision=precision,
        recall=recall,
        accuracy=float(right.sum() / total) if total else 0.0,
        balanced_accuracy=float(np.mean(list(recall.values()))) if recall else 0.0,
        step_ms_median=step_ms_median,
    )


def _prediction(example: Example, detections: Sequence[Detection]) -> FilePrediction:
    """The file's label: the one whose events cover the most time (a short model fires more
    often over a long activity than a long one), ties to the closest event."""
    cover: dict[str, float] = defaultdict(float)
    for detection in detections:
        cover[detection.label] += detection.t_end - detection.t_start
    best = min(
        detections,
        key=lambda detection: (-cover[detection.label], detection.distance),
        default=None,
    )
    return FilePrediction(
        path=str(Path(example.path)),
        wearer=example.wearer,
        label=example.label,
        predicted=UNKNOWN if best is None else best.label,
        confidence=0.0 if best is None else best.confidence,
        events=tuple(detection.label for detection in detections),
    )
