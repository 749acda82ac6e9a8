"""Gaussian Mixture Modelling over (t, x) and Gaussian Mixture Regression of x given t."""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture

from .errors import TrainingError

__all__ = ["ExpectedCurve", "Mixture", "fit_mixture", "regress"]


class Mixture(NamedTuple):
    """A Gaussian mixture over (t, x): time first, then the D values.

    Attributes:
        weights: Component weights, shape (K,).
        means: Component means, shape (K, 1 + D).
        covariances: Full component covariances, shape (K, 1 + D, 1 + D).
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray


class ExpectedCurve(NamedTuple):
    """The regression of x on t: expected values and their covariance at each time.

    Attributes:
        mean: Expected values, shape (T, D).
        covariance: Covariances, shape (T, D, D).
    """

    mean: np.ndarray
    covariance: np.ndarray


def fit_mixture(
    data: np.ndarray,
    max_components: int,
    *,
    seed: int = 0,
    regularisation: float = 1e-4,
) -> Mixture:
    """Fits mixtures of 1..``max_components`` components to ``data`` (N, 1 + D) by EM until
    convergence and keeps the one of lowest Bayesian information criterion.

    Args:
        data: Samples, time first.
        max_components: Largest number of components tried.
        seed: Seed of the k-means initialisation.
        regularisation: Added to the covariance diagonals (in data units squared).
    """
    if max_components < 1:
        raise TrainingError(f"max_components: must be at least 1, got {max_components}")
    if len(data) < 2 * (max_components + 1):
        raise TrainingError(f"{len(data)} samples are too few for {max_components} components")
    best: tuple[float, GaussianMixture] | None = None
    for components in range(1, max_components + 1):
        model = GaussianMixture(
            components,
            covariance_type="full",
            reg_covar=regularisation,
            max_iter=500,
            tol=1e-4,
            random_state=seed,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            model.fit(data)
        score = model.bic(data)
        if best is None or score < best[0]:
            best = (score, model)
    assert best is not None
    model = best[1]
    return Mixture(model.weights_.copy(), model.means_.copy(), model.covariances_.copy())


def regress(mixture: Mixture, times: np.ndarray) -> ExpectedCurve:
    """Gaussian Mixture Regression: E[x | t] and Cov[x | t] at each of ``times`` (T,).

    Each component gives a conditional Gaussian; they are weighted by the responsibility of
    each component for ``t``, and the covariance is that of the whole conditional mixture
    (law of total covariance).
    """
    times = np.asarray(times, dtype=float)
    mu_t = mixture.means[:, 0]
    mu_x = mixture.means[:, 1:]
    var_t = mixture.covariances[:, 0, 0]
    cov_xt = mixture.covariances[:, 1:, 0]
    cov_xx = mixture.covariances[:, 1:, 1:]
    offset = times[:, None] - mu_t[None, :]  # (T, K)
    log_h = np.log(mixture.weights)[None] - 0.5 * (offset**2 / var_t + np.log(2 * np.pi * var_t))
    log_h -= log_h.max(axis=1, keepdims=True)
    h = np.exp(log_h)
    h /= h.sum(axis=1, keepdims=True)
    gain = cov_xt / var_t[:, None]  # (K, D)
    means = mu_x[None] + offset[:, :, None] * gain[None]  # (T, K, D)
    conditional = cov_xx - np.einsum("ki,kj->kij", cov_xt, cov_xt) / var_t[:, None, None]
    mean = np.einsum("tk,tkd->td", h, means)
    spread = means - mean[:, None, :]
    covariance = np.einsum("tk,kij->tij", h, conditional) + np.einsum(
        "tk,tki,tkj->tij", h, spread, spread
    )
    return ExpectedCurve(mean, covariance)
