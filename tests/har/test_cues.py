"""Window cues: energy, cadence and posture change, independent of how the sensor sits and of
how the stream is cut."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tandem.har import HarError
from tandem.har.cues import CUES, ENERGY_FLOOR, JERK_FLOOR, CueSpec, cues, cues_at

RATE_HZ = 32.0
COLUMN = {name: index for index, name in enumerate(CUES)}


def stream(frequency_hz: float, rows: int = 400, seed: int = 0) -> np.ndarray:
    """Features (rows, 6): still gravity (0, 3, 9) and a noisy sine of body acceleration along
    x, across gravity."""
    times = np.arange(rows) / RATE_HZ
    noise = np.random.default_rng(seed).normal(scale=0.1, size=rows)
    history = np.zeros((rows, 6))
    history[:, :3] = (0.0, 3.0, 9.0)
    history[:, 3] = np.sin(2.0 * np.pi * frequency_hz * times) + noise
    return history


@pytest.mark.parametrize("frequency_hz", [0.8, 1.6, 2.0])
def test_cadence_is_the_period_of_the_body_acceleration(frequency_hz: float) -> None:
    last = cues(stream(frequency_hz), 1, RATE_HZ, CueSpec())[0]
    assert len(last) == len(CUES)
    assert last[COLUMN["cadence_hz"]] == pytest.approx(frequency_hz, rel=0.05)
    assert last[COLUMN["periodicity"]] > 0.6
    # a unit sine has mean square 1/2 (noise adds 0.01), all of it across gravity
    energy = np.log(0.51 + ENERGY_FLOOR)
    assert last[COLUMN["log_energy"]] == pytest.approx(energy, abs=0.1)
    assert last[COLUMN["log_horizontal_energy"]] == pytest.approx(energy, abs=0.1)
    assert last[COLUMN["log_vertical_energy"]] == pytest.approx(np.log(ENERGY_FLOOR), abs=0.01)
    assert last[COLUMN["gravity_spread"]] == pytest.approx(0.0, abs=1e-12)
    assert last[COLUMN["tilt_change_rad"]] == pytest.approx(0.0, abs=1e-6)


def test_vertical_motion_has_its_own_cadence() -> None:
    history = stream(1.0)
    up = np.array([0.0, 3.0, 9.0]) / np.linalg.norm([0.0, 3.0, 9.0])
    history[:, 3:] = np.sin(2.0 * np.pi * 1.5 * np.arange(len(history)) / RATE_HZ)[:, None] * up
    last = cues(history, 1, RATE_HZ, CueSpec())[0]
    assert last[COLUMN["vertical_cadence_hz"]] == pytest.approx(1.5, rel=0.05)
    assert last[COLUMN["vertical_periodicity"]] > 0.6
    assert last[COLUMN["log_vertical_energy"]] == pytest.approx(last[COLUMN["log_energy"]])
    assert last[COLUMN["log_horizontal_energy"]] < np.log(ENERGY_FLOOR) + 0.01


def test_jerk_is_the_rate_of_change_of_the_body_acceleration() -> None:
    # a sine of amplitude A at f changes at most by 2 A sin(pi f / rate) per row: its
    # mean squared jerk is 2 (A rate sin(pi f / rate))^2
    times = np.arange(400) / RATE_HZ
    up = np.array([0.0, 3.0, 9.0]) / np.linalg.norm([0.0, 3.0, 9.0])
    history = stream(1.0)
    history[:, 3:] = (0.5 * np.sin(2.0 * np.pi * 3.0 * times))[:, None] * up
    history[:, 3] += np.sin(2.0 * np.pi * 1.0 * times)
    last = cues(history, 1, RATE_HZ, CueSpec())[0]
    vertical = 2.0 * (0.5 * RATE_HZ * np.sin(np.pi * 3.0 / RATE_HZ)) ** 2
    across = 2.0 * (RATE_HZ * np.sin(np.pi * 1.0 / RATE_HZ)) ** 2
    assert last[COLUMN["log_vertical_jerk"]] == pytest.approx(np.log(vertical), abs=0.05)
    assert last[COLUMN["log_jerk"]] == pytest.approx(np.log(vertical + across), abs=0.05)
    still = cues(np.tile(history[:1], (200, 1)), 1, RATE_HZ, CueSpec())[0]
    assert still[COLUMN["log_jerk"]] == pytest.approx(np.log(JERK_FLOOR))


def test_noise_is_not_periodic() -> None:
    history = stream(1.0)
    history[:, 3:] = np.random.default_rng(1).normal(size=(len(history), 3))
    last = cues(history, 1, RATE_HZ, CueSpec())[0]
    assert last[COLUMN["periodicity"]] < 0.3 and last[COLUMN["vertical_periodicity"]] < 0.3


def test_a_change_of_posture_is_its_angle() -> None:
    history = stream(1.0, rows=128)  # one window of 4 s
    history[:64, :3] = (0.0, 0.0, 9.8)  # forearm level, then turned by a right angle
    history[64:, :3] = (9.8, 0.0, 0.0)
    last = cues(history, 1, RATE_HZ, CueSpec())[0]
    assert last[COLUMN["tilt_change_rad"]] == pytest.approx(np.pi / 2)
    assert last[COLUMN["gravity_spread"]] == pytest.approx(1.0 - np.sqrt(0.5))


def test_cues_do_not_depend_on_how_the_sensor_sits() -> None:
    history = stream(1.3)
    history[:, 4] = 0.5 * np.cos(2.0 * np.pi * 0.7 * np.arange(len(history)) / RATE_HZ)
    history[200:, :3] = (3.0, 3.0, 8.5)
    turned = history.copy()
    axis = np.array([1.0, -2.0, 0.5])
    mounting = Rotation.from_rotvec(2.0 * axis / np.linalg.norm(axis)).as_matrix()
    turned[:, :3], turned[:, 3:] = history[:, :3] @ mounting.T, history[:, 3:] @ mounting.T
    np.testing.assert_allclose(
        cues(turned, 300, RATE_HZ, CueSpec()), cues(history, 300, RATE_HZ, CueSpec()), atol=1e-9
    )


def test_cues_do_not_depend_on_how_the_stream_is_cut() -> None:
    history = stream(1.3)
    history[150:, :3] = (2.0, 3.0, 9.0)
    whole = cues(history, len(history), RATE_HZ, CueSpec())
    for end, ends in ((5, 5), (100, 8), (250, 8)):
        part = cues(history[:end], ends, RATE_HZ, CueSpec())
        np.testing.assert_allclose(part, whole[end - ends : end])
    rows = np.array([3, 140, 141, 390])
    np.testing.assert_allclose(cues_at(history, rows, RATE_HZ, CueSpec()), whole[rows])
    assert cues_at(history, np.array([], dtype=int), RATE_HZ, CueSpec()).shape == (0, len(CUES))
    # the first rows use what there is: the energy of two rows
    history[:2, 3:] = ((1.0, 0.0, 0.0), (3.0, 0.0, 0.0))
    first = cues(history[:2], 1, RATE_HZ, CueSpec())[0]
    assert first[COLUMN["log_energy"]] == pytest.approx(np.log(5.0 + ENERGY_FLOOR))
    # and the jerk of their one pair of rows
    jerk = (2.0 * RATE_HZ) ** 2
    assert first[COLUMN["log_jerk"]] == pytest.approx(np.log(jerk + JERK_FLOOR))


@pytest.mark.parametrize(
    "spec",
    [
        {"window_s": 0.0},
        {"min_period_s": 0.0},
        {"min_period_s": 1.0, "max_period_s": 0.5},
        {"window_s": 2.0, "max_period_s": 1.5},
        {"window_s": float("nan")},
    ],
)
def test_bad_cue_windows_are_refused(spec: dict[str, float]) -> None:
    with pytest.raises(HarError, match="cues: need"):
        CueSpec(**spec)
