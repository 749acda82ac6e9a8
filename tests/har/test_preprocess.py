"""Median filter and gravity/body split: causal, batch-independent, exact at rest."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tandem.har import (
    Calibration,
    FilterSpec,
    GravitySplitter,
    OrientationCalibrator,
    StreamResampler,
    resample,
    rest_rotation,
)


def test_batches_give_the_same_features_as_one_push() -> None:
    rng = np.random.default_rng(0)
    acceleration = rng.normal(size=(400, 3)) + np.array([0.0, 0.0, 9.8])
    whole = GravitySplitter(32.0).push(acceleration)
    splitter = GravitySplitter(32.0)
    sizes = rng.integers(1, 20, 60)
    parts, start = [], 0
    for size in sizes:
        parts.append(splitter.push(acceleration[start : start + size]))
        start += size
    parts.append(splitter.push(acceleration[start:]))
    np.testing.assert_allclose(np.vstack(parts), whole, atol=1e-12)


def test_at_rest_gravity_is_the_signal_and_body_is_zero() -> None:
    still = np.tile((1.0, -2.0, 9.5), (100, 1))
    features = GravitySplitter(50.0).push(still)
    np.testing.assert_allclose(features[:, :3], still, atol=1e-9)
    np.testing.assert_allclose(features[:, 3:], 0.0, atol=1e-9)


def test_a_spike_is_removed_and_a_step_reaches_gravity() -> None:
    signal = np.tile((0.0, 0.0, 9.8), (600, 1))
    signal[50, 0] = 30.0  # one-sample spike: the median filter removes it
    signal[100:, 0] = 2.0  # a tilt: gravity follows it within seconds at 32 Hz
    features = GravitySplitter(32.0).push(signal)
    assert np.abs(features[40:100, 3]).max() < 1e-9
    assert abs(features[-1, 0] - 2.0) < 0.05
    assert features[101, 3] > 1.0  # right after the step it is body acceleration


def test_bad_filter_is_refused() -> None:
    with pytest.raises(ValueError, match="rate_hz / 2"):
        GravitySplitter(3.0, FilterSpec(pass_hz=0.25, stop_hz=2.0))
    with pytest.raises(ValueError, match="pass_hz"):
        GravitySplitter(32.0, FilterSpec(pass_hz=3.0, stop_hz=2.0))


def test_resampler_interpolates_and_does_not_depend_on_batching() -> None:
    stamps = np.cumsum(np.random.default_rng(1).uniform(0.005, 0.03, 300))
    values = np.column_stack((stamps * 2.0, -stamps, np.ones_like(stamps)))
    times, grid = resample(stamps, values, 40.0)
    assert times[0] == stamps[0] and times[-1] <= stamps[-1]
    np.testing.assert_allclose(np.diff(times), 1 / 40.0)
    np.testing.assert_allclose(grid[:, 0], 2.0 * times, atol=1e-12)  # linear is exact
    resampler = StreamResampler(40.0)
    pieces = [resampler.push(stamps[i : i + 7], values[i : i + 7]) for i in range(0, 300, 7)]
    np.testing.assert_allclose(np.concatenate([p[0] for p in pieces]), times)
    np.testing.assert_allclose(np.vstack([p[1] for p in pieces]), grid)


def test_resampler_refuses_a_bad_rate() -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        StreamResampler(0.0)
    with pytest.raises(ValueError, match="rate_hz"):
        StreamResampler(float("nan"))


@pytest.mark.parametrize("rest", [(8.8, -2.7, -5.1), (0.0, 3.0, 9.0), (0.0, 0.0, -9.8)])
def test_rest_rotation_turns_rest_gravity_onto_the_canonical_direction(rest) -> None:
    canonical = np.array([0.0, 0.3, 0.9]) / np.linalg.norm([0.0, 0.3, 0.9])
    samples = np.array(rest) + np.random.default_rng(3).normal(0.0, 0.1, (40, 3))
    rotation = rest_rotation(samples, canonical)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    turned = rotation @ samples.mean(axis=0)
    np.testing.assert_allclose(turned / np.linalg.norm(turned), canonical, atol=1e-12)
    np.testing.assert_allclose(rest_rotation(samples[:1] * 0.0, canonical), np.eye(3))


def test_calibrator_holds_the_rest_back_and_does_not_depend_on_batching() -> None:
    rng = np.random.default_rng(4)
    axis = np.array([1.0, 0.2, 0.0])
    turn = Rotation.from_rotvec(2.0 * axis / np.linalg.norm(axis)).as_matrix()
    acceleration = (rng.normal(0.0, 0.3, (200, 3)) + np.array([0.0, 0.0, 9.8])) @ turn.T
    times = np.arange(200) / 32.0
    calibration = Calibration(1.0, (0.0, 0.0, 1.0))
    whole = OrientationCalibrator(32.0, calibration).push(times, acceleration)
    assert len(whole[0]) == 200
    assert abs(whole[1][:32].mean(axis=0) @ (0.0, 0.0, 1.0)) > 9.7  # rest onto z
    calibrator = OrientationCalibrator(32.0, calibration)
    assert len(calibrator.push(times[:31], acceleration[:31])[0]) == 0  # held back
    parts = [calibrator.push(times[31:40], acceleration[31:40])]
    parts.append(calibrator.push(times[40:], acceleration[40:]))
    np.testing.assert_allclose(np.concatenate([p[0] for p in parts]), times)
    np.testing.assert_allclose(np.vstack([p[1] for p in parts]), whole[1], atol=1e-12)
    short = OrientationCalibrator(32.0, calibration)
    assert len(short.push(times[:10], acceleration[:10])[0]) == 0
    released = short.flush()  # a stream shorter than the rest estimate
    assert len(released[0]) == 10 and len(short.flush()[0]) == 0
    with pytest.raises(ValueError, match="unit canonical"):
        OrientationCalibrator(32.0, Calibration(1.0, (0.0, 0.0, 2.0)))
