"""``tandem run har``: wearable accelerations in, gesture events out.

An adapter: every wearable's batches (``wearable/*/imu``) and the liveliness of the other
processes go to one :class:`~.source.GestureSource`, with the cell's time; the gestures
it returns are published on ``har/gesture``, and the rejection it returns is counted as an
error on the batch's key. The rules (wearers, rejections, numbering, gestures sent again to
a planner that appears) are described there. Malformed payloads (wrong shapes, NaN) are
rejected by the bus before they get here, and counted there.
"""

from __future__ import annotations

import argparse
import logging
import time

from tandem.bus import Bus
from tandem.clock import Clock
from tandem.messages import TOPICS, Gesture, ImuBatch
from tandem.service import Health, Service

from .modelfile import DEFAULT_MODELS, load_models
from .source import GestureSource

__all__ = ["HarService"]

log = logging.getLogger("tandem.har")


class HarService(Service):
    """Recognises the gestures of every wearer from their wrist accelerations.

    Args:
        bus: The bus.
        gesture_source: What recognises and numbers the gestures.
        model_file: Where its models came from (for the status).
    """

    name = "har"

    def __init__(
        self,
        bus: Bus,
        gesture_source: GestureSource,
        model_file: str,
        clock: Clock | None = None,
    ) -> None:
        super().__init__(bus, clock)
        self.gesture_source = gesture_source
        self.model_file = model_file

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--models", default=str(DEFAULT_MODELS), help="model file (default: the shipped one)"
        )
        parser.add_argument(
            "--hold", type=float, default=0.25, help="wait for a better match this long [s]"
        )

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace, clock: Clock) -> HarService:
        models = load_models(arguments.models)
        # microseconds since the epoch: a restarted service's gestures follow its predecessor's
        gesture_source = GestureSource(models, arguments.hold, first_seq=time.time_ns() // 1000)
        log.info("models %s from %s", ", ".join(models.labels), arguments.models)
        return cls(bus, gesture_source, str(arguments.models), clock)

    def setup(self) -> None:
        self.publisher = self.bus.publisher(TOPICS.gesture)
        self.on(TOPICS.imu, self.on_imu)
        self.on_liveliness(self.on_alive)

    def on_alive(self, alive: bool, name: str) -> None:
        self._publish(self.gesture_source.on_alive(name, alive, self.clock.now()))

    def on_imu(self, batch: ImuBatch, key: str) -> None:
        wearer = self.bus.relative(key).split("/")[1]
        gestures, rejection = self.gesture_source.on_batch(batch, wearer, self.clock.now())
        if rejection is not None:
            self.bus.counters.error(key, rejection)
        self._publish(gestures)

    def health(self) -> Health:
        return {"model_file": self.model_file, **self.gesture_source.health()}

    def _publish(self, gestures: tuple[Gesture, ...]) -> None:
        for gesture in gestures:
            self.publisher.put(gesture)
