"""Training of the decision layer: wearer groups, out-of-fold windows, a working layer."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tandem.har import (
    ASSEMBLY_GESTURES,
    Person,
    Recogniser,
    TrainingConfig,
    TrainingError,
    generate,
    generate_idle,
    generate_stream,
    stream_recording,
)
from tandem.har.bench import match_events
from tandem.har.cues import CUES
from tandem.har.stacking import (
    DecisionConfig,
    fit_layer,
    layer_inputs,
    train_with_decision,
    wearer_groups,
)
from tandem.recordings import Recording

CONFIG = TrainingConfig(duration_fraction=1.0, min_duration_s=0.5)


def test_wearer_groups_balance_recordings() -> None:
    counts = {"a": 40, "b": 10, "c": 9, "d": 8, "e": 30, "f": 3}
    groups = wearer_groups(counts, 3)
    assert sorted(w for group in groups for w in group) == sorted(counts)
    sizes = sorted(sum(counts[w] for w in group) for group in groups)
    assert sizes == [30, 30, 40]
    assert groups == wearer_groups(dict(reversed(counts.items())), 3)  # order does not matter
    with pytest.raises(TrainingError, match="2 wearer"):
        wearer_groups({"a": 1, "b": 2}, 3)


def recordings(seeds: range) -> tuple[dict, dict]:
    """Generated gestures with idle context; person ``seed % 4`` performs seed ``seed``."""
    by_label = {
        label: [
            generate(label, 50.0, seed, person=Person.sample(seed % 4), context_s=(1.0, 2.0))
            for seed in seeds
        ]
        for label in ASSEMBLY_GESTURES
    }
    wearers = {label: [f"p{seed % 4}" for seed in seeds] for label in ASSEMBLY_GESTURES}
    return by_label, wearers


@pytest.fixture(scope="module")
def decided():
    by_label, wearers = recordings(range(12))
    return train_with_decision(by_label, wearers, CONFIG, DecisionConfig(folds=2, turned=True))


def test_the_layer_recognises_the_gestures_of_new_people(decided) -> None:
    assert decided.decision is not None and decided.decision.labels == ASSEMBLY_GESTURES
    # the layer decides once every model's window is in the stream: the gestures after that
    filled_s = decided.history_length / decided.rate_hz
    for seed in (100, 101):
        labels = list(ASSEMBLY_GESTURES) * 2
        recording, spans = generate_stream(labels, 50.0, seed, person=Person.sample(seed))
        events, _ = stream_recording(Recogniser(decided), recording)
        matched, false = match_events(spans, [(e.label, e.t_start, e.t_end) for e in events])
        assert false == 0, (spans, events)
        late = [index for index, span in enumerate(spans) if span.t_start >= filled_s]
        assert len(late) >= 4 and all(matched[index] is not None for index in late)


def test_the_turned_layer_recognises_a_sensor_mounted_otherwise(decided) -> None:
    assert decided.turned_decision is not None
    filled_s = decided.history_length / decided.rate_hz
    angle, axis = 2.5, np.array([1.0, 0.0, 0.0])  # about the forearm: gravity moves 143 deg
    mounting = Rotation.from_rotvec(angle * axis).as_matrix()
    false_events, late_gestures, right = [], 0, 0
    for seed in (100, 101):
        labels = list(ASSEMBLY_GESTURES) * 2
        recording, spans = generate_stream(labels, 50.0, seed, person=Person.sample(seed))
        turned = Recording(recording.stamps, recording.acceleration @ mounting.T)
        plain = replace(decided, turned_decision=None)
        assert stream_recording(Recogniser(plain), turned)[0] == []  # no model accepts
        events, _ = stream_recording(Recogniser(decided), turned)
        matched, false = match_events(spans, [(e.label, e.t_start, e.t_end) for e in events])
        late = [index for index, span in enumerate(spans) if span.t_start >= filled_s]
        late_gestures += len(late)
        right += sum(matched[index] is not None for index in late)
        # idle motion turned fits some gesture too: false events (a known limit, docs/har.md)
        false_events.append(false)
    assert right >= late_gestures - 2, (right, late_gestures, false_events)  # 8 of 10 measured


def test_layer_inputs_are_what_the_recogniser_sees(decided) -> None:
    recording = generate("pick_up", 32.0, 7, context_s=(1.0, 2.0))  # at the models' rate
    inputs = layer_inputs(decided, recording, decided.decision.cues)
    every_other = layer_inputs(decided, recording, decided.decision.cues, stride=2)
    np.testing.assert_array_equal(every_other, inputs[::2])
    recogniser = Recogniser(decided)
    winners = []
    for end in range(1, len(recording.stamps) + 1):  # one sample at a time
        recogniser.push(recording.stamps[end - 1 : end], recording.acceleration[end - 1 : end])
        found = recogniser.last_probabilities
        if found:  # asked at the last sample, row end - 1: inputs row end - history_length
            row = inputs[[end - decided.history_length]]
            expected = np.exp(decided.decision.log_probabilities(row))[0]
            np.testing.assert_allclose([found[label] for label in ASSEMBLY_GESTURES], expected)
            winners.append(max(found, key=found.get))
    assert len(winners) >= 3 and Counter(winners).most_common(1)[0][0] == "pick_up", winners
    # idle motion, no model accepted: the layer is not asked
    idle = generate_idle(4.0, 32.0, 8)
    recogniser.push(idle.stamps + recording.stamps[-1] + 1.0 / 32.0, idle.acceleration)
    assert min(recogniser.last_scores.values()) >= 0.0 and recogniser.last_probabilities == {}


def test_bad_training_requests_are_refused() -> None:
    by_label, wearers = recordings(range(4))
    wearers["pick_up"] = wearers["pick_up"][:-1]
    with pytest.raises(TrainingError, match="pick_up: need one wearer per recording"):
        train_with_decision(by_label, wearers, CONFIG)
    with pytest.raises(TrainingError, match="orientation calibration"):
        train_with_decision(by_label, wearers, TrainingConfig(calibration_s=1.0))
    with pytest.raises(TrainingError, match="folds >= 2"):
        DecisionConfig(folds=1)
    assert Counter(w for group in wearers.values() for w in group)["p0"] == 3


@pytest.mark.parametrize("labels", [("a", "b"), ("a", "b", "c")])
def test_the_fitted_layer_is_scikit_learns_regression(labels) -> None:
    rng = np.random.default_rng(1)
    width = len(CUES) + 2  # two distance inputs and the cues
    classes = range(len(labels))
    examples = [rng.normal(size=(30, width)) + index for index in classes for _ in (0, 1)]
    targets = [np.full(30, index) for index in range(len(labels)) for _ in (0, 1)]
    weights = [np.full(30, 1.0 / 30) for _ in targets]
    fitted = fit_layer(labels, examples, targets, weights, DecisionConfig())
    inputs = np.vstack(examples)
    probabilities = np.exp(fitted.log_probabilities(inputs))
    np.testing.assert_allclose(probabilities.sum(axis=1), 1.0)
    assert np.mean(probabilities.argmax(axis=1) == np.concatenate(targets)) > 0.9
    with pytest.raises(TrainingError, match="no out-of-fold window of b"):
        fit_layer(labels, examples[:2], targets[:2], weights[:2], DecisionConfig())
