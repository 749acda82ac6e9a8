"""A minimal service for the bus tests: echoes every gesture label back as a suggestion."""

from __future__ import annotations

import argparse
import sys

from tandem.bus import Bus
from tandem.clock import Clock
from tandem.messages import TOPICS, Gesture, NextAction, Suggestion
from tandem.service import Health, Service, run_service


class EchoService(Service):
    """Republishes each gesture's label as a suggestion, counting what it saw."""

    name = "echo"
    started_as = "first"

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--started-as", default="first", help="reported in the health")

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace, clock: Clock) -> EchoService:
        service = cls(bus, clock)
        service.started_as = arguments.started_as
        return service

    def setup(self) -> None:
        self.seen = 0
        self.suggestions = self.bus.publisher(TOPICS.suggestion)
        self.on(TOPICS.gesture, self.on_gesture)

    def on_gesture(self, gesture: Gesture, key: str) -> None:
        self.seen += 1
        self.suggestions.put(
            Suggestion(
                seq=self.seen,
                actions=(NextAction(agent="echo", action=gesture.label, hyperarc=""),),
                text=gesture.label,
            )
        )

    def health(self) -> Health:
        return {"seen": float(self.seen), "started_as": self.started_as}


if __name__ == "__main__":
    sys.exit(run_service(EchoService, sys.argv[1:]))
