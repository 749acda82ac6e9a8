"""The "no gesture" outcome: the idle model's distances, its refusals, and its gate in the
recogniser."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from tandem.har import HarError, Recogniser, TrainingError
from tandem.har.idle import IdleModel, fit_idle_model
from tandem.har.modelfile import DEFAULT_MODELS, load_models
from tandem.har.streams import stream_detections
from tandem.human.streams import record_stream


def test_row_distances_are_minus_twice_the_log_density_without_the_constant() -> None:
    rng = np.random.default_rng(0)
    idle = fit_idle_model([rng.normal(size=(500, 6)), rng.normal(3.0, 0.3, (500, 6))], 3, 0.0)
    rows = rng.normal(1.0, 2.0, (20, 6))
    densities = [
        np.log(weight) + multivariate_normal(mean, covariance).logpdf(rows)
        for weight, mean, covariance in zip(idle.weights, idle.means, idle.covariances, strict=True)
    ]
    expected = -2.0 * logsumexp(np.stack(densities), axis=0) - 6.0 * math.log(2.0 * math.pi)
    np.testing.assert_allclose(idle.row_distances(rows), expected, rtol=1e-10)
    assert idle.components == 3


def test_far_rows_have_finite_distances() -> None:
    idle = IdleModel(np.ones(1), np.zeros((1, 6)), np.eye(6)[None] * 0.01, 0.0)
    distances = idle.row_distances(np.full((2, 6), 1e3))
    assert np.all(np.isfinite(distances)) and distances[0] > 1e7


@pytest.mark.parametrize(
    ("weights", "means", "covariances", "margin", "message"),
    [
        (np.ones(2) / 2, np.zeros((1, 6)), np.eye(6)[None], 0.0, r"means \(1, 6\)"),
        (np.array([0.7]), np.zeros((1, 6)), np.eye(6)[None], 0.0, "sum to 1"),
        (np.ones(1), np.full((1, 6), np.nan), np.eye(6)[None], 0.0, "must be finite"),
        (np.ones(1), np.zeros((1, 6)), -np.eye(6)[None], 0.0, "positive definite"),
        (np.ones(1), np.zeros((1, 6)), (np.eye(6) + np.eye(6, k=1))[None], 0.0, "symmetric"),
        (np.ones(1), np.zeros((1, 6)), np.eye(6)[None], math.nan, "margin must be >= 0"),
        (np.empty(0), np.zeros((0, 6)), np.zeros((0, 6, 6)), 0.0, "weights must have shape"),
    ],
)
def test_a_bad_idle_model_is_refused_naming_what(
    weights, means, covariances, margin, message
) -> None:
    with pytest.raises(HarError, match=message):
        IdleModel(weights, means, covariances, margin)


def test_fitting_needs_rows_without_a_gesture() -> None:
    with pytest.raises(TrainingError, match="no recording without a gesture"):
        fit_idle_model([], 4, 0.0)
    with pytest.raises(TrainingError, match="12 rows for 4 components"):
        fit_idle_model([np.zeros((12, 6))], 4, 0.0)


def test_the_idle_model_gates_the_gestures_of_a_stream() -> None:
    """A gesture is reported only where its model explains the window better than idle motion
    by the margin: with an idle model of nothing the stream holds, the gestures are those of
    no idle model; with an unreachable margin, none."""
    shipped = load_models(DEFAULT_MODELS)
    assert shipped.idle is not None and shipped.idle.components == 16
    stream = record_stream(1003, "train", 0.5, 0)

    def labels(models) -> list[tuple[str, float]]:
        recogniser = Recogniser(models, wrist=stream.person.body.handedness)
        found = stream_detections(recogniser, stream.recording)
        return [(detection.label, round(detection.t_end, 3)) for detection in found]

    nothing = IdleModel(np.ones(1), np.full((1, 6), 1e3), np.eye(6)[None], 0.0)
    ungated = labels(replace(shipped, idle=None))
    assert len(ungated) >= 4
    assert labels(replace(shipped, idle=nothing)) == ungated
    assert labels(replace(shipped, idle=replace(shipped.idle, margin=1e6))) == []
    assert set(labels(shipped)) <= set(ungated)
