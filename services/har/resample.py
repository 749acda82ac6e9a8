"""Uniform resampling of a timestamped stream, in batches or all at once with one result."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["StreamResampler", "resample"]


class StreamResampler:
    """Linear interpolation of a stream onto a uniform grid, one batch at a time.

    The grid starts at the first stamp and steps by ``1 / rate_hz``; a grid point is emitted
    once a sample at or after it has arrived, so batching does not change the output.

    Args:
        rate_hz: Grid rate [Hz].
    """

    def __init__(self, rate_hz: float) -> None:
        if not math.isfinite(rate_hz) or rate_hz <= 0.0:
            raise ValueError(f"rate_hz: must be positive and finite, got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.reset()

    def reset(self) -> None:
        """Forgets the stream; the next sample starts a new grid."""
        self._last_stamp: float | None = None
        self._last_value: np.ndarray | None = None
        self._next_index = 0
        self._origin = 0.0

    @property
    def last_stamp(self) -> float | None:
        """Stamp of the newest sample received [s], or None before the first."""
        return self._last_stamp

    def push(self, stamps: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Adds samples (stamps increasing, after the last one); returns the new grid points
        as (times [s], shape (M,); values, shape (M, D))."""
        if self._last_stamp is None or self._last_value is None:
            self._origin = float(stamps[0])
            known_t, known_v = stamps, values
        else:
            known_t = np.concatenate(([self._last_stamp], stamps))
            known_v = np.concatenate((self._last_value[None], values))
        step = 1.0 / self.rate_hz
        # grid points up to the newest stamp (a hair of tolerance for float round-off)
        last_index = math.floor((float(stamps[-1]) - self._origin) * self.rate_hz + 1e-9)
        indices = np.arange(self._next_index, last_index + 1)
        times = self._origin + indices * step
        grid = np.column_stack(
            [np.interp(times, known_t, known_v[:, axis]) for axis in range(values.shape[1])]
        ).reshape(len(times), values.shape[1])
        self._next_index = last_index + 1
        self._last_stamp = float(stamps[-1])
        self._last_value = np.array(values[-1], dtype=float)
        return times, grid


def resample(
    stamps: np.ndarray, values: np.ndarray, rate_hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """A whole stream on the uniform grid of ``rate_hz`` [Hz] from its first stamp."""
    return StreamResampler(rate_hz).push(np.asarray(stamps, float), np.asarray(values, float))
