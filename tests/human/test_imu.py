"""The wrist IMU is what the motion published on world/human_hand makes an accelerometer on
the wrist measure."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from tandem.human import GRAVITY, RATE_HZ, Actor, CellView, Primitive, WristImu, draw_person
from tandem.human.generation import record_session
from tandem.human.wearable import BATCH_SAMPLES, LAG_S, Wearable
from tandem.messages import HumanHand, ObjectPose


def test_at_rest_the_sensor_measures_gravity_turned_by_its_mount() -> None:
    person = draw_person(1007)
    actor = Actor(person, CellView(), seed=0, start=0.0)
    imu = WristImu(person.sensor, 0)
    times = np.array([0.0, 0.5])  # before anything moves
    wrist = actor.sample(times).arm.rotation[0]
    mount = Rotation.from_euler("xyz", person.sensor.mount_deg, degrees=True).as_matrix()
    expected = (wrist @ mount).T @ np.array([0.0, 0.0, GRAVITY])
    assert np.allclose(imu.ideal(actor, times), expected, atol=1e-6)
    measured = imu.measure(actor, np.full(2000, 0.25))
    assert np.allclose(measured.mean(axis=0), expected + person.sensor.bias, atol=0.02)
    assert abs(measured.std(axis=0).mean() - person.sensor.noise) < 0.01


def test_integrating_the_imu_gives_back_the_motion() -> None:
    person = draw_person(21)
    view = CellView({"screw": ObjectPose("screw", (1.0, 0.2, -0.2), (1.0, 0.0, 0.0, 0.0))})
    actor = Actor(person, view, seed=0, start=0.0)
    actor.perform("PickUp", (Primitive("take", "screw"),))
    for now in np.arange(0.0, 8.0, 0.02):
        actor.step(now)
    imu = WristImu(person.sensor, 0)
    step = 0.002
    times = np.arange(0.0, 6.0, step)
    force = imu.ideal(actor, times)
    samples = actor.sample(times)
    mount = Rotation.from_euler("xyz", person.sensor.mount_deg, degrees=True).as_matrix()
    sensor = samples.arm.rotation @ mount
    world = np.einsum("nij,nj->ni", sensor, force) - [0.0, 0.0, GRAVITY]  # R f + g = a
    offset = np.asarray(person.sensor.offset)
    position = samples.arm.wrist + np.einsum("nij,j->ni", samples.arm.rotation, offset)
    velocity = np.cumsum(world, axis=0) * step
    travelled = np.cumsum(velocity, axis=0) * step
    moved = position - position[0]
    assert np.linalg.norm(moved, axis=1).max() > 0.15  # the hand went to the screw and up
    assert np.abs(travelled - moved).max() < 0.01


def test_the_wearable_releases_imu_and_hand_samples_of_the_same_instants() -> None:
    person = draw_person(1007)
    actor = Actor(person, CellView(), seed=0, start=100.0)
    wearable = Wearable(actor, WristImu(person.sensor, 0), started=100.0)
    assert wearable.due(100.05) == []
    batches = wearable.due(101.0)
    stamps = np.concatenate([batch.stamps for batch in batches])
    assert len(stamps) == len(batches) * BATCH_SAMPLES and stamps[-1] <= 1.0
    assert np.allclose(np.diff(stamps), 1.0 / RATE_HZ)
    hands = wearable.hands_due(101.0)  # the hand's poses come one by one, not in batches
    assert [hand.stamp for hand in hands][: len(stamps)] == stamps.tolist()
    assert len(hands) >= len(stamps) and hands[-1].stamp <= 1.0 - LAG_S + 1e-9
    for hand in hands:
        again = HumanHand.decode(hand.encode())  # validates every field
        assert again == hand and again.person == "person-1007" and again.grip == "open"
    assert wearable.due(101.0) == [] and wearable.hands_due(101.0) == []  # each sample once


def test_screwing_strokes_follow_on_without_a_jump() -> None:
    """Between two strokes the wrist stays on its turn about the tool's line: no sample of a
    screwing session (right and left hands, people who wait and who do not) measures more
    than 3 g (a one-sample jump of the wrist measured thousands of m/s^2)."""
    for person, idle_s in ((0, (1.5, 4.0)), (101, (0.05, 0.1)), (1007, (0.05, 4.0))):
        session = record_session(person, "screwing", 5, idle_s=idle_s)
        assert any(span.kind == "drive" for span in session.spans)
        peak = np.linalg.norm(session.recording.acceleration, axis=1).max()
        assert peak < 3.0 * GRAVITY, (person, peak)
