"""The synthetic wrist accelerometer: physics at rest, determinism, variation, any rate."""

from __future__ import annotations

import numpy as np
import pytest

from tandem.har import Person, generate, generate_idle, generate_stream
from tandem.har.synthetic import (
    GRAVITY,
    REST_S,
)


def test_at_rest_the_sensor_reads_gravity_plus_its_bias() -> None:
    person = Person(mount=(0.0, 0.0, 0.0), bias=(0.1, -0.2, 0.05), noise=0.0)
    recording = generate("pick_up", 100.0, 1, person=person)
    still = recording.stamps < REST_S - 0.01
    expected = np.tile((0.1, -0.2, GRAVITY + 0.05), (int(still.sum()), 1))
    np.testing.assert_allclose(recording.acceleration[still], expected, atol=1e-9)


def test_a_rotated_mount_rotates_gravity_and_keeps_its_norm() -> None:
    person = Person(mount=(0.3, 0.0, 0.0), noise=0.0)
    recording = generate("screwing", 50.0, 2, person=person)
    first = recording.acceleration[0]
    np.testing.assert_allclose(first, [0.0, GRAVITY * np.sin(0.3), GRAVITY * np.cos(0.3)])
    assert np.linalg.norm(first) == pytest.approx(GRAVITY)


def test_the_seed_decides_everything() -> None:
    a, b = generate("put_down", 64.0, 7), generate("put_down", 64.0, 7)
    np.testing.assert_array_equal(a.acceleration, b.acceleration)
    c = generate("put_down", 64.0, 8)
    assert len(c.stamps) != len(a.stamps) or not np.allclose(c.acceleration, a.acceleration)


def test_any_rate_and_the_span_in_the_metadata() -> None:
    for rate in (20.0, 32.0, 200.0):
        recording = generate("pick_up", rate, 3, context_s=(1.0, 2.0))
        assert recording.rate_hz == pytest.approx(rate)
        start, end = float(recording.metadata["t_start"]), float(recording.metadata["t_end"])
        assert 1.0 + REST_S <= start < end <= recording.stamps[-1] - 1.0 - REST_S
        assert recording.metadata["label"] == "pick_up"


def test_people_differ_in_speed() -> None:
    slow = generate("screwing", 50.0, 4, person=Person(speed=0.8, noise=0.0))
    fast = generate("screwing", 50.0, 4, person=Person(speed=1.25, noise=0.0))
    ratio = (slow.stamps[-1] - 2 * REST_S) / (fast.stamps[-1] - 2 * REST_S)
    assert ratio == pytest.approx(1.25 / 0.8, rel=0.02)


def test_gestures_move_and_idle_stays_near_rest() -> None:
    for label in ("pick_up", "put_down", "screwing"):
        swing = np.ptp(generate(label, 50.0, 5).acceleration, axis=0).max()
        assert swing > 5.0, label
    idle = generate_idle(30.0, 50.0, 5, person=Person(noise=0.05))
    assert np.abs(idle.acceleration - (0.0, 0.0, GRAVITY)).max() < 3.0
    assert len(idle.stamps) == 1500


def test_a_stream_holds_its_gestures_in_order() -> None:
    recording, spans = generate_stream(["pick_up", "screwing"], 50.0, 6, idle_s=(2.0, 3.0))
    assert [span.label for span in spans] == ["pick_up", "screwing"]
    assert 2.0 <= spans[1].t_start - spans[0].t_end <= 3.5
    assert spans[-1].t_end < recording.stamps[-1]


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown gesture 'wave'; known: pick_up"):
        generate("wave", 50.0, 0)
    with pytest.raises(ValueError, match="rate_hz"):
        generate("pick_up", 0.5, 0)
    with pytest.raises(ValueError, match="speed"):
        Person(speed=10.0)
    with pytest.raises(ValueError, match="mount"):
        Person(mount=(0.0, float("nan"), 0.0))
    with pytest.raises(ValueError, match="idle_s"):
        generate_stream(["pick_up"], 50.0, 0, idle_s=(3.0, 1.0))
