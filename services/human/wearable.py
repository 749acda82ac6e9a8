"""The wrist sensor of the simulated person: synthetic acceleration released in real time.

Each action is streamed as synthetic acceleration of its gesture (the HAR generator,
:mod:`tandem.har.synthetic`), so it reaches the planner only through recognition, as a real
person's would.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from tandem.har.synthetic import Person, generate, generate_idle
from tandem.recordings import Recording

__all__ = ["BATCH_SAMPLES", "RATE_HZ", "Wearable"]

RATE_HZ = 50.0
"""Sampling rate of the wearable [Hz]."""
BATCH_SAMPLES = 5
"""Samples per published batch."""


class Wearable:
    """The wrist sensor's sample stream: queued chunks of motion, released in real time.

    Between actions the person idles, so the stream never stops, as a worn sensor's would.
    Every chunk starts and ends in the rest pose, so chunks join without jumps.

    Args:
        seed: Seed of the wearer's body and style (:meth:`Person.sample`).
        started: Monotonic time at which the wearable clock is 0 [s].
    """

    def __init__(self, seed: int, started: float) -> None:
        self.person = Person.sample(seed)
        self.seed = seed
        self.started = started
        self.clock = 0.0  # time of the next sample to queue [s, wearable clock]
        self.stamps = np.empty(0)
        self.acceleration = np.empty((0, 3))
        self.gesture_until = -1.0

    def queue_gesture(self, label: str, seed: int) -> None:
        """Queues one performance of gesture ``label`` after what is queued."""
        self._queue(generate(label, RATE_HZ, seed, person=self.person, start_s=self.clock))
        self.gesture_until = self.clock

    def queue_idle(self, duration_s: float, seed: int) -> None:
        """Queues ``duration_s`` [s] of idling after what is queued."""
        self._queue(
            generate_idle(duration_s, RATE_HZ, seed, person=self.person, start_s=self.clock)
        )

    @property
    def performing(self) -> bool:
        """Whether samples of a gesture are still to be sent."""
        return len(self.stamps) > 0 and self.stamps[0] < self.gesture_until

    @property
    def queued_s(self) -> float:
        """How much motion is queued [s]."""
        return self.clock - (float(self.stamps[0]) if len(self.stamps) else self.clock)

    def due(self, now: float) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """(stamps [s], accelerations [m/s²]) batches whose last sample time has come."""
        while len(self.stamps) >= 1:
            count = min(BATCH_SAMPLES, len(self.stamps))
            if self.started + self.stamps[count - 1] > now:
                return
            yield self.stamps[:count], self.acceleration[:count]
            self.stamps = self.stamps[count:]
            self.acceleration = self.acceleration[count:]

    def _queue(self, recording: Recording) -> None:
        self.stamps = np.concatenate([self.stamps, recording.stamps])
        self.acceleration = np.concatenate([self.acceleration, recording.acceleration])
        self.clock = float(recording.stamps[-1]) + 1.0 / RATE_HZ
