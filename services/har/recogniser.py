"""The online recogniser: a stream of accelerations in, one event per performed gesture out."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .bank import WindowBank
from .errors import StreamError
from .model import ModelSet
from .preprocess import GravitySplitter
from .resample import StreamResampler

__all__ = ["Detection", "Recogniser", "Step"]


class Detection(NamedTuple):
    """A recognised gesture.

    Attributes:
        label: Gesture label.
        confidence: ``1 - exp(-margin)`` in [0, 1), where the margin is how far the best
            model's score lies below both zero (its threshold) and the runner-up's score.
        t_start: Start of the matching window [s, stream clock].
        t_end: End of the matching window [s, stream clock].
        score: The best model's distance less its threshold (negative).
    """

    label: str
    confidence: float
    t_start: float
    t_end: float
    score: float


class Step(NamedTuple):
    """What one batch produced.

    Attributes:
        detections: Gestures reported by this batch, oldest first.
        gap_s: Length of the silence before the batch when it restarted the stream [s], else
            None.
    """

    detections: tuple[Detection, ...]
    gap_s: float | None


class Recogniser:
    """Compares the windows of a stream with every model and reports gestures.

    Samples are resampled to the models' rate and preprocessed as in training. At every
    step each model's score is its distance less its threshold; the best model under 0 is a
    candidate. A candidate is reported once no better one came for ``hold_s``, and a window
    overlapping a reported gesture by more than ``max_overlap`` of its length is not a new
    gesture, so one performed gesture yields one event.

    Args:
        models: The gestures to recognise.
        hold_s: How long a candidate must stay the best before it is reported [s].
        max_gap_s: A longer silence between samples restarts the stream [s].
        max_overlap: Fraction of a window that may overlap the previous event.
    """

    def __init__(
        self,
        models: ModelSet,
        hold_s: float = 0.25,
        max_gap_s: float = 0.5,
        max_overlap: float = 0.25,
    ) -> None:
        for name, value, low, high in (
            ("hold_s", hold_s, 0.0, 10.0),
            ("max_gap_s", max_gap_s, 0.0, 60.0),
            ("max_overlap", max_overlap, 0.0, 1.0),
        ):
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError(f"{name}: must be in [{low}, {high}], got {value}")
        self.models = models
        self.hold_s = hold_s
        self.max_gap_s = max(max_gap_s, 1.5 / models.rate_hz)
        self.max_overlap = max_overlap
        self._thresholds = np.array([model.threshold for model in models.models])
        self._history_length = models.history_length
        self._bank = WindowBank(models.models, models.rate_hz)
        self._lengths = self._bank.lengths
        self._resampler = StreamResampler(models.rate_hz)
        self._splitter = GravitySplitter(models.rate_hz, models.filter)
        self.reset()

    def reset(self) -> None:
        """Forgets the stream (and a candidate not reported yet)."""
        self._resampler.reset()
        self._splitter.reset()
        self._history = np.empty((0, 6))
        self._candidate: Detection | None = None
        self._last_end = -math.inf
        self.last_scores: dict[str, float] = {}

    def push(self, stamps: np.ndarray, acceleration: np.ndarray) -> Step:
        """Adds samples: stamps (N,) [s], increasing and after the previous batch, and
        accelerations (N, 3) [m/s^2]. Raises :class:`StreamError`, changing nothing, on a
        bad batch."""
        stamps, acceleration = self._checked(stamps, acceleration)
        detections: list[Detection] = []
        gap_s = None
        last = self._resampler.last_stamp
        if last is not None and stamps[0] - last > self.max_gap_s:
            gap_s = float(stamps[0] - last)
            detections.extend(self.finish())
            self.reset()
        times, samples = self._resampler.push(stamps, acceleration)
        if len(times):
            detections.extend(self._advance(times, self._splitter.push(samples)))
        return Step(tuple(detections), gap_s)

    def finish(self) -> tuple[Detection, ...]:
        """Reports the candidate still held back (at the end of a stream)."""
        candidate, self._candidate = self._candidate, None
        if candidate is None:
            return ()
        self._last_end = candidate.t_end
        return (candidate,)

    def _advance(self, times: np.ndarray, features: np.ndarray) -> list[Detection]:
        count = len(features)
        history = np.concatenate((self._history, features))
        self._history = history[-self._history_length :]
        period = 1.0 / self.models.rate_hz
        scaled = self._bank.distances(history, count)  # (count, models, scales)
        best = scaled.argmin(axis=2)
        scores = np.take_along_axis(scaled, best[:, :, None], axis=2)[:, :, 0] - self._thresholds
        windows = self._lengths[np.arange(len(self._thresholds)) * scaled.shape[2] + best]
        self.last_scores = dict(zip(self.models.labels, scores[-1].tolist(), strict=True))
        detections = []
        for row in range(count):
            order = np.argsort(scores[row])
            best = order[0]
            best_score = float(scores[row, best])
            t_end = float(times[row])
            if best_score < 0.0:
                duration = (windows[row, best] - 1) * period
                t_start = t_end - duration
                fresh = t_start >= self._last_end - self.max_overlap * duration
                if fresh and (self._candidate is None or best_score < self._candidate.score):
                    second = float(scores[row, order[1]]) if len(order) > 1 else 0.0
                    confidence = 1.0 - math.exp(best_score - min(0.0, second))
                    label = self.models.models[best].label
                    self._candidate = Detection(label, confidence, t_start, t_end, best_score)
            if self._candidate is not None and t_end - self._candidate.t_end >= self.hold_s:
                detections.extend(self.finish())
        return detections

    def _checked(
        self, stamps: np.ndarray, acceleration: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        stamps = np.asarray(stamps, dtype=float)
        acceleration = np.asarray(acceleration, dtype=float)
        if stamps.ndim != 1 or len(stamps) == 0:
            raise StreamError(f"stamps: expected a non-empty 1-D array, got shape {stamps.shape}")
        if acceleration.shape != (len(stamps), 3):
            raise StreamError(
                f"acceleration: expected shape ({len(stamps)}, 3), got {acceleration.shape}"
            )
        for name, values in (("stamps", stamps), ("acceleration", acceleration)):
            bad = np.flatnonzero(~np.isfinite(values.reshape(len(stamps), -1)).all(axis=1))
            if len(bad):
                raise StreamError(f"{name}: sample {bad[0]} is not finite")
        steps = np.flatnonzero(np.diff(stamps) <= 0.0)
        if len(steps):
            raise StreamError(
                f"stamps: sample {steps[0] + 1} ({stamps[steps[0] + 1]}) does not increase"
            )
        last = self._resampler.last_stamp
        if last is not None and stamps[0] <= last:
            raise StreamError(f"stamps: {stamps[0]} is not after the previous sample ({last})")
        return stamps, acceleration
