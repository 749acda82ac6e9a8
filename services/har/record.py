"""Recording a wearable's stream from the bus to a native recording file."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from tandem.bus import Bus
from tandem.config import BusConfig
from tandem.messages import TOPICS, ImuBatch
from tandem.recordings import Recording, write_native

__all__ = ["ImuRecorder", "record"]


class ImuRecorder:
    """Collects the batches of one wearer, dropping any that goes back in time."""

    def __init__(self, wearer: str) -> None:
        self.wearer = wearer
        self.dropped = 0
        self._stamps: list[float] = []
        self._rows: list[tuple[float, float, float]] = []
        self._rates: list[float] = []
        self._lock = threading.Lock()

    def add(self, batch: ImuBatch, key: str = "") -> None:
        """Appends a batch (a bus handler: safe from Zenoh's threads)."""
        with self._lock:
            if not batch.stamps or (self._stamps and batch.stamps[0] <= self._stamps[-1]):
                self.dropped += 1
                return
            self._stamps.extend(batch.stamps)
            self._rows.extend(batch.acceleration)
            self._rates.append(batch.rate_hz)

    @property
    def samples(self) -> int:
        """Samples collected so far."""
        with self._lock:
            return len(self._stamps)

    def recording(self) -> Recording:
        """What was collected, with the wearer and the nominal rate as metadata."""
        with self._lock:
            metadata = {"wearer": self.wearer, "source": "tandem har record"}
            if self._rates:
                metadata["rate_hz"] = f"{float(np.median(self._rates)):g}"
            return Recording(
                np.array(self._stamps, dtype=float),
                np.array(self._rows, dtype=float).reshape(-1, 3),
                metadata,
            )


def record(
    config: BusConfig,
    wearer: str,
    out: str | Path,
    duration_s: float | None = None,
    stop: threading.Event | None = None,
) -> Recording:
    """Records ``wearer``'s stream until ``duration_s`` [s] pass or ``stop`` is set, then
    writes it to ``out`` (native format) and returns it; raises ValueError when nothing came."""
    recorder = ImuRecorder(wearer)
    stop = stop or threading.Event()
    with Bus("har-record", config) as bus:
        bus.subscribe(TOPICS.imu, recorder.add, wearer=wearer)
        deadline = None if duration_s is None else time.monotonic() + duration_s
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            stop.wait(0.05)
    recording = recorder.recording()
    if not len(recording.stamps):
        raise ValueError(f"no sample from wearer {wearer!r}; {out} not written")
    write_native(out, recording)
    return recording
