"""Window cues: posture, motion energy and cadence of the last seconds of a feature stream.

The GMR curves compare a window with a pattern in time; periodic activities (walking, climbing
stairs) have a random phase and flat curves, and differ mostly in cadence. These cues describe
a window without time alignment, for the decision layer (:mod:`tandem.har.decision`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import HarError

__all__ = ["CUES", "CueSpec", "cues"]

CUES = ("gravity_x", "gravity_y", "gravity_z", "log_energy", "cadence_hz", "periodicity")
"""Cue columns: mean gravity [m/s^2]; log of the mean squared body acceleration
[log (m/s^2)^2]; the rate of the strongest body-acceleration period [Hz]; its normalised
autocorrelation (1: perfectly periodic)."""

ENERGY_FLOOR = 1e-3
"""Added to the mean squared body acceleration before the logarithm [(m/s^2)^2]."""


@dataclass(frozen=True)
class CueSpec:
    """The window the cues are computed over.

    Attributes:
        window_s: Window length [s] (the first rows of a stream use the rows there are).
        min_period_s: Shortest period searched for the cadence [s].
        max_period_s: Longest period searched [s]; at most half the window.
    """

    window_s: float = 4.0
    min_period_s: float = 0.25
    max_period_s: float = 2.0

    def __post_init__(self) -> None:
        values = (self.window_s, self.min_period_s, self.max_period_s)
        if not (
            all(math.isfinite(value) for value in values)
            and 0.0 < self.min_period_s <= self.max_period_s <= self.window_s / 2.0 <= 30.0
        ):
            raise HarError(
                "cues: need 0 < min_period_s <= max_period_s <= window_s / 2 <= 30 s, got "
                f"{self.min_period_s}, {self.max_period_s}, {self.window_s}"
            )

    def rows(self, rate_hz: float) -> tuple[int, np.ndarray]:
        """The window in rows and the searched lags in rows (at least one) at ``rate_hz``
        [Hz]."""
        window = max(4, round(self.window_s * rate_hz))
        shortest = max(1, round(self.min_period_s * rate_hz))
        longest = max(shortest, min(window // 2, round(self.max_period_s * rate_hz)))
        return window, np.arange(shortest, longest + 1)


def cues(history: np.ndarray, ends: int, rate_hz: float, spec: CueSpec) -> np.ndarray:
    """The cues (:data:`CUES`) of the windows ending at each of the last ``ends`` rows of
    ``history`` (features (N, 6) at ``rate_hz`` [Hz], gravity then body), shape (ends, 6).

    The autocorrelation at lag k is the sum over the window of b_t . b_(t-k) (both rows in
    the window) over the window's sum of |b_t|^2.
    """
    window, lags = spec.rows(rate_hz)
    start = max(0, len(history) - ends - window + 1)
    tail = history[start:]
    gravity, body = tail[:, :3], tail[:, 3:]
    # products[t, j] = b_t . b_(t - lag_j) (0 for j = 0's energy column: lag 0), rows before
    # the tail read as zero (those pairs are outside every window anyway)
    longest = int(lags[-1])
    padded = np.concatenate((np.zeros((longest, 3)), body))
    earlier = np.lib.stride_tricks.sliding_window_view(padded, longest + 1, axis=0)
    offsets = longest - np.concatenate(([0], lags))
    products = np.einsum("ti,tij->tj", body, earlier[:, :, offsets])
    last = np.arange(len(tail) - ends, len(tail)) + 1  # one past each window's last row
    first = np.maximum(last - window, 0)  # each window's first row (fewer rows early on)
    counts = (last - first).astype(float)
    energy = _window_sums(products[:, :1], first, last)[:, 0]
    lagged = _window_sums(products[:, 1:], first[:, None] + lags[None], last[:, None])
    correlation = lagged / np.maximum(energy, 1e-12)[:, None]
    strongest = correlation.argmax(axis=1)
    mean_gravity = _window_sums(gravity, first, last) / counts[:, None]
    return np.column_stack(
        (
            mean_gravity,
            np.log(energy / counts + ENERGY_FLOOR),
            rate_hz / lags[strongest],
            correlation[np.arange(ends), strongest],
        )
    )


def _window_sums(values: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Sums of ``values`` (N, D) over rows [first, last) (broadcast index arrays); an empty
    range sums to 0."""
    cumulative = np.concatenate((np.zeros((1, values.shape[1])), np.cumsum(values, axis=0)))
    first = np.minimum(first, last)
    if first.ndim == 1:
        return cumulative[last] - cumulative[first]
    columns = np.arange(values.shape[1])[None]
    return cumulative[last, columns] - cumulative[first, columns]
