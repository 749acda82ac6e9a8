"""The sensor's mounting, estimated once per stream: the estimator on gravity directions whose
turn is known, and the recogniser on a person model's stream from a sensor turned on the
wrist."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tandem.har import ModelSet, Recogniser
from tandem.har.events import Interval, match_events
from tandem.har.mounting import DEFAULT_MOUNTING, MountConfig, MountEstimator, kabsch
from tandem.har.streams import stream_detections
from tandem.human.streams import record_stream

RATE_HZ = 32.0


def angle_deg(rotation: np.ndarray) -> float:
    """The angle of a rotation matrix [deg]."""
    return math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(rotation) - 1.0) / 2.0))))


def turn(axis: tuple[float, float, float], degrees: float) -> np.ndarray:
    vector = np.asarray(axis, dtype=float)
    return Rotation.from_rotvec(math.radians(degrees) * vector / np.linalg.norm(vector)).as_matrix()


def gravity_rows(models: ModelSet, seconds: float, seed: int) -> np.ndarray:
    """A wrist visiting the models' postures in turn, a few seconds each, as a sensor worn as
    in training reads its gravity (rows at RATE_HZ, with a little noise) [m/s^2]."""
    rng = np.random.default_rng(seed)
    curves = np.concatenate([model.mean[:, :3] for model in models.models])
    rows = []
    while len(rows) * 1.0 < seconds * RATE_HZ:
        posture = curves[rng.integers(len(curves))]
        rows.extend([posture] * int(rng.integers(16, 96)))
    return np.array(rows) + rng.normal(0.0, 0.1, (len(rows), 3))


def feed(estimator: MountEstimator, rows: np.ndarray) -> None:
    """Pushes rows as far as the estimator's next estimate at a time."""
    while len(rows):
        count = min(len(rows), estimator.due)
        estimator.push(rows[:count])
        rows = rows[count:]


def test_kabsch_recovers_a_rotation_and_never_reflects() -> None:
    rng = np.random.default_rng(3)
    truth = turn((1.0, 2.0, -0.5), 70.0)
    points = rng.normal(size=(20, 3))
    products = (points @ truth.T).T @ points  # sum r u^T with r = truth u
    assert np.allclose(kabsch(products), truth, atol=1e-9)
    mirrored = -np.eye(3)  # the best orthogonal matrix is a reflection: a rotation instead
    assert np.isclose(np.linalg.det(kabsch(mirrored)), 1.0)


def test_a_turned_sensor_is_found_from_the_postures_it_visits(shipped: ModelSet) -> None:
    mount = turn((0.3, -1.0, 0.6), 30.0)  # sensor frame from the frame the models know
    read = gravity_rows(shipped, 120.0, seed=1) @ mount  # the sensor reads mount^T g
    estimator = MountEstimator(
        [model.mean[:, :3] for model in shipped.models], RATE_HZ, DEFAULT_MOUNTING
    )
    needed = int(DEFAULT_MOUNTING.min_points * DEFAULT_MOUNTING.every_s * RATE_HZ)
    feed(estimator, read[: needed - 8])
    assert np.array_equal(estimator.estimate, np.eye(3))  # too little evidence: identity
    with pytest.raises(ValueError, match="due at most"):
        estimator.push(read[: estimator.due + 1])
    feed(estimator, read[needed - 8 :])
    assert estimator.updates > 0
    assert angle_deg(estimator.estimate @ mount.T) < 5.0  # from 30 degrees off
    applied = angle_deg(estimator.rotation)  # the estimate's turn less min_deg, same axis
    assert applied == pytest.approx(angle_deg(estimator.estimate) - DEFAULT_MOUNTING.min_deg)
    assert angle_deg(estimator.rotation @ estimator.estimate.T) == pytest.approx(
        DEFAULT_MOUNTING.min_deg
    )
    estimator.reset()
    assert np.array_equal(estimator.estimate, np.eye(3)) and estimator.points == 0
    assert np.array_equal(estimator.rotation, np.eye(3))


def test_a_still_wrist_turns_only_as_far_as_its_gravity_says(shipped: ModelSet) -> None:
    """A still wrist fixes two of the three angles: the estimate takes its gravity onto the
    nearest model direction and stays at the identity about it."""
    rest = shipped.models[0].mean[0, :3]
    mount = turn(np.cross(rest, (1.0, 0.0, 0.0)), 15.0)  # a tilt, nothing about gravity
    read = np.repeat((rest @ mount)[None], int(60 * RATE_HZ), axis=0)
    estimator = MountEstimator([rest[None]], RATE_HZ, DEFAULT_MOUNTING)
    feed(estimator, read)
    turned = estimator.estimate @ read[0]
    assert math.degrees(math.acos(turned @ rest / np.linalg.norm(rest) ** 2)) < 2.0
    assert angle_deg(estimator.estimate @ mount.T) < 2.0  # the smallest turn: the tilt


def test_a_rotation_further_than_max_deg_is_not_trusted(shipped: ModelSet) -> None:
    mount = turn((0.0, 0.0, 1.0), 90.0)
    read = gravity_rows(shipped, 60.0, seed=2) @ mount
    config = DEFAULT_MOUNTING._replace(max_deg=5.0)
    estimator = MountEstimator([model.mean[:, :3] for model in shipped.models], RATE_HZ, config)
    feed(estimator, read)
    assert estimator.updates > 0
    assert np.array_equal(estimator.estimate, np.eye(3))
    assert np.array_equal(estimator.rotation, np.eye(3))


@pytest.mark.parametrize(
    ("field", "value"),
    [("every_s", 0.0), ("concentration", math.nan), ("max_deg", 200.0), ("memory_s", 5.0)],
)
def test_bad_settings_are_refused_by_name(shipped: ModelSet, field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"mounting {field}"):
        MountEstimator([np.ones((2, 3))], RATE_HZ, DEFAULT_MOUNTING._replace(**{field: value}))
    with pytest.raises(ValueError, match="mounting reference"):
        MountEstimator([np.zeros((2, 3))], RATE_HZ, MountConfig())


def found(stream, detections) -> int:
    """How many of the stream's true gestures have a detection of their label."""
    truth = [Interval(g.label or "", g.t_start, g.t_end) for g in stream.truth.gestures]
    match = match_events(truth, [Interval(d.label, d.t_start, d.t_end) for d in detections])
    return sum(index is not None for index in match.first)


@pytest.mark.slow
def test_a_sensor_turned_on_the_wrist_is_recognised_with_the_estimate(shipped: ModelSet) -> None:
    """A held-out person of the training spread, the sensor turned a further 35 degrees:
    without the estimate few gestures are found, with it most, the estimate is the
    sensor's true turn less the ``min_deg`` it holds back within 15 degrees, and neither
    depends on how the stream is cut."""
    stream = record_stream(1003, "train", 2.0, seed=4)
    assert stream.person.body.handedness == "right"
    extra = turn((1.0, 0.0, 0.0), 35.0)  # about the forearm
    person = Rotation.from_euler("xyz", stream.person.sensor.mount_deg, degrees=True)
    truth = person.as_matrix() @ extra  # the sensor's frame from the wrist's
    recording = dataclasses.replace(
        stream.recording, acceleration=stream.recording.acceleration @ extra
    )
    without = found(stream, stream_detections(Recogniser(shipped, mounting=None), recording))
    recogniser = Recogniser(shipped)
    detections = stream_detections(recogniser, recording)
    assert angle_deg(recogniser.mount_rotation @ truth.T) < DEFAULT_MOUNTING.min_deg + 7.0
    true_events = len(stream.truth.gestures)
    assert without <= true_events // 4
    assert found(stream, detections) >= true_events // 2
    cut = Recogniser(shipped)
    events = []
    for first in range(0, len(recording.stamps), 37):
        batch = slice(first, first + 37)
        events.extend(cut.push(recording.stamps[batch], recording.acceleration[batch]).detections)
    events.extend(cut.finish())
    assert np.allclose(cut.mount_rotation, recogniser.mount_rotation, atol=1e-12)
    assert [(e.label, e.t_start, e.t_end) for e in events] == [
        (d.label, d.t_start, d.t_end) for d in detections
    ]
    estimate = cut.mount_rotation.copy()
    later = recording.stamps[-1] + 2.0 + recording.stamps[:8]  # after a gap: a restart
    assert cut.push(later, recording.acceleration[:8]).gap_s is not None
    assert np.array_equal(cut.mount_rotation, estimate)  # the same sensor on the same wrist
    cut.reset()
    assert np.array_equal(cut.mount_rotation, np.eye(3))
