"""What the person's motion gives the cell: the wrist IMU and the hand's pose, released in
real time.

Both come from the same :class:`~tandem.human.actor.Actor` at the same instants, every
``1 / RATE_HZ`` s of the wearable's clock, :data:`LAG_S` behind ``now`` (the motion until then
is planned for good, so the IMU's central differences see the motion that is published). The
IMU's samples come in batches of :data:`BATCH_SAMPLES`, as a wearable's radio sends them; the
hand's poses (a tracker's) come one by one, as soon as each is due.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from tandem.messages import HumanHand

from .actor import Actor
from .imu import RATE_HZ, WristImu

__all__ = ["BATCH_SAMPLES", "LAG_S", "RATE_HZ", "Batch", "Wearable"]

BATCH_SAMPLES = 5
"""Samples per published IMU batch."""
LAG_S = 0.03
"""How far behind ``now`` the samples are [s]."""
FORGET_S = 2.0
"""Motion kept behind the newest sample [s]."""


class Batch(NamedTuple):
    """IMU samples now due.

    Attributes:
        stamps: Sample times [s, wearable clock].
        acceleration: The IMU's specific force (N, 3) [m/s^2], sensor frame.
    """

    stamps: np.ndarray
    acceleration: np.ndarray


class Wearable:
    """A person's wrist sensor and hand, sampled from their motion.

    Args:
        actor: The person's body.
        imu: Their wrist sensor.
        started: The time [s] at which the wearable clock is 0.
        now: The time [s] it begins at (default ``started``): its first sample is the first
            of the wearable clock at or after it. In a simulated cell the wearable clock is
            the cell's (``started`` 0), so that its stamps are the cell's time.
    """

    def __init__(
        self, actor: Actor, imu: WristImu, started: float, now: float | None = None
    ) -> None:
        self.actor = actor
        self.imu = imu
        self.started = started
        begin = started if now is None else now
        self.count = max(0, int(np.ceil((begin - started) * RATE_HZ)))  # IMU samples before
        self.hand_count = self.count  # hand poses before

    def due(self, now: float) -> list[Batch]:
        """The batches (of up to :data:`BATCH_SAMPLES`) whose last sample's time has come."""
        last = self._last(now)
        batches = []
        while last - self.count + 1 >= BATCH_SAMPLES:
            batches.append(self._batch(self.count, BATCH_SAMPLES))
        if batches:
            self.actor.forget(self.started + self.count / RATE_HZ - FORGET_S)
        return batches

    def hands_due(self, now: float) -> list[HumanHand]:
        """The hand's poses whose time has come, each once."""
        last = self._last(now)
        if last < self.hand_count:
            return []
        stamps = np.arange(self.hand_count, last + 1) / RATE_HZ
        self.hand_count = last + 1
        return self._hands(stamps)

    def _last(self, now: float) -> int:
        """The index of the newest sample due at ``now`` [s]."""
        return int(np.floor((now - LAG_S - self.started) * RATE_HZ + 1e-6))

    def _batch(self, first: int, count: int) -> Batch:
        stamps = (first + np.arange(count)) / RATE_HZ
        acceleration = self.imu.measure(self.actor, self.started + stamps)
        self.count += count
        return Batch(stamps, acceleration)

    def hand(self, now: float) -> HumanHand:
        """The hand at ``now`` [s] (the motion there must be planned: ``actor.step(now)``)."""
        return self._hands(np.array([now - self.started]))[0]

    def _hands(self, stamps: np.ndarray) -> list[HumanHand]:
        """The hand at each of ``stamps`` [s, wearable clock]."""
        samples = self.actor.sample(self.started + stamps)
        body = self.actor.body
        quaternions = Rotation.from_matrix(samples.arm.rotation).as_quat()  # x, y, z, w
        hands = []
        for index, stamp in enumerate(stamps.tolist()):
            w = samples.arm.wrist[index]
            q = quaternions[index]
            e = samples.arm.elbow[index]
            hands.append(
                HumanHand(
                    stamp=float(stamp),
                    person=self.actor.person.name,
                    wrist=(
                        float(w[0]),
                        float(w[1]),
                        float(w[2]),
                        float(q[3]),
                        float(q[0]),
                        float(q[1]),
                        float(q[2]),
                    ),
                    elbow=(float(e[0]), float(e[1]), float(e[2])),
                    palm_offset=body.palm_offset,
                    hand_radius=body.hand_radius,
                    forearm_radius=body.forearm_radius,
                    grip=samples.grip[index],
                    object=samples.object[index],
                    action=samples.action[index],
                )
            )
        return hands
