"""``tandem run har``: wearable accelerations in, gesture events out.

Subscribes to every wearable (``wearable/*/imu``), keeps one :class:`Recogniser` per wearer
and publishes each recognised gesture on ``har/gesture``. A batch that cannot be used (time
going back, a wearer name that does not match its key, too many wearers) is counted as an
error on its key and dropped; a silence longer than the recogniser's gap restarts that
wearer's stream and is counted too. Malformed payloads (wrong shapes, NaN) are rejected by
the bus before they get here, and counted there.

Gestures are events the planner must not miss: when a planner's liveliness token appears
(a planner restarted after a crash), the gestures of the last :data:`REPLAY_S` are published
again; the planner drops those it has seen by their ``seq``.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections import deque

import numpy as np

from tandem.bus import Bus
from tandem.messages import TOPICS, Gesture, ImuBatch
from tandem.service import Health, Service

from .defaults import DEFAULT_MODELS
from .errors import StreamError
from .model import ModelSet
from .modelfile import load_models
from .recogniser import Detection, Recogniser

__all__ = ["MAX_WEARERS", "REPLAY_S", "HarService"]

MAX_WEARERS = 64
"""Wearers followed at once; batches of more are rejected."""

REPLAY_S = 120.0
"""Gestures this recent [s] are published again when a planner (re)appears."""

log = logging.getLogger("tandem.har")


class HarService(Service):
    """Recognises the gestures of every wearer from their wrist accelerations.

    Args:
        bus: The bus.
        models: The gestures to recognise.
        source: Where the models came from (for the status).
        hold_s: How long a candidate must stay the best before it is reported [s].
    """

    name = "har"

    def __init__(self, bus: Bus, models: ModelSet, source: str, hold_s: float = 0.25) -> None:
        super().__init__(bus)
        self.models = models
        self.source = source
        self.hold_s = hold_s
        self.recognisers: dict[str, Recogniser] = {}
        self.detections = 0
        self.stream_errors = 0
        self.last_detection: Gesture | None = None
        self.replayed = 0
        self._seq = 0
        self._recent: deque[tuple[float, Gesture]] = deque(maxlen=64)  # (monotonic [s], gesture)

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--models", default=str(DEFAULT_MODELS), help="model file (default: the shipped one)"
        )
        parser.add_argument(
            "--hold", type=float, default=0.25, help="wait for a better match this long [s]"
        )

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace) -> HarService:
        models = load_models(arguments.models)
        Recogniser(models, hold_s=arguments.hold)  # validates the options before serving
        log.info("models %s from %s", ", ".join(models.labels), arguments.models)
        return cls(bus, models, str(arguments.models), arguments.hold)

    def setup(self) -> None:
        self.publisher = self.bus.publisher(TOPICS.gesture)
        self.on(TOPICS.imu, self.on_imu)
        self.on_liveliness(self.on_alive)

    def on_alive(self, alive: bool, name: str) -> None:
        """A planner appeared: publishes the recent gestures again (it may have missed them
        while it was down)."""
        if name != "planner" or not alive:
            return
        now = time.monotonic()
        recent = [gesture for at, gesture in self._recent if now - at <= REPLAY_S]
        for gesture in recent:
            self.publisher.put(gesture)
        self.replayed += len(recent)
        if recent:
            log.info("a planner appeared: %d recent gestures sent again", len(recent))

    def health(self) -> Health:
        last = self.last_detection
        return {
            "models": ",".join(self.models.labels),
            "model_file": self.source,
            "wearers": float(len(self.recognisers)),
            "detections": float(self.detections),
            "stream_errors": float(self.stream_errors),
            "replayed": float(self.replayed),
            "last_detection": None
            if last is None
            else f"{last.label} by {last.wearer} at {last.t_end:.3f} s "
            f"(confidence {last.confidence:.2f})",
        }

    def on_imu(self, batch: ImuBatch, key: str) -> None:
        """One batch of one wearer: push it to the wearer's recogniser, publish what it finds."""
        wearer = self.bus.relative(key).split("/")[1]
        if batch.wearer != wearer:
            self._reject(key, f"wearer {batch.wearer!r} does not match the key's {wearer!r}")
            return
        recogniser = self.recognisers.get(wearer)
        if recogniser is None:
            if len(self.recognisers) >= MAX_WEARERS:
                self._reject(key, f"more than {MAX_WEARERS} wearers; {wearer!r} is not followed")
                return
            recogniser = self.recognisers[wearer] = Recogniser(self.models, hold_s=self.hold_s)
        if not batch.stamps:
            return
        try:
            step = recogniser.push(np.asarray(batch.stamps), np.asarray(batch.acceleration))
        except StreamError as error:
            self._reject(key, f"batch {batch.seq} of {wearer!r} dropped: {error}")
            return
        if step.gap_s is not None:
            self._reject(
                key,
                f"gap of {step.gap_s:.3f} s before batch {batch.seq} of {wearer!r}: "
                "stream restarted",
            )
        for detection in step.detections:
            self._publish(wearer, detection)

    def _publish(self, wearer: str, detection: Detection) -> None:
        # microseconds since the epoch at least: a restarted service never reuses a number
        self._seq = max(self._seq + 1, time.time_ns() // 1000)
        gesture = Gesture(
            label=detection.label,
            confidence=float(np.clip(detection.confidence, 0.0, 1.0)),
            t_start=detection.t_start,
            t_end=detection.t_end,
            wearer=wearer,
            seq=self._seq,
        )
        self._recent.append((time.monotonic(), gesture))
        self.detections += 1  # counted before it is sent: a receiver may ask for the status
        self.last_detection = gesture
        self.publisher.put(gesture)
        log.info(
            "%s: %s (confidence %.2f, %.2f-%.2f s)",
            wearer,
            gesture.label,
            gesture.confidence,
            gesture.t_start,
            gesture.t_end,
        )

    def _reject(self, key: str, reason: str) -> None:
        self.stream_errors += 1
        self.bus.counters.error(key, reason)
