"""``tandem inject``: test publishers that stand in for HAR or for a wearable."""

from __future__ import annotations

import logging
import time
from typing import Any

from tandem.bus import Bus, Publisher
from tandem.config import BusConfig
from tandem.errors import CONFIGURATION_EXIT
from tandem.messages import TOPICS, Gesture, ImuBatch
from tandem.recordings import RecordingError, read_recording
from tandem.schema import MessageError

MATCH_WAIT_S = 2.0
BATCHES_PER_SECOND = 25.0

log = logging.getLogger("tandem.inject")


def _await_subscriber(publisher: Publisher[Any], wait_s: float = MATCH_WAIT_S) -> bool:
    """Waits until some subscriber matches ``publisher``'s key; False after ``wait_s``."""
    deadline = time.monotonic() + wait_s
    while not publisher.matched():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def injected_gesture(label: str, confidence: float, wearer: str) -> Gesture:
    """A gesture event as HAR would publish it, stamped and numbered now (not validated)."""
    now = time.time()
    return Gesture(
        label=label,
        confidence=confidence,
        t_start=now,
        t_end=now,
        wearer=wearer,
        seq=time.time_ns() // 1000,
        source="inject",
    )


def inject_gesture(config: BusConfig, label: str, confidence: float, wearer: str) -> int:
    """Publishes one gesture event as HAR would; returns the exit code."""
    gesture = injected_gesture(label, confidence, wearer)
    try:
        gesture.validate()
    except MessageError as error:
        print(f"tandem inject gesture: {error}")
        return CONFIGURATION_EXIT
    with Bus("inject", config) as bus:
        publisher = bus.publisher(TOPICS.gesture)
        if not _await_subscriber(publisher):
            print(f"tandem inject gesture: nobody listens on {publisher.key}; sent anyway")
        publisher.put(gesture)
        time.sleep(0.05)  # let the sample leave before the session closes
    print(f"sent {label} (confidence {confidence}) on {publisher.key}")
    return 0


def inject_imu(
    config: BusConfig, path: str, rate_hz: float | None, wearer: str, topic: str | None = None
) -> int:
    """Streams a recording (text, MCAP or ROS 2 bag; ``topic``: which IMU topic of the
    latter two) in real time as a wearable would; returns the exit code."""
    try:
        recording = read_recording(path, topic)
    except RecordingError as error:
        print(f"tandem inject imu: {error}")
        return CONFIGURATION_EXIT
    stamps = recording.stamps
    rate = rate_hz or recording.rate_hz
    if not 1.0 <= rate <= 10_000.0:
        print(f"tandem inject imu: a rate of {rate} Hz is outside [1, 10000] Hz")
        return CONFIGURATION_EXIT
    if rate_hz is not None:
        stamps = stamps[0] + (stamps - stamps[0]) * (recording.rate_hz / rate_hz)
    batch = max(1, round(rate / BATCHES_PER_SECOND))
    with Bus("inject", config) as bus:
        publisher = bus.publisher(TOPICS.imu, wearer=wearer)
        if not _await_subscriber(publisher):
            print(f"tandem inject imu: nobody listens on {publisher.key}; streaming anyway")
        start = time.monotonic() - float(stamps[0])
        for seq, first in enumerate(range(0, len(stamps), batch)):
            last = min(first + batch, len(stamps))
            delay = start + float(stamps[last - 1]) - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            publisher.put(
                ImuBatch(
                    wearer=wearer,
                    rate_hz=rate,
                    stamps=tuple(float(t) for t in stamps[first:last]),
                    acceleration=tuple(
                        (float(x), float(y), float(z))
                        for x, y, z in recording.acceleration[first:last]
                    ),
                    seq=seq,
                )
            )
        time.sleep(0.05)
    print(f"streamed {len(stamps)} samples from {path} on {publisher.key}")
    return 0
