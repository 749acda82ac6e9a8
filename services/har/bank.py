"""Every (model, time scale) window of a set of models, compared with a stream at once."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .vectors import angles_between

__all__ = ["PARTS", "WindowBank"]

PARTS = ("gravity", "body")
"""The two parts of a distance: gravity (features 0-2) and body acceleration (3-5)."""


class WindowBank:
    """The windows of several models at several scales, as one batch of array operations.

    Window p covers the last ``lengths[p]`` rows of the history; it is resampled to the
    model's steps by linear interpolation and compared with the expected curve. Models with
    fewer steps or scales are padded (zero whitening, repeated scales), so the result has a
    fixed shape (ends, models, scales). The covariances are block-diagonal (the gravity and the
    body mixtures are fitted apart), so a distance is the sum of a gravity and a body part.

    Args:
        models: :class:`~tandem.har.model.GestureModel` instances.
        rate_hz: Rate of the history rows [Hz].
    """

    def __init__(self, models: Sequence, rate_hz: float) -> None:
        steps = max(model.length for model in models)
        scales = max(len(model.scales) for model in models)
        pairs = [
            (model, lengths[min(index, len(lengths) - 1)])
            for model in models
            for lengths in [model.window_lengths(rate_hz)]
            for index in range(scales)
        ]
        count = len(pairs)
        self.shape = (len(models), scales)
        self.lengths = np.array([length for _, length in pairs])
        self._offsets = np.zeros((count, steps), dtype=int)
        self._weights = np.zeros((count, steps, 1))
        self._mean = np.zeros((count, steps, 6))
        self._whitening = np.zeros((count, steps, 6, 6))
        self._steps = np.empty(count)
        self._used = np.zeros((count, steps, 1))  # 1 on a model's steps, 0 on the padding
        self._log_det = np.empty((count, len(PARTS)))
        for pair, (model, length) in enumerate(pairs):
            position = np.linspace(0.0, length - 1.0, model.length)
            lower = np.minimum(np.floor(position).astype(int), length - 2)
            self._offsets[pair, : model.length] = lower - (length - 1)
            self._weights[pair, : model.length, 0] = position - lower
            self._mean[pair, : model.length] = model.mean
            self._whitening[pair, : model.length] = model.whitening
            self._steps[pair] = model.length
            self._used[pair, : model.length] = 1.0
            self._log_det[pair] = model.part_log_dets
            self._offsets[pair, model.length :] = -1  # padding: any valid row, weight 0

    def distances(self, history: np.ndarray, ends: int) -> np.ndarray:
        """Distances of the windows ending at each of the last ``ends`` rows of ``history``
        (N, 6), shape (ends, models, scales); a window reaching before the first row is at
        infinite distance."""
        return self.part_distances(history, ends).sum(axis=3)

    def part_distances(self, history: np.ndarray, ends: int) -> np.ndarray:
        """The gravity and body parts of :meth:`distances` (each its mean squared
        Mahalanobis distance plus mean log-determinant), shape (ends, models, scales, 2)."""
        return self.part_distances_at(history, len(history) - ends + np.arange(ends))

    def part_distances_at(self, history: np.ndarray, end_rows: np.ndarray) -> np.ndarray:
        """:meth:`part_distances` of the windows ending at rows ``end_rows`` (E,) of
        ``history``, shape (E, models, scales, 2)."""
        windows, valid = self._windows(history, end_rows)
        return self._compared(windows, valid)

    def turned_part_distances_at(
        self, history: np.ndarray, end_rows: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`part_distances_at` of each window turned by the rotation that best aligns
        its gravity with the model's expected gravity (least squares over the steps, the
        Kabsch solution), the same rotation applied to its body acceleration: the distance
        as if the sensor sat on the wrist as in training, whatever its mounting. Also returns
        how far the turn moves the window's mean gravity direction [rad], (E, models,
        scales): the part of the rotation the window fixes (a turn about gravity does not
        change a still window)."""
        windows, valid = self._windows(history, end_rows)
        gravity = windows[..., :3] * self._used[None]
        products = np.swapaxes(gravity, 2, 3) @ self._mean[None, :, :, :3]  # sum_t x_t m_t^T
        left, _, right = np.linalg.svd(products)  # products = left diag right
        flip = np.ones(left.shape[:-1])
        flip[..., 2] = np.sign(np.linalg.det(left @ right))  # a rotation, not a reflection
        # rotation^T = left diag(flip) right, applied to the rows x_t^T of both parts
        transposed = (left * flip[..., None, :]) @ right
        shape = windows.shape
        turned = (windows.reshape(*shape[:2], -1, 3) @ transposed).reshape(shape)
        before = gravity.sum(axis=2)
        after = (before[:, :, None] @ transposed)[:, :, 0]
        tilt = angles_between(before, after)
        return self._compared(turned, valid), tilt.reshape(len(windows), *self.shape)

    def _windows(self, history: np.ndarray, end_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The windows ending at ``end_rows``, resampled to the steps, (E, pairs, steps, 6),
        and which of them lie inside the history, (E, pairs)."""
        rows = end_rows[:, None, None] + self._offsets[None]
        valid = end_rows[:, None] - (self.lengths[None] - 1) >= 0
        rows = np.clip(rows, 0, len(history) - 1)  # invalid windows read any row
        after = np.minimum(rows + 1, len(history) - 1)
        windows = history[rows] * (1.0 - self._weights) + history[after] * self._weights
        return windows, valid

    def _compared(self, windows: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Part distances of windows (E, pairs, steps, 6), shape (E, models, scales, 2)."""
        ends = len(windows)
        whitened = np.einsum("ptij,eptj->epti", self._whitening, windows - self._mean)
        squares = np.einsum("epti,epti->epi", whitened, whitened).reshape(
            ends, len(self.lengths), 2, 3
        )
        result = squares.sum(axis=3) / self._steps[:, None] + self._log_det
        result[~valid] = np.inf
        return result.reshape(ends, *self.shape, len(PARTS))

    def window(self, history: np.ndarray, pair: int) -> np.ndarray:
        """Window ``pair`` (model * scales + scale) ending at the last row, resampled to its
        model's steps (padding included), shape (steps, 6)."""
        rows = len(history) - 1 + self._offsets[pair]
        weight = self._weights[pair]
        return history[rows] * (1.0 - weight) + history[rows + 1] * weight
