"""Gesture models: validation, distances, the window bank."""

from __future__ import annotations

import numpy as np
import pytest

from tandem.har import GestureModel, HarError, ModelSet
from tandem.har.bank import WindowBank


def model(label: str = "wave", steps: int = 10, **changes) -> GestureModel:
    rng = np.random.default_rng(len(label))
    fields = {
        "label": label,
        "duration_s": 1.0,
        "mean": rng.normal(size=(steps, 6)),
        "covariance": np.tile(np.diag([0.5, 0.5, 0.5, 2.0, 2.0, 2.0]), (steps, 1, 1)),
        "threshold": 5.0,
        "scales": (0.8, 1.0, 1.25),
    }
    fields.update(changes)
    return GestureModel(**fields)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"label": ""}, "non-empty"),
        ({"mean": np.zeros((10, 5))}, "mean must have shape"),
        ({"covariance": np.zeros((9, 6, 6))}, "covariance must have shape"),
        ({"mean": np.full((10, 6), np.nan)}, "finite"),
        ({"covariance": np.tile(-np.eye(6), (10, 1, 1))}, "positive definite"),
        ({"covariance": np.tile(np.eye(6) + np.eye(6, k=1), (10, 1, 1))}, "symmetric"),
        (
            {
                "covariance": np.tile(
                    np.eye(6) + np.eye(6, k=3) / 4 + np.eye(6, k=-3) / 4, (10, 1, 1)
                )
            },
            "block-diagonal",
        ),
        ({"threshold": float("nan")}, "threshold"),
        ({"duration_s": 0.0}, "duration_s"),
        ({"scales": (0.1,)}, "scales"),
    ],
)
def test_bad_models_are_refused_naming_the_field(changes, message) -> None:
    with pytest.raises(HarError, match=message):
        model(**changes)


def test_distance_is_mean_mahalanobis_plus_log_det() -> None:
    gesture = model()
    offset = np.zeros((10, 6))
    offset[:, 0] = 1.0  # one unit on an axis of variance 0.5: squared distance 2 per step
    log_det = np.log(0.5**3 * 2.0**3)
    distance = gesture.distance((gesture.mean + offset)[None])[0]
    assert distance == pytest.approx(2.0 + log_det)


def test_windows_ending_in_one_batch_equal_one_at_a_time() -> None:
    gesture = model()
    history = np.random.default_rng(2).normal(size=(60, 6))
    batch = gesture.scaled_distances(history, 20.0, ends=60)
    single = np.vstack([gesture.scaled_distances(history[: k + 1], 20.0) for k in range(60)])
    np.testing.assert_allclose(batch, single)
    lengths = gesture.window_lengths(20.0)
    assert lengths == (17, 21, 26)
    for column, length in enumerate(lengths):  # too little history: infinitely far
        assert np.all(np.isinf(batch[: length - 1, column]))
        assert np.all(np.isfinite(batch[length - 1 :, column]))


def test_a_window_that_is_the_curve_is_at_the_minimum() -> None:
    gesture = model(duration_s=0.9)
    samples = gesture.window_lengths(20.0)[1]  # scale 1: 19 samples, every step on one
    assert samples == 19
    positions = np.linspace(0, 1, samples)
    curve = np.column_stack(
        [np.interp(positions, np.linspace(0, 1, 10), gesture.mean[:, i]) for i in range(6)]
    )
    history = np.vstack((np.zeros((15, 6)), curve))
    distances = gesture.scaled_distances(history, 20.0, ends=len(history))
    assert np.unravel_index(np.argmin(distances), distances.shape) == (len(history) - 1, 1)
    assert distances.min() == pytest.approx(gesture.log_det, abs=1e-9)


def test_bank_pads_models_of_other_lengths_and_scales() -> None:
    short = model("short", steps=6, scales=(1.0,))
    long = model("long", steps=14)
    history = np.random.default_rng(4).normal(size=(50, 6))
    bank = WindowBank((short, long), 20.0).distances(history, 30)
    assert bank.shape == (30, 2, 3)
    np.testing.assert_allclose(
        bank[:, 0, :], np.repeat(short.scaled_distances(history, 20.0, 30), 3, axis=1)
    )
    np.testing.assert_allclose(bank[:, 1, :], long.scaled_distances(history, 20.0, 30))


def test_model_set_refuses_duplicates_and_bad_rates() -> None:
    with pytest.raises(HarError, match="duplicate model labels: wave"):
        ModelSet((model(), model()), 32.0)
    with pytest.raises(HarError, match="at least one model"):
        ModelSet((), 32.0)
    with pytest.raises(HarError, match="rate_hz"):
        ModelSet((model(),), 0.0)
    models = ModelSet((model("a"), model("b")), 32.0)
    assert models.labels == ("a", "b") and models["b"].label == "b"
    with pytest.raises(KeyError, match="models: a, b"):
        models["c"]
