"""Window cues: posture, motion energy and cadence of the last seconds of a feature stream.

The GMR curves compare a window with a pattern in time; periodic activities (walking, climbing
stairs) have a random phase and flat curves, and differ mostly in cadence and in how the wrist
moves along and across gravity. These cues describe a window without time alignment, for the
decision layer (:mod:`tandem.har.decision`). Every cue is independent of how the sensor sits
on the wrist (the vertical is each row's gravity direction): the posture itself is in the
models' gravity distances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import HarError
from .vectors import angles_between

__all__ = ["CUES", "CueSpec", "cues", "cues_at"]

CUES = (
    "log_energy",
    "cadence_hz",
    "periodicity",
    "log_vertical_energy",
    "log_horizontal_energy",
    "vertical_cadence_hz",
    "vertical_periodicity",
    "gravity_spread",
    "tilt_change_rad",
    "log_jerk",
    "log_vertical_jerk",
)
"""Cue columns: log of the mean squared body acceleration [log (m/s^2)^2]; the rate of its
strongest period [Hz] and its normalised autocorrelation
(1: perfectly periodic); the same log energy along gravity (vertical) and across it
(horizontal); the rate and autocorrelation of the vertical body acceleration's strongest
period; the spread of the gravity direction, 1 - |mean unit gravity| (0: the forearm keeps its
orientation); the angle between the gravity directions of the window's first and last quarter
[rad] (a change of posture); the log of the mean squared rate of change of the body
acceleration between consecutive rows, all of it and along gravity [log (m/s^3)^2] (how
abruptly the wrist moves: higher for the impacts of walking than for lifting a glass)."""

ENERGY_FLOOR = 1e-3
"""Added to a mean squared body acceleration before the logarithm [(m/s^2)^2]."""

JERK_FLOOR = 1e-3
"""Added to a mean squared jerk before the logarithm [(m/s^3)^2]."""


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
    ``history`` (features (N, 6) at ``rate_hz`` [Hz], gravity then body), shape
    (ends, len(CUES))."""
    return cues_at(history, np.arange(len(history) - ends, len(history)), rate_hz, spec)


def cues_at(history: np.ndarray, end_rows: np.ndarray, rate_hz: float, spec: CueSpec) -> np.ndarray:
    """The cues of the windows ending at rows ``end_rows`` (E,) of ``history``, increasing,
    shape (E, len(CUES)).

    The autocorrelation at lag k is the sum over the window of b_t . b_(t-k) (both rows in
    the window) over the window's sum of |b_t|^2; the vertical one uses v_t = b_t . u_t, u_t
    the unit gravity of row t. The jerk of row t is (b_t - b_(t-1)) times the rate, over the
    window's pairs of consecutive rows.
    """
    window, lags = spec.rows(rate_hz)
    end_rows = np.asarray(end_rows, dtype=int)
    if not len(end_rows):
        return np.empty((0, len(CUES)))
    start = max(0, int(end_rows[0]) - window + 1)
    tail = history[start : int(end_rows[-1]) + 1]
    gravity, body = tail[:, :3], tail[:, 3:]
    up = gravity / np.maximum(np.sqrt(np.einsum("ti,ti->t", gravity, gravity)), 1e-9)[:, None]
    vertical = np.einsum("ti,ti->t", body, up)
    # products[t, j] = x_t . x_(t - lag_j), lag 0 first; rows before the tail read as zero
    # (those pairs are outside every window anyway)
    longest = int(lags[-1])
    offsets = longest - np.concatenate(([0], lags))
    channels = np.column_stack((body, vertical))
    padded = np.concatenate((np.zeros((longest, 4)), channels))
    earlier = np.lib.stride_tricks.sliding_window_view(padded, longest + 1, axis=0)[:, :, offsets]
    body_products = np.einsum("ti,tij->tj", body, earlier[:, :3])
    vertical_products = vertical[:, None] * earlier[:, 3]
    steps = np.diff(channels, axis=0, prepend=channels[:1])  # row t less row t - 1 (0 first)
    jerks = np.column_stack((np.einsum("ti,ti->t", steps[:, :3], steps[:, :3]), steps[:, 3] ** 2))
    last = end_rows - start + 1  # one past each window's last row
    first = np.maximum(last - window, 0)  # each window's first row (fewer rows early on)
    counts = (last - first).astype(float)
    quarter = np.maximum((last - first) // 4, 1)
    # prefix sums of the unit gravity, the energies and the squared jerks: a sum over rows
    # [a, b) is the difference of two rows, for the whole window and its first and last quarter
    single = _cumulative(
        np.column_stack((up, body_products[:, 0], vertical_products[:, 0], jerks * rate_hz**2))
    )
    sums = single[last] - single[first]
    # the first row's pair reaches before the window: jerk sums start one row later
    jerk_sums = single[last, 5:] - single[first + 1, 5:]
    pairs = np.maximum(counts - 1.0, 1.0)
    spread = 1.0 - np.sqrt(np.einsum("ei,ei->e", sums[:, :3], sums[:, :3])) / counts
    energy, vertical_energy = sums[:, 3], sums[:, 4]
    cadence, periodicity = _strongest_period(body_products[:, 1:], energy, first, last, lags)
    vertical_cadence, vertical_periodicity = _strongest_period(
        vertical_products[:, 1:], vertical_energy, first, last, lags
    )
    early = single[first + quarter, :3] - single[first, :3]
    late = single[last, :3] - single[last - quarter, :3]
    tilt = angles_between(early, late)
    return np.column_stack(
        (
            np.log(energy / counts + ENERGY_FLOOR),
            rate_hz / cadence,
            periodicity,
            np.log(vertical_energy / counts + ENERGY_FLOOR),
            np.log(np.maximum(energy - vertical_energy, 0.0) / counts + ENERGY_FLOOR),
            rate_hz / vertical_cadence,
            vertical_periodicity,
            spread,
            tilt,
            np.log(jerk_sums[:, 0] / pairs + JERK_FLOOR),
            np.log(jerk_sums[:, 1] / pairs + JERK_FLOOR),
        )
    )


def _strongest_period(
    lagged: np.ndarray, energy: np.ndarray, first: np.ndarray, last: np.ndarray, lags: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The lag [rows] of the largest normalised autocorrelation of each window, and that
    autocorrelation, from the lagged products (N, lags) and the windows' energies (E,)."""
    sums = _window_sums(lagged, first[:, None] + lags[None], last[:, None])
    correlation = sums / np.maximum(energy, 1e-12)[:, None]
    strongest = correlation.argmax(axis=1)
    return lags[strongest], correlation[np.arange(len(energy)), strongest]


def _cumulative(values: np.ndarray) -> np.ndarray:
    """Prefix sums of ``values`` (N, D) with a zero row first, shape (N + 1, D)."""
    return np.concatenate((np.zeros((1, values.shape[1])), np.cumsum(values, axis=0)))


def _window_sums(values: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Sums of column j of ``values`` (N, D) over rows [first[e, j], last[e, 0]) (index
    arrays (E, D) and (E, 1)), shape (E, D); an empty range sums to 0."""
    cumulative = _cumulative(values)
    first = np.minimum(first, last)
    columns = np.arange(values.shape[1])[None]
    return cumulative[last, columns] - cumulative[first, columns]
