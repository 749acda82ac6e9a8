"""How the sensor sits on the wrist, estimated once per stream from the wearer's own motion.

The models describe the gravity direction in the frame of a sensor worn as in training. A
sensor turned on the wrist (a rotation M of its frame) reads every gravity direction turned
by M^T, so none of the models' windows fits. One rotation per stream undoes that: the
gravity directions the stream visits over time (rest, the carry pose, the pose of screwing,
...) are matched to the directions the models expect (the expected gravity curves of every
model: the postures of the training wearers' gestures, with the rest and carry poses at
their ends), and the rotation that best takes the first onto the second is found by
expectation-maximisation: each direction is softly assigned to the model directions near it
(a von Mises-Fisher kernel of concentration ``concentration``, with an outlier weight for
postures no model holds), and the rotation maximising the weighted agreement is the Kabsch
solution of the weighted cross-covariance, to which a prior ``prior_weight`` times the
identity is added: with little evidence, or evidence that fixes only part of the rotation
(a still wrist fixes two of its three angles), the estimate stays at or near the identity.

It uses the distribution of the directions over minutes, not the first seconds: a
restarted recogniser may begin mid-task, with the wrist still at the carry pose, which a
calibration at the first seconds would take for rest. Until ``min_points`` directions are in
(``min_points * every_s`` seconds of stream) the rotation is the identity.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

__all__ = ["DEFAULT_MOUNTING", "MountConfig", "MountEstimator", "kabsch"]


class MountConfig(NamedTuple):
    """Settings of :class:`MountEstimator` (chosen on validation persons 100-119, both
    spreads, ``docs/har.md``).

    Attributes:
        every_s: One gravity direction is kept per this much stream [s].
        memory_s: Directions older than this are forgotten [s].
        update_s: The rotation is estimated again after this much stream [s].
        min_points: Directions needed before the rotation leaves the identity.
        concentration: Concentration of the kernel matching a direction to the models'
            directions (about 1 / sigma^2, sigma the angular spread [rad]).
        outlier_deg: A direction further than this from every model direction weighs as
            much as the outlier component [deg].
        prior_weight: Weight of the identity in the cross-covariance, in directions.
        iterations: Expectation-maximisation steps per update.
        max_deg: An estimate turning the sensor further than this is not trusted (the
            identity is kept) [deg].
        min_deg: The turn applied is the estimate's less this, about the same axis (none
            below it) [deg]: the models were trained on wearers whose sensors sat within
            some degrees of each other, and their thresholds on those wearers' idle motion
            as it was read; turning such a sensor onto the models' mean brings idle
            motion closer to them than the thresholds were set for.
        gravity_band: A gravity estimate is used only if its norm is within this fraction
            of the median norm of the models' gravity (the wrist not accelerating hard).
    """

    every_s: float = 0.25
    memory_s: float = 300.0
    update_s: float = 2.0
    min_points: int = 40
    concentration: float = 10.0
    outlier_deg: float = 30.0
    prior_weight: float = 10.0
    iterations: int = 4
    max_deg: float = 60.0
    min_deg: float = 8.0
    gravity_band: float = 0.15

    def check(self) -> None:
        """Raises ValueError naming the first setting out of range."""
        for name, value, low, high in (
            ("every_s", self.every_s, 1e-3, 60.0),
            ("memory_s", self.memory_s, 1.0, 86400.0),
            ("update_s", self.update_s, 1e-3, 3600.0),
            ("min_points", float(self.min_points), 1.0, 1e6),
            ("concentration", self.concentration, 1e-3, 1e4),
            ("outlier_deg", self.outlier_deg, 0.0, 180.0),
            ("prior_weight", self.prior_weight, 0.0, 1e6),
            ("iterations", float(self.iterations), 1.0, 100.0),
            ("max_deg", self.max_deg, 0.0, 180.0),
            ("min_deg", self.min_deg, 0.0, 180.0),
            ("gravity_band", self.gravity_band, 0.0, 1.0),
        ):
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError(f"mounting {name}: must be in [{low}, {high}], got {value}")
        if self.memory_s < self.min_points * self.every_s:
            raise ValueError(
                f"mounting memory_s ({self.memory_s}) must hold min_points ({self.min_points}) "
                f"directions of every_s ({self.every_s})"
            )


DEFAULT_MOUNTING = MountConfig()
"""The recogniser's default (``Recogniser(mounting=...)``; None turns the estimate off)."""


def kabsch(products: np.ndarray) -> np.ndarray:
    """The rotation R (3, 3) maximising trace(R^T H) for H = ``products`` (3, 3), i.e.
    maximising sum w (R u) . r for H = sum w r u^T (a rotation, never a reflection)."""
    left, _, right = np.linalg.svd(products)
    flip = np.ones(3)
    flip[2] = np.sign(np.linalg.det(left @ right)) or 1.0
    return (left * flip) @ right


class MountEstimator:
    """Estimates, over a stream, the rotation taking its gravity directions onto the models'.

    Feed it the gravity features (N, 3) [m/s^2] of the stream as the sensor reads them, at
    ``rate_hz``; :attr:`estimate` is the rotation found, :attr:`rotation` the one to apply
    (the estimate less ``min_deg``), turning the sensor's frame into the models' (apply it to
    both the gravity and the body acceleration: ``features @ rotation.T``). The estimate depends
    only on the samples, not on how the stream is cut (:attr:`due`).

    Args:
        reference: The models' gravity curves, each (T, 3) [m/s^2].
        rate_hz: Rate of the features [Hz].
        config: Settings.
    """

    def __init__(
        self, reference: Sequence[np.ndarray], rate_hz: float, config: MountConfig
    ) -> None:
        config.check()
        rows = np.concatenate([np.asarray(curve, dtype=float)[:, :3] for curve in reference])
        norms = np.linalg.norm(rows, axis=1)
        if not (len(rows) and np.all(norms > 0.0) and np.all(np.isfinite(rows))):
            raise ValueError("mounting reference: need finite, non-zero gravity rows")
        self.config = config
        self._directions = rows / norms[:, None]  # (K, 3)
        self._gravity = float(np.median(norms))
        self._every = max(1, round(config.every_s * rate_hz))
        self._update = max(1, round(config.update_s * rate_hz))
        self._capacity = max(config.min_points, round(config.memory_s / config.every_s))
        self._outlier = config.concentration * math.cos(math.radians(config.outlier_deg))
        self.reset()

    def reset(self) -> None:
        """Forgets the stream; the estimate and the rotation are the identity again."""
        self.estimate = np.eye(3)
        self.rotation = np.eye(3)
        self.updates = 0
        self._points = np.empty((0, 3))
        self._rows = 0  # rows seen since the stream began
        self._since_update = 0

    @property
    def points(self) -> int:
        """How many gravity directions the estimate holds."""
        return len(self._points)

    @property
    def due(self) -> int:
        """Rows until the next estimate (at every ``update_s`` of stream, counted from its
        start): push at most this many at a time for a result independent of the cut."""
        return self._update - self._since_update

    def push(self, gravity: np.ndarray) -> bool:
        """Adds gravity rows (N, 3) [m/s^2], at most :attr:`due` of them; True if
        :attr:`rotation` changed (estimated again after the last of them, if it was due and
        enough directions are in)."""
        count = len(gravity)
        if count > self.due:
            raise ValueError(f"mounting: {count} rows pushed, {self.due} due at most")
        first = (-self._rows) % self._every  # the rows kept: every ``_every``-th of the stream
        self._rows += count
        kept = gravity[first :: self._every]
        if len(kept):
            norms = np.linalg.norm(kept, axis=1)
            steady = np.abs(norms - self._gravity) <= self.config.gravity_band * self._gravity
            if steady.any():
                fresh = kept[steady] / norms[steady, None]
                self._points = np.concatenate((self._points, fresh))[-self._capacity :]
        self._since_update += count
        if self._since_update < self._update:
            return False
        self._since_update = 0
        if len(self._points) < self.config.min_points:
            return False
        before = self.rotation
        self.estimate = self._estimate(self.estimate)
        self.rotation = self._applied(self.estimate)
        self.updates += 1
        return not np.array_equal(before, self.rotation)

    def _applied(self, estimate: np.ndarray) -> np.ndarray:
        """The estimate's turn less ``min_deg`` about the same axis."""
        if self.config.min_deg == 0.0:
            return estimate
        vector = pin.log3(estimate)
        angle = float(np.linalg.norm(vector))
        kept = max(0.0, angle - math.radians(self.config.min_deg))
        if kept == 0.0:
            return np.eye(3)
        return np.asarray(pin.exp3(vector * (kept / angle)))

    def _estimate(self, start: np.ndarray) -> np.ndarray:
        config = self.config
        points = self._points
        rotation = start
        for _ in range(config.iterations):
            logits = config.concentration * ((points @ rotation.T) @ self._directions.T)
            top = np.maximum(logits.max(axis=1, keepdims=True), self._outlier)
            weights = np.exp(logits - top)
            weights /= weights.sum(axis=1, keepdims=True) + np.exp(self._outlier - top)
            products = self._directions.T @ (weights.T @ points)  # sum_tk w r_k u_t^T
            rotation = kabsch(products + config.prior_weight * np.eye(3))
        angle = math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(rotation) - 1.0) / 2.0))))
        return rotation if angle <= config.max_deg else np.eye(3)
