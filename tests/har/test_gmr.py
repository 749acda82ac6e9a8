"""GMM fitting with BIC selection, and GMR against a known curve."""

from __future__ import annotations

import numpy as np
import pytest

from tandem.har import TrainingError, fit_mixture, regress


def curve_data(noise: float, count: int = 4000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0, 2.0, count)
    values = np.column_stack((np.sin(np.pi * t), t, -(t**2))) + rng.normal(0, noise, (count, 3))
    return np.column_stack((t, values))


def test_regression_recovers_the_curve_and_its_noise() -> None:
    mixture = fit_mixture(curve_data(0.1), max_components=8)
    assert len(mixture.weights) > 2  # BIC wants more than a line for a sine
    times = np.linspace(0.2, 1.8, 9)
    curve = regress(mixture, times)
    expected = np.column_stack((np.sin(np.pi * times), times, -(times**2)))
    np.testing.assert_allclose(curve.mean, expected, atol=0.08)
    variances = np.diagonal(curve.covariance, axis1=1, axis2=2)
    assert np.all(variances > 0.1**2 * 0.5) and np.all(variances < 0.1**2 * 4)


def test_one_gaussian_is_plain_linear_regression() -> None:
    rng = np.random.default_rng(3)
    t = rng.uniform(0, 1, 2000)
    data = np.column_stack((t, 3 * t + 1 + rng.normal(0, 0.01, 2000), -t, 2 * t))
    mixture = fit_mixture(data, max_components=1)
    curve = regress(mixture, np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(curve.mean[:, 0], [1.0, 2.5, 4.0], atol=0.01)
    np.testing.assert_allclose(curve.mean[:, 1], [0.0, -0.5, -1.0], atol=0.01)


def test_covariances_are_symmetric_positive_definite() -> None:
    curve = regress(fit_mixture(curve_data(0.2, 1500), 4), np.linspace(-0.5, 2.5, 50))
    np.testing.assert_allclose(curve.covariance, curve.covariance.transpose(0, 2, 1))
    assert np.linalg.eigvalsh(curve.covariance).min() > 0.0


def test_too_few_samples_or_components_are_refused() -> None:
    with pytest.raises(TrainingError, match="too few"):
        fit_mixture(curve_data(0.1, 6), max_components=4)
    with pytest.raises(TrainingError, match="max_components"):
        fit_mixture(curve_data(0.1), max_components=0)
