"""Offline training: per gesture, aligned examples, GMMs over (t, gravity) and (t, body), GMR.

The reference method fits the mixtures to recordings already cut to the gesture. Trials as
recorded are not cut (a person stands still before and after, or repeats a periodic motion),
so training alternates fitting and alignment: start from the centre of each recording, fit,
then find in each recording the window (position and time scale) closest to the model, the
same search the online recogniser does, and fit again.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from tandem.recordings import Recording

from .errors import TrainingError
from .gmr import fit_mixture, regress
from .idle import fit_idle_model
from .model import GestureModel, ModelSet
from .preprocess import (
    Calibration,
    FilterSpec,
    GravitySplitter,
    OrientationCalibrator,
    as_right_wrist,
)
from .resample import resample

__all__ = ["TrainingConfig", "features_of", "train", "train_gesture"]

Progress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class TrainingConfig:
    """How models are trained.

    Attributes:
        rate_hz: Model sample rate [Hz]; recordings are resampled to it.
        filter: Gravity filter.
        calibration_s: Rest estimate at the start of each stream for the orientation
            normalisation (:class:`~tandem.har.preprocess.Calibration`) [s]; 0 (default):
            none (on WHARF it did not raise the balanced accuracy, docs/har.md).
        max_components: Largest mixture tried (the Bayesian information criterion picks).
        steps: Time steps of an expected curve (windows are resampled to them).
        duration_fraction: Model duration as a fraction of the median recording duration.
        min_duration_s: Shortest model duration [s].
        max_duration_s: Longest model duration [s].
        repeated_s: Gestures made of one motion repeated (screwing's strokes): label -> the
            stretch of the repetition their model covers [s], whatever the gesture's length;
            the model is matched wherever that stretch falls in the gesture, and the
            recogniser takes a run of matches for one gesture.
        scales: Time scales windows are compared at.
        alignment_rounds: Fit-and-align rounds after the first fit.
        max_points: Samples given to EM per mixture (a random subset beyond it).
        variance_floor: Added to the gravity variances of the expected curve [(m/s^2)^2]:
            sensor noise and person-to-person spread the training set under-represents.
        body_variance_floor: The same for the body acceleration [(m/s^2)^2].
        threshold_quantile: Quantile of the training distances a threshold starts from.
        threshold_margin: Added to that quantile (distances are per-step negative
            log-likelihoods: a margin of 1 allows windows e^0.5 times less likely per step).
        negative_margin: How far below the closest negative window a threshold stays.
        idle_components: Components of the idle model (the "no gesture" outcome,
            :class:`~tandem.har.idle.IdleModel`) fitted on the negatives without a gesture;
            0: none, and those negatives lower the thresholds instead.
        idle_margin: The idle model's margin (dimensionless, as the distances).
        seed: Seed of the subsets and of the k-means initialisation.
    """

    rate_hz: float = 32.0
    filter: FilterSpec = field(default_factory=FilterSpec)
    calibration_s: float = 0.0
    max_components: int = 4
    steps: int = 32
    duration_fraction: float = 0.7
    min_duration_s: float = 1.0
    max_duration_s: float = 8.0
    repeated_s: Mapping[str, float] = field(default_factory=dict)
    scales: tuple[float, ...] = (0.8, 1.0, 1.25)
    alignment_rounds: int = 1
    max_points: int = 3000
    variance_floor: float = 0.05
    body_variance_floor: float = 0.05
    threshold_quantile: float = 1.0
    threshold_margin: float = 4.0
    negative_margin: float = 0.5
    idle_components: int = 0
    idle_margin: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        checks = {
            "rate_hz": 1.0 <= self.rate_hz <= 10_000.0,
            "calibration_s": 0.0 <= self.calibration_s <= 60.0,
            "max_components": self.max_components >= 1,
            "steps": 4 <= self.steps <= 1024,
            "duration_fraction": 0.0 < self.duration_fraction <= 1.0,
            "min_duration_s": 0.0 < self.min_duration_s <= self.max_duration_s,
            "repeated_s": all(
                math.isfinite(seconds) and 0.1 <= seconds <= 60.0
                for seconds in self.repeated_s.values()
            ),
            "scales": bool(self.scales) and all(0.25 <= s <= 4.0 for s in self.scales),
            "alignment_rounds": self.alignment_rounds >= 0,
            "max_points": self.max_points >= 100,
            "variance_floor": self.variance_floor >= 0.0,
            "body_variance_floor": self.body_variance_floor >= 0.0,
            "threshold_quantile": 0.0 < self.threshold_quantile <= 1.0,
            "threshold_margin": self.threshold_margin >= 0.0,
            "negative_margin": self.negative_margin >= 0.0,
            "idle_components": 0 <= self.idle_components <= 256,
            "idle_margin": math.isfinite(self.idle_margin) and self.idle_margin >= 0.0,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise TrainingError(
                "training config: bad "
                + ", ".join(f"{name}={getattr(self, name)!r}" for name in bad)
            )


def features_of(
    recording: Recording,
    rate_hz: float,
    spec: FilterSpec,
    calibration: Calibration | None = None,
) -> np.ndarray:
    """Features (N, 6) [m/s^2] of a recording at ``rate_hz`` [Hz], exactly as the online
    recogniser computes them (orientation normalised by ``calibration`` if given; a recording
    whose metadata say ``wrist: left`` mirrored onto a right wrist, as the recogniser does).
    When the metadata give the gesture's span (``t_start`` and ``t_end`` [s]), the whole
    recording runs through the filters and only the span is kept."""
    acceleration = recording.acceleration
    wrist = recording.metadata.get("wrist", "right")
    if wrist == "left":
        acceleration = as_right_wrist(acceleration, "left")
    elif wrist != "right":
        raise TrainingError(f"metadata wrist={wrist!r}: expected 'left' or 'right'")
    times, acceleration = resample(recording.stamps, acceleration, rate_hz)
    if calibration is not None:
        calibrator = OrientationCalibrator(rate_hz, calibration)
        acceleration = np.concatenate(
            (calibrator.push(times, acceleration)[1], calibrator.flush()[1])
        )
    features = GravitySplitter(rate_hz, spec).push(acceleration)
    span = _span(recording)
    if span is None:
        return features
    inside = (times >= span[0]) & (times <= span[1])
    if inside.sum() < 2:
        raise TrainingError(f"span {span} holds fewer than two samples of the recording")
    return features[inside]


def _span(recording: Recording) -> tuple[float, float] | None:
    if "t_start" not in recording.metadata and "t_end" not in recording.metadata:
        return None
    try:
        span = float(recording.metadata["t_start"]), float(recording.metadata["t_end"])
    except (KeyError, ValueError):
        raise TrainingError(
            f"metadata t_start={recording.metadata.get('t_start')!r}, "
            f"t_end={recording.metadata.get('t_end')!r}: expected two numbers [s]"
        ) from None
    if not (math.isfinite(span[0]) and math.isfinite(span[1]) and span[0] < span[1]):
        raise TrainingError(f"metadata span {span}: need t_start < t_end")
    return span


def train(
    recordings: Mapping[str, Sequence[Recording]],
    config: TrainingConfig | None = None,
    progress: Progress | None = None,
    metadata: Mapping[str, str] | None = None,
    negatives: Sequence[Recording] = (),
) -> ModelSet:
    """Trains one model per label of ``recordings`` (label -> its recordings).

    ``negatives`` are recordings of other motion (idle, other gestures): a threshold is
    lowered to ``negative_margin`` below the closest window of any negative (but not below
    the median training distance), so that such motion is not taken for the gesture. A
    negative whose metadata name ``gestures`` (comma-separated labels) performed in it sets
    the thresholds of the other labels only. With ``idle_components``, the negatives
    without a gesture train the idle model instead of lowering thresholds.
    ``progress(done, total, label)`` is called as each gesture is done.
    """
    config = config or TrainingConfig()
    if not recordings:
        raise TrainingError("no gesture to train")
    calibration = _calibration([r for group in recordings.values() for r in group], config)

    def featured(recording: Recording) -> np.ndarray:
        return features_of(recording, config.rate_hz, config.filter, calibration)

    negative_features = [
        (set(filter(None, recording.metadata.get("gestures", "").split(","))), featured(recording))
        for recording in negatives
    ]
    idle = None
    if config.idle_components:
        idle = fit_idle_model(
            [features for labels, features in negative_features if not labels],
            config.idle_components,
            config.idle_margin,
            seed=config.seed,
        )
        negative_features = [(labels, features) for labels, features in negative_features if labels]
    models = []
    for done, (label, group) in enumerate(recordings.items(), start=1):
        features = [featured(recording) for recording in group]
        others = [features for labels, features in negative_features if label not in labels]
        models.append(train_gesture(label, features, config, others))
        if progress is not None:
            progress(done, len(recordings), label)
    info = {"classes": ",".join(recordings), **(metadata or {})}
    info["examples"] = ",".join(f"{label}:{len(group)}" for label, group in recordings.items())
    return ModelSet(tuple(models), config.rate_hz, config.filter, info, calibration, idle=idle)


def _rest_directions(recordings: Sequence[Recording], config: TrainingConfig) -> np.ndarray:
    """Unit direction (N, 3) of the mean acceleration over the first ``calibration_s`` of
    each recording, in the sensor frame (zero if that mean is)."""
    count = max(1, round(config.calibration_s * config.rate_hz))
    directions = np.zeros((len(recordings), 3))
    for index, recording in enumerate(recordings):
        rest = resample(recording.stamps, recording.acceleration, config.rate_hz)[1][:count]
        norm = np.linalg.norm(rest.mean(axis=0))
        if norm > 0.0:
            directions[index] = rest.mean(axis=0) / norm
    return directions


def _calibration(recordings: Sequence[Recording], config: TrainingConfig) -> Calibration | None:
    """The normalisation of ``config`` onto the mean rest direction of ``recordings``."""
    if config.calibration_s == 0.0:
        return None
    mean = _rest_directions(recordings, config).mean(axis=0)
    if np.linalg.norm(mean) < 1e-6:
        raise TrainingError("calibration: the recordings' rest directions cancel out")
    canonical = mean / np.linalg.norm(mean)
    return Calibration(
        config.calibration_s, (float(canonical[0]), float(canonical[1]), float(canonical[2]))
    )


def train_gesture(
    label: str,
    features: Sequence[np.ndarray],
    config: TrainingConfig,
    negatives: Sequence[np.ndarray] = (),
) -> GestureModel:
    """The model of one gesture from the features (N_i, 6) of its recordings (and of
    recordings of other motion, ``negatives``, for the threshold)."""
    if len(features) < 2:
        raise TrainingError(f"{label}: {len(features)} recording(s); at least 2 are needed")
    durations = np.array([len(f) - 1 for f in features]) / config.rate_hz
    duration_s = config.repeated_s.get(label) or float(
        np.clip(
            config.duration_fraction * np.median(durations),
            config.min_duration_s,
            config.max_duration_s,
        )
    )
    window = round(duration_s * config.rate_hz) + 1
    start = _liveliest if label in config.repeated_s else _centre
    crops = np.stack([start(f, window, config.steps) for f in features])
    model = _fit(label, duration_s, crops, config)
    for _ in range(config.alignment_rounds):
        crops = np.stack([_aligned(model, f, config.rate_hz) for f in features])
        model = _fit(label, duration_s, crops, config)
    distances = model.distance(crops)
    own = float(np.quantile(distances, config.threshold_quantile))
    threshold = own + config.threshold_margin
    closest = min((_closest(model, f, config.rate_hz) for f in negatives), default=np.inf)
    if closest - config.negative_margin < threshold:
        threshold = max(closest - config.negative_margin, float(np.median(distances)))
    return GestureModel(
        label,
        duration_s,
        model.mean,
        model.covariance,
        threshold,
        model.scales,
        model.components,
        repeated=label in config.repeated_s,
    )


def _fit(label: str, duration_s: float, crops: np.ndarray, config: TrainingConfig) -> GestureModel:
    """A model (with a placeholder threshold) from crops (M, T, 6) at the model's steps."""
    examples, steps, _ = crops.shape
    times = np.linspace(0.0, duration_s, steps)
    rng = np.random.default_rng(config.seed)
    mean = np.empty((steps, 6))
    covariance = np.zeros((steps, 6, 6))
    components: list[int] = []
    max_components = min(config.max_components, max(1, examples * steps // 20))
    floors = (config.variance_floor, config.body_variance_floor)
    for block, floor in zip((slice(0, 3), slice(3, 6)), floors, strict=True):
        data = np.column_stack((np.tile(times, examples), crops[:, :, block].reshape(-1, 3)))
        if len(data) > config.max_points:
            data = data[rng.choice(len(data), config.max_points, replace=False)]
        try:
            mixture = fit_mixture(data, max_components, seed=config.seed)
        except TrainingError as error:
            raise TrainingError(f"{label}: {error}") from error
        curve = regress(mixture, times)
        mean[:, block] = curve.mean
        covariance[:, block, block] = curve.covariance + floor * np.eye(3)
        components.append(len(mixture.weights))
    gravity, body = components
    return GestureModel(label, duration_s, mean, covariance, 1.0, config.scales, (gravity, body))


def _liveliest(features: np.ndarray, window: int, steps: int) -> np.ndarray:
    """The ``window`` rows over which the gravity direction varies most (the repetition, not
    the reach before it or the stillness after), or the whole recording if shorter, at
    ``steps`` steps."""
    if len(features) <= window:
        return _stretched(features, steps)
    sums = np.cumsum(np.vstack((np.zeros((1, 3)), features[:, :3])), axis=0)
    squares = np.cumsum(np.vstack((np.zeros((1, 3)), features[:, :3] ** 2)), axis=0)
    mean = (sums[window:] - sums[:-window]) / window
    spread = ((squares[window:] - squares[:-window]) / window - mean**2).sum(axis=1)
    start = int(np.argmax(spread))
    return _stretched(features[start : start + window], steps)


def _centre(features: np.ndarray, window: int, steps: int) -> np.ndarray:
    """The middle ``window`` rows, or the whole recording if shorter, at ``steps`` steps."""
    if len(features) > window:
        start = (len(features) - window) // 2
        features = features[start : start + window]
    return _stretched(features, steps)


def _aligned(model: GestureModel, features: np.ndarray, rate_hz: float) -> np.ndarray:
    """The window of ``features`` closest to ``model`` (over positions and scales), at the
    model's steps; a recording shorter than every window is stretched."""
    lengths = model.window_lengths(rate_hz)
    if len(features) < min(lengths):
        return _stretched(features, model.length)
    ends = len(features) - min(lengths) + 1
    distances = model.scaled_distances(features, rate_hz, ends)
    end, scale = np.unravel_index(np.argmin(distances), distances.shape)
    history = features[: len(features) - ends + 1 + end]
    return model.window(history, rate_hz, int(scale))


def _closest(model: GestureModel, features: np.ndarray, rate_hz: float) -> float:
    """The smallest distance of any window of ``features`` to ``model``."""
    return float(model.scaled_distances(features, rate_hz, len(features)).min())


def _stretched(features: np.ndarray, length: int) -> np.ndarray:
    source = np.linspace(0.0, 1.0, len(features))
    target = np.linspace(0.0, 1.0, length)
    return np.column_stack([np.interp(target, source, column) for column in features.T])
