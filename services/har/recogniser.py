"""The online recogniser: a stream of accelerations in, one event per performed gesture out."""

from __future__ import annotations

import math
from typing import NamedTuple, get_args

import numpy as np

from tandem.messages import Wrist

from .bank import WindowBank
from .cues import cues_at
from .decision import DecisionLayer
from .errors import StreamError
from .model import ModelSet
from .mounting import DEFAULT_MOUNTING, MountConfig, MountEstimator
from .preprocess import GravitySplitter, OrientationCalibrator, as_right_wrist
from .resample import StreamResampler

__all__ = ["MIN_TURN_RAD", "BatchResult", "Detection", "Recogniser"]

MIN_TURN_RAD = math.radians(60.0)
"""A window is compared turned (with a turned layer) only if the turn moves its mean gravity
by more than this [rad]: a sensor mounted otherwise than in training, not the spread of
postures and mountings among the training wearers (idle motion turned a little fits some
gesture)."""


class Detection(NamedTuple):
    """A recognised gesture.

    Attributes:
        label: Gesture label.
        confidence: ``1 - exp(-margin)`` in [0, 1), where the margin is how far the
            model's distance lies below both its threshold and the runner-up's distance;
            with a decision layer, the layer's probability of the label.
        t_start: Start of the matching window [s, stream clock].
        t_end: End of the matching window [s, stream clock].
        score: The model's distance less its threshold (negative).
        distance: The model's distance (per-step negative log-likelihood, times 2).
    """

    label: str
    confidence: float
    t_start: float
    t_end: float
    score: float
    distance: float


class BatchResult(NamedTuple):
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

    Samples are resampled to the models' rate and preprocessed as in training (with the models'
    orientation calibration, the first seconds of a stream, which set it, are compared once they are
    all in). At every step the models whose distance is under their threshold are accepted, and the
    accepted model of smallest distance (the most likely one) is a candidate. With a decision layer,
    once every model's window is in the stream, a step with any model accepted has as candidate the
    label the layer finds most probable (its model's best window); with a turned layer too, a step
    with no model accepted but some model accepting its window turned onto the model's gravity by
    more than :data:`MIN_TURN_RAD` (a sensor mounted otherwise) has the turned layer's. With an idle
    model in the set (:mod:`~tandem.har.idle`, the "no gesture" outcome), a model's window is a
    candidate only where the model explains it better than idle motion, by the idle model's margin.
    A candidate is reported once no better one (closer; with the layer, more probable) came for
    ``hold_s``, and a window overlapping a reported gesture by more than ``max_overlap`` of its
    length is not a new gesture, nor is a window of a ``repeated`` model (a stretch of a repeated
    motion, such as screwing's strokes) of the label last reported that starts within ``continue_s``
    of that gesture's end (the gesture goes on to the window's end), so one performed gesture yields
    one event.

    Args:
        models: The gestures to recognise.
        hold_s: How long a candidate must stay the closest before it is reported [s].
        max_gap_s: A longer silence between samples restarts the stream [s].
        max_overlap: Fraction of a window that may overlap the previous event.
        continue_s: How soon after a gesture's end a window of its ``repeated`` model
            continues it [s].
        wrist: The wrist the sensor is worn on (the models are of right wrists: a left
            wrist's samples are mirrored, :func:`~tandem.har.preprocess.as_right_wrist`).
        mounting: How the sensor's rotation on the wrist is estimated over the stream
            (:class:`~tandem.har.mounting.MountEstimator`, from the models' gravity curves);
            None: the sensor is taken as worn in training. A restart after a gap keeps the
            estimate (the same sensor on the same wrist); :meth:`reset` forgets it.

    Attributes:
        last_scores: Each model's distance less its threshold at the last sample.
        last_probabilities: With a decision layer, its (or the turned layer's) probability of
            each label at the last sample (empty where neither was asked: before every
            model's window is in the stream, or with no model accepted, even turned).
    """

    def __init__(
        self,
        models: ModelSet,
        hold_s: float = 0.25,
        max_gap_s: float = 0.5,
        max_overlap: float = 0.25,
        continue_s: float = 3.0,
        wrist: Wrist = "right",
        mounting: MountConfig | None = DEFAULT_MOUNTING,
    ) -> None:
        if wrist not in get_args(Wrist):
            raise ValueError(f"wrist: expected one of {get_args(Wrist)}, got {wrist!r}")
        for name, value, low, high in (
            ("hold_s", hold_s, 0.0, 10.0),
            ("max_gap_s", max_gap_s, 0.0, 60.0),
            ("max_overlap", max_overlap, 0.0, 1.0),
            ("continue_s", continue_s, 0.0, 10.0),
        ):
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError(f"{name}: must be in [{low}, {high}], got {value}")
        self.models = models
        self.hold_s = hold_s
        self.max_gap_s = max(max_gap_s, 1.5 / models.rate_hz)
        self.max_overlap = max_overlap
        self.continue_s = continue_s
        self.wrist = wrist
        self._thresholds = np.array([model.threshold for model in models.models])
        self._layer = models.decision
        self._cue_rows = 0 if self._layer is None else self._layer.cues.rows(models.rate_hz)[0]
        self._history_length = max(models.history_length, self._cue_rows)
        self._bank = WindowBank(models.models, models.rate_hz)
        self._lengths = self._bank.lengths
        self._resampler = StreamResampler(models.rate_hz)
        self._splitter = GravitySplitter(models.rate_hz, models.filter, models.filter_design)
        self._calibrator = (
            None
            if models.calibration is None
            else OrientationCalibrator(models.rate_hz, models.calibration)
        )
        self._mount = (
            None
            if mounting is None
            else MountEstimator(
                [model.mean[:, :3] for model in models.models], models.rate_hz, mounting
            )
        )
        self.reset()

    @property
    def mount_rotation(self) -> np.ndarray:
        """The rotation (3, 3) turning the sensor's frame into the models' (the identity
        without a mounting estimate)."""
        return np.eye(3) if self._mount is None else self._mount.rotation

    def reset(self) -> None:
        """Forgets the stream (its calibration, its mounting estimate, and a candidate not
        reported yet)."""
        if self._mount is not None:
            self._mount.reset()
        self._restart()

    def _restart(self) -> None:
        """Forgets the stream but for the mounting estimate (after a gap)."""
        self._resampler.reset()
        if self._calibrator is not None:
            self._calibrator.reset()
        self._splitter.reset()
        self._history = np.empty((0, 6))
        self._idle_rows = np.empty(0)  # the idle model's distance of each history row
        self._candidate: Detection | None = None
        self._candidate_cost = math.inf
        self._last_end = -math.inf
        self._last_label = ""
        self.last_scores: dict[str, float] = {}
        self.last_probabilities: dict[str, float] = {}

    def push(self, stamps: np.ndarray, acceleration: np.ndarray) -> BatchResult:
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
            self._restart()
        times, samples = self._resampler.push(stamps, as_right_wrist(acceleration, self.wrist))
        if self._calibrator is not None:
            times, samples = self._calibrator.push(times, samples)
        if len(times):
            detections.extend(self._advance_mounted(times, self._splitter.push(samples)))
        return BatchResult(tuple(detections), gap_s)

    def _advance_mounted(self, times: np.ndarray, features: np.ndarray) -> list[Detection]:
        """:meth:`_advance` of features (N, 6) turned into the models' frame by the mounting
        estimate, as far as its next estimate at a time. The rows up to an estimate are
        turned by the one before it, and the history is turned anew once it changes, so the
        result is the same however the stream is cut."""
        if self._mount is None:
            return self._advance(times, features)
        detections = []
        while len(features):
            count = min(len(features), self._mount.due)
            before = self._mount.rotation
            turned = (features[:count].reshape(-1, 3) @ before.T).reshape(-1, 6)
            detections.extend(self._advance(times[:count], turned))
            if self._mount.push(features[:count, :3]):
                change = self._mount.rotation @ before.T
                self._history = (self._history.reshape(-1, 3) @ change.T).reshape(-1, 6)
                if self.models.idle is not None:
                    self._idle_rows = self.models.idle.row_distances(self._history)
            times, features = times[count:], features[count:]
        return detections

    def finish(self) -> tuple[Detection, ...]:
        """Compares the samples still held back for the calibration and reports the
        candidate still held back (at the end of a stream)."""
        detections = []
        if self._calibrator is not None:
            times, samples = self._calibrator.flush()
            if len(times):
                detections.extend(self._advance_mounted(times, self._splitter.push(samples)))
        candidate, self._candidate = self._candidate, None
        if candidate is not None:
            self._reported(candidate)
            detections.append(candidate)
        return tuple(detections)

    def _advance(self, times: np.ndarray, features: np.ndarray) -> list[Detection]:
        count = len(features)
        history = np.concatenate((self._history, features))
        self._history = history[-self._history_length :]
        period = 1.0 / self.models.rate_hz
        parts = self._bank.part_distances(history, count)  # (count, models, scales, 2)
        distances, _, windows = self._best_scales(parts)
        scores = distances - self._thresholds
        self.last_scores = dict(zip(self.models.labels, scores[-1].tolist(), strict=True))
        if self._layer is None:
            costs = np.where(scores < 0.0, distances, np.inf)
        else:
            costs = self._decided(history, parts, distances, scores, windows)
        if self.models.idle is not None:
            costs = np.where(self._not_idle(features, distances, windows), costs, np.inf)
        bests = costs.argmin(axis=1).tolist()
        lowest = costs.min(axis=1).tolist()
        detections = []
        for row in range(count):
            best, cost = bests[row], lowest[row]
            t_end = float(times[row])
            if cost < math.inf:
                duration = (windows[row, best] - 1) * period
                t_start = t_end - duration
                model = self.models.models[best]
                label = model.label
                fresh = t_start >= self._last_end - self.max_overlap * duration
                continues = label == self._last_label and model.repeated
                if continues and t_start <= self._last_end + self.continue_s:
                    self._last_end = max(self._last_end, t_end)  # the gesture goes on
                elif fresh and (self._candidate is None or cost < self._candidate_cost):
                    if self._layer is None:
                        others = distances[row].copy()
                        others[best] = math.inf
                        second = float(others.min())
                        margin = max(0.0, min(-float(scores[row, best]), second - cost))
                        confidence = 1.0 - math.exp(-margin)
                    else:
                        confidence = math.exp(-cost)
                    self._candidate_cost = cost
                    self._candidate = Detection(
                        label,
                        confidence,
                        t_start,
                        t_end,
                        float(scores[row, best]),
                        float(distances[row, best]),
                    )
            if self._candidate is not None and t_end - self._candidate.t_end >= self.hold_s:
                detections.append(self._candidate)
                self._reported(self._candidate)
                self._candidate = None
        return detections

    def _not_idle(
        self, features: np.ndarray, distances: np.ndarray, windows: np.ndarray
    ) -> np.ndarray:
        """Where (count, models) a model's window is better explained by its gesture than by
        idle motion, by the idle model's margin; keeps the idle distances of the history's
        rows."""
        idle = self.models.idle
        assert idle is not None
        rows = np.concatenate((self._idle_rows, idle.row_distances(features)))
        self._idle_rows = rows[-self._history_length :]
        sums = np.concatenate(([0.0], np.cumsum(rows)))
        ends = len(rows) - len(features) + 1 + np.arange(len(features))  # one past each row
        starts = np.maximum(ends[:, None] - windows, 0)
        means = (sums[ends][:, None] - sums[starts]) / (ends[:, None] - starts)
        return distances <= means - idle.margin

    def _reported(self, detection: Detection) -> None:
        self._last_end = detection.t_end
        self._last_label = detection.label

    def _decided(
        self,
        history: np.ndarray,
        parts: np.ndarray,
        distances: np.ndarray,
        scores: np.ndarray,
        windows: np.ndarray,
    ) -> np.ndarray:
        """Costs (count, models): where every window is in the stream and any model is
        accepted, minus the layer's log-probability of each model's label; with a turned
        layer, where no model is accepted but one is once turned, minus the turned layer's
        (and there ``distances``, ``scores`` and ``windows`` become the turned windows'); else
        infinite. The cues and the layers are computed only where they are asked."""
        assert self._layer is not None
        costs = np.full(scores.shape, np.inf)
        self.last_probabilities = {}
        filled = np.isfinite(parts).all(axis=(1, 2, 3))
        accepted = (scores < 0.0).any(axis=1)
        first_row = len(history) - len(parts)
        asked = np.flatnonzero(filled & accepted)
        if len(asked):
            costs[asked] = self._costs(self._layer, history, first_row + asked, parts[asked])
        turned_layer = self.models.turned_decision
        unaccepted = np.flatnonzero(filled & ~accepted)
        if turned_layer is not None and len(unaccepted):
            turned_parts, tilt = self._bank.turned_part_distances_at(
                history, first_row + unaccepted
            )
            turned, scale, turned_windows = self._best_scales(turned_parts)
            tilted = np.take_along_axis(tilt, scale[:, :, None], axis=2)[:, :, 0]
            fits = ((turned < self._thresholds) & (tilted > MIN_TURN_RAD)).any(axis=1)
            rows = unaccepted[fits]
            if len(rows):
                distances[rows] = turned[fits]
                scores[rows] = turned[fits] - self._thresholds
                windows[rows] = turned_windows[fits]
                costs[rows] = self._costs(
                    turned_layer, history, first_row + rows, turned_parts[fits]
                )
        if np.isfinite(costs[-1]).any():
            labels = self._layer.labels
            self.last_probabilities = dict(zip(labels, np.exp(-costs[-1]).tolist(), strict=True))
        return costs

    def _best_scales(self, parts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """From part distances (E, models, scales, 2): each model's distance at its closest
        scale (E, models), that scale's index and its window length [rows], both (E, models)."""
        scaled = parts.sum(axis=3)
        scale = scaled.argmin(axis=2)
        distances = np.take_along_axis(scaled, scale[:, :, None], axis=2)[:, :, 0]
        windows = self._lengths[np.arange(scaled.shape[1]) * scaled.shape[2] + scale]
        return distances, scale, windows

    def _costs(
        self, layer: DecisionLayer, history: np.ndarray, end_rows: np.ndarray, parts: np.ndarray
    ) -> np.ndarray:
        """Minus the layer's log-probabilities of the windows ending at ``end_rows``."""
        cue_rows = cues_at(history, end_rows, self.models.rate_hz, layer.cues)
        return -layer.log_probabilities(layer.inputs(parts, cue_rows))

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
