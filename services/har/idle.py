"""The "no gesture" outcome: a model of the wearer's motion when performing no gesture.

Idle motion (weight shifts, fidgets, looks, non-task motion, handovers) can come as close to
a gesture's model as a gesture made a little otherwise does. Every gesture model says how
likely a window is as that gesture; this model says how likely it is as no gesture: a
Gaussian mixture over the feature rows (gravity and body acceleration, as the recogniser
computes them) of recordings without a gesture, time playing no part. A window a gesture
model accepts is that gesture only if the gesture explains it better than this model does by
``margin``: the gesture's distance (per step, :class:`~tandem.har.model.GestureModel`) below
the mean over the window's rows of this model's (``-2 log p`` less the constant the gesture
distances leave out), by at least ``margin``. It is the filler model of keyword spotting,
a likelihood ratio between the gesture and everything else.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .covariances import check_covariances
from .errors import HarError, TrainingError
from .preprocess import FEATURES

__all__ = ["IdleModel", "fit_idle_model"]


@dataclass(frozen=True, eq=False)
class IdleModel:
    """A Gaussian mixture of feature rows without a gesture.

    Attributes:
        weights: Mixture weights, shape (K,), summing to 1.
        means: Component means, shape (K, 6) [m/s^2] (columns as :data:`FEATURES`).
        covariances: Component covariances, shape (K, 6, 6) [(m/s^2)^2].
        margin: How much lower than this model's distance a gesture's must be for the
            window to be that gesture (dimensionless, as the distances).
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    margin: float

    def __post_init__(self) -> None:
        weights = np.asarray(self.weights, dtype=float)
        means = np.asarray(self.means, dtype=float)
        covariances = np.asarray(self.covariances, dtype=float)
        dims = len(FEATURES)
        count = len(weights)
        if weights.ndim != 1 or count == 0:
            raise HarError(f"idle model: weights must have shape (K >= 1,), got {weights.shape}")
        if means.shape != (count, dims) or covariances.shape != (count, dims, dims):
            raise HarError(
                f"idle model: means {means.shape} and covariances {covariances.shape} must be"
                f" ({count}, {dims}) and ({count}, {dims}, {dims})"
            )
        arrays = (weights, means, covariances)
        if not all(np.all(np.isfinite(array)) for array in arrays):
            raise HarError("idle model: weights, means and covariances must be finite")
        if np.any(weights <= 0.0) or not abs(weights.sum() - 1.0) < 1e-6:
            raise HarError(f"idle model: weights must be positive and sum to 1, got {weights}")
        check_covariances(covariances, "idle model")
        if not (math.isfinite(self.margin) and self.margin >= 0.0):
            raise HarError(f"idle model: margin must be >= 0, got {self.margin}")
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "means", means)
        object.__setattr__(self, "covariances", covariances)

    @cached_property
    def _cholesky(self) -> np.ndarray:
        return np.linalg.cholesky(self.covariances)

    @cached_property
    def _whitening(self) -> np.ndarray:
        return np.linalg.inv(self._cholesky)

    @cached_property
    def _offsets(self) -> np.ndarray:
        """``2 log w_k - log det_k``: -2 log p(x) = -2 logsumexp_k(log w_k - (d_k(x) +
        log det_k + 6 log 2 pi) / 2), and the gesture distances leave out 6 log 2 pi."""
        log_dets = 2.0 * np.log(np.diagonal(self._cholesky, axis1=1, axis2=2)).sum(axis=1)
        return 2.0 * np.log(self.weights) - log_dets

    @property
    def components(self) -> int:
        """Mixture components."""
        return len(self.weights)

    def row_distances(self, features: np.ndarray) -> np.ndarray:
        """``-2 log p(row)`` less ``6 log 2 pi`` of feature rows (N, 6); shape (N,)."""
        centred = features[:, None, :] - self.means[None]  # (N, K, 6)
        whitened = np.einsum("kij,nkj->nki", self._whitening, centred)
        exponents = self._offsets[None] - np.einsum("nki,nki->nk", whitened, whitened)
        top = exponents.max(axis=1)
        return -(top + 2.0 * np.log(np.exp((exponents - top[:, None]) / 2.0).sum(axis=1)))


def fit_idle_model(
    features: Sequence[np.ndarray],
    components: int,
    margin: float,
    max_points: int = 30_000,
    variance_floor: float = 0.05,
    seed: int = 0,
) -> IdleModel:
    """The idle model of the feature rows (N_i, 6) of recordings without a gesture, by EM
    (scikit-learn's ``GaussianMixture``, full covariances, ``variance_floor`` added to their
    diagonals [(m/s^2)^2]) over at most ``max_points`` rows drawn with ``seed``."""
    from sklearn.mixture import GaussianMixture

    if not features:
        raise TrainingError("idle model: no recording without a gesture to fit it on")
    rows = np.concatenate([np.asarray(block, dtype=float).reshape(-1, 6) for block in features])
    if len(rows) < 10 * components:
        raise TrainingError(f"idle model: {len(rows)} rows for {components} components")
    rng = np.random.default_rng(seed)
    if len(rows) > max_points:
        rows = rows[rng.choice(len(rows), max_points, replace=False)]
    mixture = GaussianMixture(
        components, covariance_type="full", reg_covar=variance_floor, random_state=seed
    ).fit(rows)
    return IdleModel(mixture.weights_, mixture.means_, mixture.covariances_, margin)
