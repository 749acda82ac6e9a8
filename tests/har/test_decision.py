"""The decision layer: a logistic regression as scikit-learn computes it, validated, and the
recogniser's choice when a model set has one."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from sklearn.linear_model import LogisticRegression

from tandem.har import GestureModel, HarError, ModelSet, Recogniser, WindowBank, stream_recording
from tandem.har.cues import CUES, CueSpec
from tandem.har.decision import DecisionLayer
from tandem.har.modelfile import DECISION_ARRAYS
from tandem.recordings import Recording

RATE_HZ = 20.0
WIDTH = len(CUES) + 4
"""Inputs of the layers below: four distances and the cues."""


def layer(labels=("near", "far"), inputs: int = WIDTH, intercepts=(0.0, 0.0)) -> DecisionLayer:
    """A layer that ignores its inputs: the probabilities are the softmax of ``intercepts``."""
    return DecisionLayer(
        tuple(labels),
        np.zeros(inputs),
        np.ones(inputs),
        np.zeros((len(labels), inputs)),
        np.array(intercepts, dtype=float),
    )


def gesture(label: str, offset: float, threshold: float) -> GestureModel:
    mean = np.tile((offset, 0.0, 9.8, 0.0, 0.0, 0.0), (10, 1))
    return GestureModel(label, 1.0, mean, np.tile(np.eye(6), (10, 1, 1)), threshold)


def test_probabilities_are_those_of_scikit_learn() -> None:
    rng = np.random.default_rng(0)
    inputs = rng.normal(size=(300, WIDTH)) * 3.0 + 1.0
    target = (inputs[:, 0] + inputs[:, 1] > 2.0).astype(int) + (inputs[:, 2] > 1.0)
    centre, scale = inputs.mean(axis=0), inputs.std(axis=0)
    regression = LogisticRegression().fit((inputs - centre) / scale, target)
    fitted = DecisionLayer(("a", "b", "c"), centre, scale, regression.coef_, regression.intercept_)
    expected = regression.predict_log_proba((inputs - centre) / scale)
    np.testing.assert_allclose(fitted.log_probabilities(inputs), expected, atol=1e-9)


def test_inputs_are_compressed_distances_then_cues() -> None:
    parts = np.array([[[[0.0, 1.0]], [[-2.0, 1000.0]]]])  # one window, 2 models, 1 scale
    cue_row = np.arange(len(CUES), dtype=float)[None]
    inputs = DecisionLayer.inputs(parts, cue_row)
    np.testing.assert_allclose(inputs[0, :4], np.arcsinh([0.0, 1.0, -2.0, 1000.0]))
    np.testing.assert_allclose(inputs[0, 4:], cue_row[0])


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"labels": ("near",)}, "at least two unique"),
        ({"labels": ("near", "near")}, "at least two unique"),
        ({"centre": np.zeros(WIDTH - 1)}, rf"scale must have shape \({WIDTH - 1},\)"),
        ({"centre": np.zeros(5), "scale": np.ones(5)}, f"F > {len(CUES)} inputs"),
        ({"coefficients": np.zeros((3, WIDTH))}, rf"coefficients must have shape \(2, {WIDTH}\)"),
        ({"intercepts": np.array([0.0, np.nan])}, "intercepts must be finite"),
        ({"scale": np.zeros(WIDTH)}, "scale must be positive"),
    ],
)
def test_bad_layers_are_refused_naming_the_field(changes, message) -> None:
    fields = {
        "labels": ("near", "far"),
        "centre": np.zeros(WIDTH),
        "scale": np.ones(WIDTH),
        "coefficients": np.zeros((2, WIDTH)),
        "intercepts": np.zeros(2),
    }
    fields.update(changes)
    with pytest.raises(HarError, match=message):
        DecisionLayer(**fields)


def test_a_model_set_refuses_a_layer_that_does_not_fit_its_models() -> None:
    models = (gesture("near", 0.3, 1.0), gesture("far", 1.0, 100.0))
    with pytest.raises(HarError, match="labels"):
        ModelSet(models, RATE_HZ, decision=layer(labels=("far", "near")))
    with pytest.raises(HarError, match=r"8 distance inputs; the models give 4"):
        ModelSet(models, RATE_HZ, decision=layer(inputs=len(CUES) + 8))


def test_bank_parts_are_the_gravity_and_body_distances() -> None:
    models = (gesture("near", 0.3, 1.0), gesture("far", 1.0, 100.0))
    history = np.random.default_rng(3).normal(size=(40, 6)) + np.array([0, 0, 9.8, 0, 0, 0])
    bank = WindowBank(models, RATE_HZ)
    parts = bank.part_distances(history, 10)
    np.testing.assert_allclose(parts.sum(axis=3), bank.distances(history, 10))
    window = models[0].window(history, RATE_HZ, 0)
    gravity = np.mean(np.sum((window[:, :3] - models[0].mean[:, :3]) ** 2, axis=1))
    assert parts[-1, 0, 0, 0] == pytest.approx(gravity)  # unit covariance: log det 0
    rows = np.array([30, 39])
    np.testing.assert_allclose(bank.part_distances_at(history, rows), parts[[0, 9]])


def still(seconds: float) -> Recording:
    stamps = np.arange(round(seconds * RATE_HZ)) / RATE_HZ
    return Recording(stamps, np.tile((0.0, 0.0, 9.8), (len(stamps), 1)))


def test_the_layer_picks_the_label_not_the_closest_model() -> None:
    # a still wrist: "near" is the closer model, both are accepted; the layer prefers "far"
    models = (gesture("near", 0.3, 1.0), gesture("far", 1.0, 100.0))
    plain = ModelSet(models, RATE_HZ)
    layered = ModelSet(models, RATE_HZ, decision=layer(intercepts=(0.0, 1.0)))
    assert {event.label for event in stream_recording(Recogniser(plain), still(10.0))[0]} == {
        "near"
    }
    events, _ = stream_recording(Recogniser(layered), still(10.0))
    assert events and {event.label for event in events} == {"far"}
    assert events[0].confidence == pytest.approx(np.exp(1.0) / (1.0 + np.exp(1.0)))
    assert events[0].distance == pytest.approx(1.0)
    # no event when no model is accepted
    strict = ModelSet(
        (gesture("near", 0.3, 0.05), gesture("far", 1.0, 0.5)), RATE_HZ, decision=layer()
    )
    assert stream_recording(Recogniser(strict), still(10.0))[0] == []


def test_batching_does_not_change_the_layers_events() -> None:
    rng = np.random.default_rng(5)
    models = (gesture("near", 0.3, 50.0), gesture("far", 1.0, 100.0))
    weights = rng.normal(size=(2, WIDTH))
    decided = ModelSet(
        models,
        RATE_HZ,
        decision=DecisionLayer(
            ("near", "far"), np.zeros(WIDTH), np.ones(WIDTH), weights, np.zeros(2)
        ),
    )
    stamps = np.arange(400) / RATE_HZ
    acceleration = rng.normal(scale=0.5, size=(400, 3)) + np.array([0.0, 0.0, 9.8])
    events = []
    for batch in (1, 7, 64):
        recogniser = Recogniser(decided)
        found = []
        for start in range(0, len(stamps), batch):
            step = recogniser.push(
                stamps[start : start + batch], acceleration[start : start + batch]
            )
            found += step.detections
        events.append(found + list(recogniser.finish()))
    assert events[0]
    for other in events[1:]:  # the same events, up to float round-off of the window sums
        assert [(e.label, e.t_start, e.t_end) for e in other] == [
            (e.label, e.t_start, e.t_end) for e in events[0]
        ]
        np.testing.assert_allclose(
            [e.confidence for e in other], [e.confidence for e in events[0]], rtol=1e-9
        )


def test_turned_distances_do_not_depend_on_the_mounting() -> None:
    # a model whose gravity turns by a right angle over its 20 steps, with some body motion
    angles = np.linspace(0.0, np.pi / 2, 20)
    mean = np.zeros((20, 6))
    mean[:, 0], mean[:, 2] = 9.8 * np.sin(angles), 9.8 * np.cos(angles)
    mean[:, 4] = np.sin(3 * angles)
    model = GestureModel("turn", 0.95, mean, np.tile(np.eye(6), (20, 1, 1)), 10.0)  # 20 rows
    bank = WindowBank((model,), RATE_HZ)
    history = mean.copy()  # the stream is the expected curve, at the model's rate
    end = np.array([len(history) - 1])
    assert bank.part_distances_at(history, end)[0, 0, 0] == pytest.approx([0.0, 0.0], abs=1e-9)
    axis = np.array([1.0, -2.0, 0.5])
    mounting = Rotation.from_rotvec(2.2 * axis / np.linalg.norm(axis)).as_matrix()
    turned = history.copy()
    turned[:, :3], turned[:, 3:] = history[:, :3] @ mounting.T, history[:, 3:] @ mounting.T
    assert bank.part_distances_at(turned, end)[0, 0, 0].sum() > 100.0
    distances, tilt = bank.turned_part_distances_at(turned, end)
    np.testing.assert_allclose(distances[0, 0, 0], [0.0, 0.0], atol=1e-9)
    # the turn moves the mean gravity back by the angle the mounting moved it
    before, after = mean[:, :3].sum(axis=0), mounting @ mean[:, :3].sum(axis=0)
    moved = np.arccos(before @ after / np.linalg.norm(before) / np.linalg.norm(after))
    assert tilt[0, 0, 0] == pytest.approx(moved)
    unmoved = bank.turned_part_distances_at(history, end)
    np.testing.assert_allclose(unmoved[1], 0.0, atol=1e-6)


def test_a_turned_layer_needs_a_layer_with_the_same_labels_and_cues() -> None:
    models = (gesture("near", 0.3, 1.0), gesture("far", 1.0, 100.0))
    with pytest.raises(HarError, match="turned_decision: needs a decision layer"):
        ModelSet(models, RATE_HZ, turned_decision=layer())
    with pytest.raises(HarError, match="turned_decision: labels"):
        ModelSet(models, RATE_HZ, decision=layer(), turned_decision=layer(labels=("far", "near")))
    other = DecisionLayer(
        ("near", "far"), *(getattr(layer(), name) for name in DECISION_ARRAYS), CueSpec(6.0)
    )
    with pytest.raises(HarError, match="its cues must be the decision layer's"):
        ModelSet(models, RATE_HZ, decision=layer(), turned_decision=other)
