"""Preprocessing: median filter, then gravity and body acceleration split by a low-pass filter.

The reference implementation filters whole recordings offline and compensates the filter's
group delay. Here the filter is causal and carries its state across batches, and the very same
filter runs in training and in recognition: a window seen online has exactly the features the
model was trained on, and no sample waits for future ones. Being causal, the gravity estimate
lags the true gravity by the filter's group delay (measured: ``tandem bench gravity``,
:mod:`.gravity_lag`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tandem.messages import Wrist

__all__ = [
    "FEATURES",
    "Calibration",
    "FilterSpec",
    "GravityFilter",
    "GravitySplitter",
    "OrientationCalibrator",
    "as_right_wrist",
    "design_gravity_filter",
    "gravity_filter",
    "rest_rotation",
]

FEATURES = ("gx", "gy", "gz", "bx", "by", "bz")
"""Feature columns: gravity (low-pass) and body (the rest) acceleration [m/s^2]."""


def as_right_wrist(acceleration: np.ndarray, wrist: Wrist) -> np.ndarray:
    """Samples (N, 3) [m/s^2] of a sensor on ``wrist`` as if on a right wrist: a left
    wrist's are mirrored (sensor y negated), the motion of a left arm being the mirror image
    of a right arm's across the body's sagittal plane. The sensor frame is the wearable's:
    x along the forearm, z out of the back of the hand (``docs/human.md``)."""
    if wrist == "right":
        return acceleration
    return acceleration * np.array([1.0, -1.0, 1.0])


class FilterSpec(NamedTuple):
    """The gravity low-pass filter, a Chebyshev type I design.

    Attributes:
        pass_hz: Passband edge [Hz].
        stop_hz: Stopband edge [Hz].
        ripple_db: Largest passband ripple [dB].
        attenuation_db: Smallest stopband attenuation [dB].
    """

    pass_hz: float = 0.25
    stop_hz: float = 2.0
    ripple_db: float = 0.5
    attenuation_db: float = 40.0


class GravityFilter(NamedTuple):
    """The gravity low-pass as a discrete state-space system of one input and one output:
    ``x[k+1] = a x[k] + b u[k]``, ``y[k] = c x[k] + d u[k]``.

    Attributes:
        a: State matrix (n, n).
        b: Input vector (n,).
        c: Output vector (n,).
        d: Feedthrough.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: float

    def check(self) -> None:
        """Raises ``ValueError`` naming what is wrong: shapes, a value that is not finite, or
        an unstable system (a pole on or outside the unit circle)."""
        order = len(self.b)
        shapes = {"a": (order, order), "b": (order,), "c": (order,)}
        for name, shape in shapes.items():
            value = getattr(self, name)
            if value.shape != shape:
                raise ValueError(f"filter design: {name} has shape {value.shape}, expected {shape}")
        values = (self.a, self.b, self.c, np.array([self.d]))
        if order == 0 or not all(np.isfinite(value).all() for value in values):
            raise ValueError("filter design: need a state of order 1 or more, all finite")
        if np.abs(np.linalg.eigvals(self.a)).max() >= 1.0:
            raise ValueError("filter design: unstable (a pole on or outside the unit circle)")


def gravity_filter(rate_hz: float, spec: FilterSpec) -> tuple[np.ndarray, np.ndarray]:
    """The transfer function (numerator, denominator) of :class:`GravitySplitter`'s low-pass
    at ``rate_hz`` [Hz]: the lowest-order Chebyshev type I design that meets ``spec``."""
    from scipy import signal  # a second of start-up: only where a filter is designed

    order, edge = signal.cheb1ord(
        spec.pass_hz, spec.stop_hz, spec.ripple_db, spec.attenuation_db, fs=rate_hz
    )
    numerator, denominator = signal.cheby1(order, spec.ripple_db, edge, fs=rate_hz)
    return numerator, denominator


def design_gravity_filter(rate_hz: float, spec: FilterSpec) -> GravityFilter:
    """:func:`gravity_filter` as a state-space system (controller canonical form); raises
    ``ValueError`` if the edges are not ``0 < pass_hz < stop_hz < rate_hz / 2``."""
    from scipy import signal

    if not 0.0 < spec.pass_hz < spec.stop_hz < rate_hz / 2.0:
        raise ValueError(
            f"filter: need 0 < pass_hz ({spec.pass_hz}) < stop_hz ({spec.stop_hz}) "
            f"< rate_hz / 2 ({rate_hz / 2.0})"
        )
    a, b, c, d = signal.tf2ss(*gravity_filter(rate_hz, spec))
    return GravityFilter(a, b[:, 0], c[0], float(d[0, 0]))


class Calibration(NamedTuple):
    """Orientation normalisation of a stream: the mean acceleration over its first
    ``seconds`` is taken as the wearer's gravity at rest, and every sample is turned by the
    smallest rotation that takes that direction onto ``canonical`` (how the sensor sits on
    the wrist and the posture at the start no longer matter, only the motion from there).

    Attributes:
        seconds: Length of the rest estimate at the start of a stream [s].
        canonical: Unit direction rest gravity is turned onto (sensor frame; training
            takes the mean rest direction of its recordings).
    """

    seconds: float
    canonical: tuple[float, float, float]


def rest_rotation(samples: np.ndarray, canonical: np.ndarray) -> np.ndarray:
    """The smallest rotation R (3, 3) with R @ rest parallel to ``canonical`` (unit), rest
    being the mean of ``samples`` (N, 3) [m/s^2]; the identity if that mean is zero."""
    rest = samples.mean(axis=0)
    norm = float(np.linalg.norm(rest))
    if norm == 0.0:
        return np.eye(3)
    rest = rest / norm
    axis = np.cross(rest, canonical)
    cosine = float(rest @ canonical)
    if cosine < -1.0 + 1e-9:  # opposite: half a turn about any perpendicular axis
        other = np.eye(3)[np.argmin(np.abs(rest))]
        axis = np.cross(rest, other)
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    cross = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + cross + cross @ cross / (1.0 + cosine)


class OrientationCalibrator:
    """Applies a :class:`Calibration` to a stream at ``rate_hz`` [Hz], batch by batch.

    The first ``round(seconds * rate_hz)`` samples are held back until they are all in (or
    the stream ends, :meth:`flush`); their mean sets the rotation, and from then on every
    sample passes rotated. The output does not depend on how the stream is cut.
    """

    def __init__(self, rate_hz: float, calibration: Calibration) -> None:
        canonical = np.asarray(calibration.canonical, dtype=float)
        if not (calibration.seconds > 0.0 and abs(np.linalg.norm(canonical) - 1.0) < 1e-6):
            raise ValueError(
                f"calibration: need seconds > 0 and a unit canonical direction, got {calibration}"
            )
        self._count = max(1, round(calibration.seconds * rate_hz))
        self._canonical = canonical
        self.reset()

    def reset(self) -> None:
        """Forgets the stream and its rotation."""
        self._rotation: np.ndarray | None = None
        self._times = np.empty(0)
        self._samples = np.empty((0, 3))

    def push(self, times: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Samples (N, 3) [m/s^2] at ``times`` (N,) [s] in; the rotated ones ready out."""
        if self._rotation is not None:
            return times, samples @ self._rotation.T
        self._times = np.concatenate((self._times, times))
        self._samples = np.concatenate((self._samples, samples))
        if len(self._samples) < self._count:
            return np.empty(0), np.empty((0, 3))
        return self.flush()

    def flush(self) -> tuple[np.ndarray, np.ndarray]:
        """Releases the samples held back (the rotation set from them), at the end of a
        stream shorter than the rest estimate."""
        if self._rotation is not None or not len(self._samples):
            return np.empty(0), np.empty((0, 3))
        self._rotation = rest_rotation(self._samples[: self._count], self._canonical)
        times, samples = self._times, self._samples @ self._rotation.T
        self._times, self._samples = np.empty(0), np.empty((0, 3))
        return times, samples


class GravitySplitter:
    """Turns acceleration (N, 3) [m/s^2] into features (N, 6): gravity then body acceleration.

    An order-3 median filter (over the current and two previous samples) removes spikes; a
    Chebyshev-I low-pass gives gravity, and body acceleration is the median-filtered signal less
    gravity. The first sample sets the filter at rest at its value, so a stream starts without a
    transient.

    Args:
        rate_hz: Sample rate [Hz]; the stopband edge must be below Nyquist.
        spec: Filter design (default: :class:`FilterSpec` defaults).
        design: The filter already designed for ``rate_hz`` and ``spec`` (a model file
            carries it); None: designed here (:func:`design_gravity_filter`).
    """

    def __init__(
        self, rate_hz: float, spec: FilterSpec | None = None, design: GravityFilter | None = None
    ) -> None:
        spec = spec or FilterSpec()
        design = design or design_gravity_filter(rate_hz, spec)
        design.check()
        self.rate_hz = float(rate_hz)
        self.spec = spec
        self.design = design
        # state space: cheap per sample, exact at rest
        a, b = design.a, design.b
        self._a, self._b, self._c, self._d = a.T, b, design.c, design.d
        self._rest = np.linalg.solve(np.eye(len(a)) - a, b)  # state at rest, unit input
        self.reset()

    def reset(self) -> None:
        """Forgets the stream; the next sample starts it anew."""
        self._history: np.ndarray | None = None  # the last two samples, for the median
        self._state: np.ndarray | None = None  # (3 axes, order)

    def push(self, acceleration: np.ndarray) -> np.ndarray:
        """Features (N, 6) [m/s^2] of the next N samples (N, 3) [m/s^2] of the stream."""
        if self._history is None or self._state is None:
            first = acceleration[0]
            self._history = np.repeat(first[None], 2, axis=0)
            self._state = first[:, None] * self._rest[None, :]
        padded = np.concatenate((self._history, acceleration))
        earlier, previous, current = padded[:-2], padded[1:-1], padded[2:]
        smooth = np.maximum(
            np.minimum(earlier, previous), np.minimum(np.maximum(earlier, previous), current)
        )
        gravity = np.empty_like(smooth)
        state = self._state
        for row, sample in enumerate(smooth):
            gravity[row] = state @ self._c + self._d * sample
            state = state @ self._a + sample[:, None] * self._b
        self._state = state
        self._history = padded[-2:].copy()
        return np.hstack((gravity, smooth - gravity))
