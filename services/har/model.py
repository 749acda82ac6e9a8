"""Gesture models: the expected acceleration pattern of a gesture and how far a window is."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .bank import PARTS, WindowBank
from .covariances import check_covariances
from .decision import DecisionLayer
from .errors import HarError
from .idle import IdleModel
from .preprocess import FEATURES, Calibration, FilterSpec, GravityFilter, design_gravity_filter

__all__ = ["LAYERS", "GestureModel", "ModelSet"]


@dataclass(frozen=True, eq=False)
class GestureModel:
    """One gesture: expected features and their covariance at each time step (from GMR).

    The expected curve is kept at T evenly spaced steps over the gesture's duration. A window
    of the stream is compared with the model at several time scales (a person may be faster
    or slower than the training average): the last ``scale * duration_s`` of samples is
    resampled to the T steps, and the distance is the mean over the steps of the squared
    Mahalanobis distance plus the log-determinant of the covariance (the per-step negative
    log-likelihood, times 2, without the constant). The best scale counts.

    Attributes:
        label: Gesture label.
        duration_s: Duration of the gesture at scale 1 [s].
        mean: Expected features at the T steps, shape (T, 6) [m/s^2] (columns as
            :data:`FEATURES`).
        covariance: Their covariances, shape (T, 6, 6) [(m/s^2)^2]; block-diagonal (gravity
            and body are modelled apart).
        threshold: Distance above which a window is not this gesture (dimensionless).
        scales: Time scales a window is compared at (1: the model's own duration).
        components: Mixture components of the gravity and of the body model.
        repeated: The model is of a stretch of a repeated motion (screwing's strokes): the
            recogniser takes a run of its matches for one gesture.
    """

    label: str
    duration_s: float
    mean: np.ndarray
    covariance: np.ndarray
    threshold: float
    scales: tuple[float, ...] = (1.0,)
    components: tuple[int, int] = (0, 0)
    repeated: bool = False

    def __post_init__(self) -> None:
        where = f"model {self.label!r}"
        if not self.label or not self.label.isprintable():
            raise HarError(f"model label {self.label!r}: must be a non-empty printable name")
        mean, covariance = np.asarray(self.mean, float), np.asarray(self.covariance, float)
        dims = len(FEATURES)
        if mean.ndim != 2 or mean.shape[1] != dims or mean.shape[0] < 2:
            raise HarError(f"{where}: mean must have shape (T >= 2, {dims}), got {mean.shape}")
        if covariance.shape != (mean.shape[0], dims, dims):
            raise HarError(
                f"{where}: covariance must have shape {(mean.shape[0], dims, dims)}, "
                f"got {covariance.shape}"
            )
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(covariance))):
            raise HarError(f"{where}: mean and covariance must be finite")
        check_covariances(covariance, where)
        if np.any(covariance[:, :3, 3:] != 0.0) or np.any(covariance[:, 3:, :3] != 0.0):
            raise HarError(f"{where}: covariances must be block-diagonal (gravity, body)")
        if not math.isfinite(self.duration_s) or not 0.0 < self.duration_s <= 600.0:
            raise HarError(f"{where}: duration_s must be in (0, 600] s, got {self.duration_s}")
        if not math.isfinite(self.threshold) or self.threshold <= 0.0:
            raise HarError(f"{where}: threshold must be positive, got {self.threshold}")
        if not self.scales or any(not 0.25 <= scale <= 4.0 for scale in self.scales):
            raise HarError(f"{where}: scales must be in [0.25, 4], got {self.scales}")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "covariance", covariance)
        object.__setattr__(self, "scales", tuple(float(scale) for scale in self.scales))

    @property
    def length(self) -> int:
        """Time steps of the expected curve."""
        return len(self.mean)

    @property
    def times(self) -> np.ndarray:
        """Times of the steps from the start of the gesture [s], shape (T,)."""
        return np.linspace(0.0, self.duration_s, self.length)

    def window_lengths(self, rate_hz: float) -> tuple[int, ...]:
        """Samples at ``rate_hz`` [Hz] the window of each scale covers."""
        return tuple(max(2, round(scale * self.duration_s * rate_hz) + 1) for scale in self.scales)

    @cached_property
    def log_det(self) -> float:
        """Mean log-determinant of the covariances."""
        return float(np.mean(np.linalg.slogdet(self.covariance)[1]))

    @cached_property
    def part_log_dets(self) -> tuple[float, float]:
        """Mean log-determinants of the gravity and of the body blocks of the covariances."""
        gravity = np.linalg.slogdet(self.covariance[:, :3, :3])[1]
        body = np.linalg.slogdet(self.covariance[:, 3:, 3:])[1]
        return float(np.mean(gravity)), float(np.mean(body))

    @cached_property
    def whitening(self) -> np.ndarray:
        """W with |W (x - mean)|^2 the squared Mahalanobis distance, shape (T, 6, 6)."""
        return np.linalg.cholesky(np.linalg.inv(self.covariance)).transpose(0, 2, 1)

    def scaled_distances(self, history: np.ndarray, rate_hz: float, ends: int = 1) -> np.ndarray:
        """Distance at each scale of the windows ending at each of the last ``ends`` rows of
        ``history`` (features at ``rate_hz`` [Hz], shape (N, 6)); shape (ends, scales). A
        window reaching before the start of ``history`` is at infinite distance."""
        return WindowBank((self,), rate_hz).distances(history, ends)[:, 0, :]

    def window(self, history: np.ndarray, rate_hz: float, scale: int) -> np.ndarray:
        """The window of scale index ``scale`` ending at the last row of ``history``,
        resampled to the model's steps, shape (T, 6)."""
        return WindowBank((self,), rate_hz).window(history, scale)

    def distance(self, windows: np.ndarray) -> np.ndarray:
        """Distance of windows (M, T, 6) already at the model's steps; shape (M,)."""
        whitened = np.einsum("tij,mtj->mti", self.whitening, windows - self.mean)
        return np.einsum("mti,mti->m", whitened, whitened) / self.length + self.log_det


LAYERS = ("decision", "turned_decision")
"""The decision layers a model set may hold, by attribute (None: none)."""


@dataclass(frozen=True, eq=False)
class ModelSet:
    """The models a recogniser compares the stream with.

    Attributes:
        models: One model per gesture, labels unique.
        rate_hz: Sample rate of the models [Hz]; streams are resampled to it.
        filter: The gravity filter the features were computed with.
        metadata: Free-form provenance (training data, classes, date).
        calibration: The orientation normalisation of each stream, or None (raw sensor
            frame).
        decision: The layer that picks the gesture from every model's distances and the
            window cues, or None (the closest accepted model wins).
        turned_decision: With ``decision``, optionally the layer asked where no model
            accepts a window as the sensor reads it but some model accepts it turned to
            align with the model's gravity (a sensor mounted otherwise); its inputs are the
            turned distances (:meth:`~tandem.har.bank.WindowBank.turned_part_distances_at`)
            and the cues.
        idle: The "no gesture" outcome (:class:`~tandem.har.idle.IdleModel`): a window is a
            gesture only if that gesture's model explains it better than idle motion does;
            None: every window a model accepts may be its gesture.
        filter_design: ``filter`` designed at ``rate_hz`` (None: designed here, with
            :func:`~tandem.har.preprocess.design_gravity_filter`; a model file carries it,
            so that recognising needs no filter design).
    """

    models: tuple[GestureModel, ...]
    rate_hz: float
    filter: FilterSpec = field(default_factory=FilterSpec)
    metadata: dict[str, str] = field(default_factory=dict)
    calibration: Calibration | None = None
    decision: DecisionLayer | None = None
    turned_decision: DecisionLayer | None = None
    idle: IdleModel | None = None
    filter_design: GravityFilter | None = None

    def __post_init__(self) -> None:
        if not self.models:
            raise HarError("a model set needs at least one model")
        labels = [model.label for model in self.models]
        duplicates = sorted({label for label in labels if labels.count(label) > 1})
        if duplicates:
            raise HarError(f"duplicate model labels: {', '.join(duplicates)}")
        if not math.isfinite(self.rate_hz) or not 1.0 <= self.rate_hz <= 10_000.0:
            raise HarError(f"rate_hz: must be in [1, 10000] Hz, got {self.rate_hz}")
        if self.calibration is not None:
            seconds, canonical = self.calibration
            if not (math.isfinite(seconds) and 0.0 < seconds <= 60.0):
                raise HarError(f"calibration: seconds must be in (0, 60], got {seconds}")
            if len(canonical) != 3 or not abs(math.hypot(*canonical) - 1.0) < 1e-6:
                raise HarError(f"calibration: canonical must be a unit 3-vector, got {canonical}")
        if self.turned_decision is not None:
            if self.decision is None:
                raise HarError("turned_decision: needs a decision layer beside it")
            if self.turned_decision.cues != self.decision.cues:
                raise HarError("turned_decision: its cues must be the decision layer's")
        for name in LAYERS:
            layer = getattr(self, name)
            if layer is None:
                continue
            if self.calibration is not None:
                raise HarError(f"{name}: not supported with an orientation calibration")
            if layer.labels != tuple(labels):
                raise HarError(f"{name}: labels {layer.labels} are not the models' {tuple(labels)}")
            scales = max(len(model.scales) for model in self.models)
            expected = len(self.models) * scales * len(PARTS)
            if layer.distance_inputs != expected:
                raise HarError(
                    f"{name}: {layer.distance_inputs} distance inputs; the models give "
                    f"{expected} ({len(self.models)} models x {scales} scales x {len(PARTS)})"
                )
        object.__setattr__(self, "models", tuple(self.models))
        try:
            design = self.filter_design or design_gravity_filter(self.rate_hz, self.filter)
            design.check()
        except ValueError as error:
            raise HarError(str(error)) from None
        object.__setattr__(self, "filter_design", design)

    @property
    def labels(self) -> tuple[str, ...]:
        """Gesture labels, in model order."""
        return tuple(model.label for model in self.models)

    @property
    def history_length(self) -> int:
        """Samples the longest window needs."""
        return max(max(model.window_lengths(self.rate_hz)) for model in self.models)

    def __getitem__(self, label: str) -> GestureModel:
        for model in self.models:
            if model.label == label:
                return model
        raise KeyError(f"no model {label!r}; models: {', '.join(self.labels)}")
