"""Window cues: posture, energy and cadence, the same however the stream is cut."""

from __future__ import annotations

import numpy as np
import pytest

from tandem.har import HarError
from tandem.har.cues import CUES, ENERGY_FLOOR, CueSpec, cues

RATE_HZ = 32.0


def stream(frequency_hz: float, rows: int = 400, seed: int = 0) -> np.ndarray:
    """Features (rows, 6): still gravity (0, 3, 9) and a noisy sine of body acceleration."""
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
    np.testing.assert_allclose(last[:3], (0.0, 3.0, 9.0))
    assert last[4] == pytest.approx(frequency_hz, rel=0.05)
    assert last[5] > 0.6  # periodic
    # a unit sine has mean square 1/2 (noise adds 0.01)
    assert last[3] == pytest.approx(np.log(0.51 + ENERGY_FLOOR), abs=0.1)


def test_noise_is_not_periodic() -> None:
    history = stream(1.0)
    history[:, 3] = np.random.default_rng(1).normal(size=len(history))
    assert cues(history, 1, RATE_HZ, CueSpec())[0, 5] < 0.3


def test_cues_do_not_depend_on_how_the_stream_is_cut() -> None:
    history = stream(1.3)
    whole = cues(history, len(history), RATE_HZ, CueSpec())
    for end, ends in ((5, 5), (100, 8), (250, 8)):
        part = cues(history[:end], ends, RATE_HZ, CueSpec())
        np.testing.assert_allclose(part, whole[end - ends : end])
    # the first rows use what there is: the mean of two rows
    history[1, :3] = (0.0, 5.0, 9.0)
    np.testing.assert_allclose(cues(history[:2], 1, RATE_HZ, CueSpec())[0, :3], (0.0, 4.0, 9.0))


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
