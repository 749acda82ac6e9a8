"""A recording cut into the IMU batches a wearable sends."""

from __future__ import annotations

from tandem.messages import ImuBatch
from tandem.recordings import Recording


def batches(
    wearer: str, recording: Recording, size: int = 10, first_seq: int = 0
) -> list[ImuBatch]:
    """``recording`` as batches of ``size`` samples of ``wearer``, numbered from ``first_seq``."""
    return [
        ImuBatch(
            wearer=wearer,
            rate_hz=50.0,
            stamps=tuple(float(t) for t in recording.stamps[start : start + size]),
            acceleration=tuple(
                tuple(float(v) for v in row) for row in recording.acceleration[start : start + size]
            ),
            seq=first_seq + index,
        )
        for index, start in enumerate(range(0, len(recording.stamps), size))
    ]
