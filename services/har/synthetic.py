"""A synthetic wrist accelerometer for the assembly gestures (pick up, put down, screwing).

No public wrist recordings of these gestures exist, so the demo's simulated human and the
default models use this generator. It is a kinematic model, not a recording of people:

- a motion is a list of keyframes of the wrist (position [m] and roll, pitch, yaw [rad] of
  the sensor in the world frame), joined by minimum-jerk segments;
- the accelerometer measures the specific force in the sensor frame,
  ``f = R^T (p'' + (0, 0, g))``, so gravity rotates with the wrist;
- a :class:`Person` scales speed and amplitude, mounts the sensor slightly rotated, and has
  a sensor bias and noise level; each repetition jitters timing and amplitude again.

Every motion starts and ends at the rest pose (forearm level, palm down, sensor z up), so
gestures and idle stretches join into continuous streams.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from tandem.recordings import Recording

__all__ = [
    "ASSEMBLY_GESTURES",
    "GRAVITY",
    "Idle",
    "Keyframe",
    "Motion",
    "Person",
    "PickUp",
    "PutDown",
    "Screwing",
    "Span",
    "generate",
    "generate_idle",
    "generate_stream",
    "motion",
]

GRAVITY = 9.806
"""Gravitational acceleration [m/s^2]."""

REST_S = 0.3
"""Stillness before and after a generated gesture [s]."""


class Person:
    """How one person moves and wears the sensor.

    Args:
        speed: Motion speed factor (1: nominal; 1.25: 25 % faster).
        amplitude: Scale of displacements and rotations.
        mount: Rotation of the sensor on the wrist, (roll, pitch, yaw) [rad].
        bias: Accelerometer bias per axis [m/s^2].
        noise: Accelerometer white-noise standard deviation [m/s^2].
    """

    def __init__(
        self,
        speed: float = 1.0,
        amplitude: float = 1.0,
        mount: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
        bias: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
        noise: float = 0.05,
    ) -> None:
        if not 0.25 <= speed <= 4.0:
            raise ValueError(f"speed: must be in [0.25, 4], got {speed}")
        if not 0.25 <= amplitude <= 4.0:
            raise ValueError(f"amplitude: must be in [0.25, 4], got {amplitude}")
        if not 0.0 <= noise <= 2.0:
            raise ValueError(f"noise: must be in [0, 2] m/s^2, got {noise}")
        self.speed = float(speed)
        self.amplitude = float(amplitude)
        self.mount = _array3(mount, "mount")
        self.bias = _array3(bias, "bias")
        self.noise = float(noise)

    @classmethod
    def sample(cls, seed: int) -> Person:
        """A person drawn at random: speed 0.8-1.25, amplitude 0.8-1.2, sensor mounted within
        about 6 degrees, bias about 0.15 m/s^2 per axis, noise 0.03-0.12 m/s^2."""
        rng = np.random.default_rng([seed, 1])
        return cls(
            speed=float(rng.uniform(0.8, 1.25)),
            amplitude=float(rng.uniform(0.8, 1.2)),
            mount=rng.normal(0.0, math.radians(6.0), 3),
            bias=rng.normal(0.0, 0.15, 3),
            noise=float(rng.uniform(0.03, 0.12)),
        )

    def __repr__(self) -> str:
        return (
            f"Person(speed={self.speed:.3f}, amplitude={self.amplitude:.3f}, "
            f"mount={self.mount.round(3).tolist()}, bias={self.bias.round(3).tolist()}, "
            f"noise={self.noise:.3f})"
        )


class Keyframe(NamedTuple):
    """A wrist pose to pass through.

    Attributes:
        time_s: When [s], from the start of the motion.
        position: Wrist position relative to the rest pose, (x forward, y left, z up) [m].
        angles: Sensor (roll, pitch, yaw) [rad]; roll turns about the forearm.
    """

    time_s: float
    position: tuple[float, float, float]
    angles: tuple[float, float, float]


REST = Keyframe(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


class Motion(ABC):
    """A wrist motion from rest to rest, as keyframes for one repetition."""

    label: str

    @abstractmethod
    def keyframes(self, rng: np.random.Generator) -> list[Keyframe]:
        """Keyframes at nominal speed and amplitude, the first and last at rest; ``rng`` draws
        this repetition's own variation."""


class PickUp(Motion):
    """Reach forward and down, grasp, lift the part turning the palm inwards, bring it back."""

    label = "pick_up"

    def keyframes(self, rng: np.random.Generator) -> list[Keyframe]:
        reach, turn = rng.uniform(0.9, 1.1, 2)
        return _timed(
            rng,
            [
                (0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
                (0.7, (0.30 * reach, 0.0, -0.12), (0.0, 0.5, 0.0)),  # reach down
                (0.4, (0.31 * reach, 0.0, -0.13), (0.15, 0.55, 0.0)),  # grasp
                (0.7, (0.20, 0.0, 0.18), (1.2 * turn, -0.2, 0.2)),  # lift, palm in
                (0.4, (0.18, 0.0, 0.19), (1.25 * turn, -0.2, 0.2)),  # hold the part
                (0.7, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
            ],
        )


class PutDown(Motion):
    """Carry the part up, lower it forward turning the palm down, release, withdraw."""

    label = "put_down"

    def keyframes(self, rng: np.random.Generator) -> list[Keyframe]:
        reach, turn = rng.uniform(0.9, 1.1, 2)
        return _timed(
            rng,
            [
                (0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
                (0.6, (0.10, 0.05, 0.20), (-1.0 * turn, -0.3, -0.2)),  # carry, palm out
                (0.4, (0.12, 0.05, 0.19), (-1.05 * turn, -0.3, -0.2)),  # hold the part
                (0.8, (0.32 * reach, 0.0, -0.10), (0.0, 0.6, 0.0)),  # lower onto the table
                (0.4, (0.32 * reach, 0.0, -0.11), (0.0, 0.4, 0.0)),  # release
                (0.7, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
            ],
        )


class Screwing(Motion):
    """Point the hand down at the screw, turn the wrist back and forth a few times, come
    back."""

    label = "screwing"

    def keyframes(self, rng: np.random.Generator) -> list[Keyframe]:
        turns = int(rng.integers(4, 6))
        half_period = 1.0 / (2.0 * rng.uniform(1.3, 1.8))
        swing = math.radians(rng.uniform(55.0, 70.0))
        pitch = 0.95  # the hand points down at the screw
        frames = [
            (0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
            (0.6, (0.2, 0.0, -0.05), (0.0, pitch, 0)),
        ]
        for index in range(2 * turns):
            roll = swing if index % 2 == 0 else -0.3 * swing
            frames.append((half_period, (0.2, 0.0, -0.05 - 0.003 * index), (roll, pitch, 0.0)))
        frames.append((0.3, (0.2, 0.0, -0.08), (0.0, pitch, 0.0)))
        frames.append((0.6, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
        return _timed(rng, frames)


class Idle(Motion):
    """Small, slow wandering around the rest pose (waiting, looking around, shifting)."""

    label = "idle"

    def __init__(self, duration_s: float) -> None:
        if not math.isfinite(duration_s) or duration_s <= 0.0:
            raise ValueError(f"duration_s: must be positive, got {duration_s}")
        self.duration_s = float(duration_s)

    def keyframes(self, rng: np.random.Generator) -> list[Keyframe]:
        frames = [REST]
        time_s = 0.0
        while time_s < self.duration_s - 1.5:
            time_s += float(rng.uniform(0.8, 2.0))
            frames.append(
                Keyframe(
                    time_s,
                    tuple(rng.normal(0.0, 0.02, 3)),
                    tuple(rng.normal(0.0, math.radians(6.0), 3)),
                )
            )
        frames.append(Keyframe(max(self.duration_s, time_s + 0.5), REST.position, REST.angles))
        return frames


MOTIONS: dict[str, type[Motion]] = {kind.label: kind for kind in (PickUp, PutDown, Screwing)}
ASSEMBLY_GESTURES = tuple(MOTIONS)
"""Labels of the generated assembly gestures."""


def motion(label: str) -> Motion:
    """The motion of gesture ``label``; raises ValueError naming the known ones."""
    try:
        return MOTIONS[label]()
    except KeyError:
        raise ValueError(
            f"unknown gesture {label!r}; known: {', '.join(ASSEMBLY_GESTURES)}"
        ) from None


class Span(NamedTuple):
    """Where a gesture lies in a generated stream.

    Attributes:
        label: Gesture label.
        t_start: Start of the motion [s].
        t_end: End of the motion [s].
    """

    label: str
    t_start: float
    t_end: float


def generate(
    label: str,
    rate_hz: float,
    seed: int,
    *,
    person: Person | None = None,
    start_s: float = 0.0,
    context_s: tuple[float, float] = (0.0, 0.0),
) -> Recording:
    """One repetition of gesture ``label`` sampled at ``rate_hz`` [Hz].

    The gesture has :data:`REST_S` of stillness before and after it, and idle motion of a
    random length in ``context_s`` [s] before and after that. The metadata give the label and
    the gesture's span (``t_start``, ``t_end`` [s]), so that training can use the context for
    the filters and the span for the model.

    Args:
        label: ``pick_up``, ``put_down`` or ``screwing``.
        rate_hz: Sample rate [Hz].
        seed: Draws the repetition and, without ``person``, the person.
        person: Who performs it (default: :meth:`Person.sample` of ``seed``).
        start_s: Time of the first sample [s].
        context_s: Range of the idle stretches around the gesture [s].
    """
    recording, spans = generate_stream(
        [label], rate_hz, seed, person=person, idle_s=context_s, start_s=start_s, edges=True
    )
    (span,) = spans
    recording.metadata.update(label=label, t_start=f"{span.t_start:.6f}", t_end=f"{span.t_end:.6f}")
    return recording


def generate_idle(
    duration_s: float,
    rate_hz: float,
    seed: int,
    *,
    person: Person | None = None,
    start_s: float = 0.0,
) -> Recording:
    """``duration_s`` [s] of idle wrist motion sampled at ``rate_hz`` [Hz]."""
    person = person or Person.sample(seed)
    rng = np.random.default_rng([seed, 2])
    frames = [
        frame._replace(time_s=start_s + frame.time_s) for frame in Idle(duration_s).keyframes(rng)
    ]
    stamps = start_s + np.arange(max(2, round(duration_s * rate_hz))) / rate_hz
    metadata = {"label": "idle", "seed": str(seed), "generator": "tandem.har.synthetic"}
    return _recording(stamps, frames, person, rng, metadata)


def generate_stream(
    labels: Sequence[str],
    rate_hz: float,
    seed: int,
    *,
    person: Person | None = None,
    idle_s: tuple[float, float] = (2.0, 4.0),
    start_s: float = 0.0,
    edges: bool = False,
) -> tuple[Recording, list[Span]]:
    """Gestures one after the other, with idle motion of a random length in ``idle_s`` [s]
    between them (with ``edges``, before the first and after the last too) and
    :data:`REST_S` of stillness at both ends; returns the recording and where each gesture
    lies in it."""
    if not math.isfinite(rate_hz) or not 1.0 <= rate_hz <= 10_000.0:
        raise ValueError(f"rate_hz: must be in [1, 10000] Hz, got {rate_hz}")
    low, high = idle_s
    if not 0.0 <= low <= high:
        raise ValueError(f"idle_s: need 0 <= low <= high, got {idle_s}")
    person = person or Person.sample(seed)
    rng = np.random.default_rng([seed, 3])
    frames: list[Keyframe] = []
    spans: list[Span] = []
    time_s = start_s + REST_S
    frames.append(REST._replace(time_s=start_s))

    def idle() -> None:
        nonlocal time_s
        if high > 0.0:
            pause = float(rng.uniform(low, high))
            stretch = Idle(pause).keyframes(rng) if pause >= 1.0 else [REST._replace(time_s=pause)]
            frames.extend(frame._replace(time_s=time_s + frame.time_s) for frame in stretch[1:])
            time_s += stretch[-1].time_s

    for index, label in enumerate(labels):
        if index > 0 or edges:
            idle()
        gesture = _performed(motion(label).keyframes(rng), person)
        if frames[-1].time_s < time_s:  # still until the gesture starts
            frames.append(REST._replace(time_s=time_s))
        frames.extend(frame._replace(time_s=time_s + frame.time_s) for frame in gesture[1:])
        spans.append(Span(label, time_s, time_s + gesture[-1].time_s))
        time_s += gesture[-1].time_s
    if edges and labels:
        idle()
    end_s = time_s + REST_S
    frames.append(REST._replace(time_s=end_s))
    stamps = start_s + np.arange(math.floor((end_s - start_s) * rate_hz) + 1) / rate_hz
    metadata = {"label": " ".join(labels), "seed": str(seed), "generator": "tandem.har.synthetic"}
    return _recording(stamps, frames, person, rng, metadata), spans


# --- kinematics -----------------------------------------------------------------------------


def _timed(
    rng: np.random.Generator,
    steps: list[tuple[float, tuple[float, float, float], tuple[float, float, float]]],
) -> list[Keyframe]:
    """Keyframes from (duration since the previous one [s], position, angles), each duration
    jittered by +-10 %."""
    frames: list[Keyframe] = []
    time_s = 0.0
    for duration, position, angles in steps:
        time_s += duration * float(rng.uniform(0.9, 1.1)) if frames else 0.0
        frames.append(Keyframe(time_s, position, angles))
    return frames


def _performed(frames: list[Keyframe], person: Person) -> list[Keyframe]:
    """Keyframes at the person's speed and amplitude."""
    return [
        Keyframe(
            frame.time_s / person.speed,
            tuple(person.amplitude * np.asarray(frame.position)),
            tuple(person.amplitude * np.asarray(frame.angles)),
        )
        for frame in frames
    ]


def _recording(
    stamps: np.ndarray,
    frames: list[Keyframe],
    person: Person,
    rng: np.random.Generator,
    metadata: dict[str, str],
) -> Recording:
    times = np.array([frame.time_s for frame in frames])
    positions = np.array([frame.position for frame in frames])
    angles = np.array([frame.angles for frame in frames])
    _, acceleration = _minimum_jerk(times, positions, stamps, derivative=2)
    orientation, _ = _minimum_jerk(times, angles, stamps, derivative=0)
    rotation = _rotations(orientation) @ _rotations(person.mount[None])[0]
    specific_force = acceleration + np.array([0.0, 0.0, GRAVITY])
    measured = np.einsum("nji,nj->ni", rotation, specific_force)  # R^T f
    measured += person.bias + rng.normal(0.0, person.noise, measured.shape)
    metadata = {**metadata, "rate_hz": f"{(len(stamps) - 1) / (stamps[-1] - stamps[0]):g}"}
    return Recording(stamps, measured, metadata)


def _minimum_jerk(
    times: np.ndarray, values: np.ndarray, at: np.ndarray, derivative: int
) -> tuple[np.ndarray, np.ndarray]:
    """Values and their ``derivative``-th time derivative at ``at`` along minimum-jerk
    segments through (``times``, ``values``); constant outside."""
    segment = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2)
    start, end = times[segment], times[segment + 1]
    length = np.maximum(end - start, 1e-9)
    s = np.clip((at - start) / length, 0.0, 1.0)[:, None]
    inside = ((at >= times[0]) & (at <= times[-1]))[:, None]
    step = values[segment + 1] - values[segment]
    value = values[segment] + step * (10 * s**3 - 15 * s**4 + 6 * s**5)
    if derivative == 0:
        return value, value
    second = step * (60 * s - 180 * s**2 + 120 * s**3) / length[:, None] ** 2
    return value, np.where(inside, second, 0.0)


def _rotations(angles: np.ndarray) -> np.ndarray:
    """Rotation matrices Rz(yaw) Ry(pitch) Rx(roll), shape (N, 3, 3), sensor to world."""
    roll, pitch, yaw = angles[:, 0], angles[:, 1], angles[:, 2]
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    rotation = np.empty((len(angles), 3, 3))
    rotation[:, 0, 0] = cy * cp
    rotation[:, 0, 1] = cy * sp * sr - sy * cr
    rotation[:, 0, 2] = cy * sp * cr + sy * sr
    rotation[:, 1, 0] = sy * cp
    rotation[:, 1, 1] = sy * sp * sr + cy * cr
    rotation[:, 1, 2] = sy * sp * cr - cy * sr
    rotation[:, 2, 0] = -sp
    rotation[:, 2, 1] = cp * sr
    rotation[:, 2, 2] = cp * cr
    return rotation


def _array3(values: Sequence[float] | np.ndarray, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: expected three finite numbers, got {values!r}")
    return array
