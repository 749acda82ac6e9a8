"""``tandem run recorder``: films a run from the bus into a GIF, without touching it.

The recorder keeps a MuJoCo model of the cell of its own, poses it from the latest
``robot/joint_state``, ``world/objects`` and ``world/human_hand`` (the person's hand and
forearm, once one came) at a fixed rate of wall time, and renders it
offscreen; the running backend, whichever it is, never waits for a picture. The file is
written when the recorder stops (SIGINT/SIGTERM).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from tandem.bus import Bus
from tandem.clock import Clock
from tandem.messages import TOPICS, HumanHand, JointState, WorldObjects
from tandem.service import Health, Service

from .errors import BackendError
from .mujoco_backend import MujocoBackend
from .render import GifRecorder, Snapshotter
from .scene import DEFAULT_SCENE, load_scene

log = logging.getLogger("tandem.sim.recorder")


class RecorderService(Service):
    """Renders the cell as the bus reports it, ``fps`` times a second, into a GIF."""

    name = "recorder"

    def __init__(
        self, bus: Bus, mirror: MujocoBackend, output: Path, fps: float, clock: Clock | None = None
    ) -> None:
        super().__init__(bus, clock)
        self.tick_s = 1.0 / fps
        self.mirror = mirror
        self.snapshotter = Snapshotter(mirror, width=480, height=360)
        self.gif = GifRecorder(output, fps=fps)
        self.frames = 0
        self.state: JointState | None = None
        self.objects: WorldObjects | None = None
        self.hand: HumanHand | None = None

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--out", required=True, help="GIF file to write")
        parser.add_argument(
            "--fps", type=float, default=4.0, help="frames per second (of the cell's time)"
        )
        parser.add_argument(
            "--scene",
            default=str(DEFAULT_SCENE),
            help="work cell: a shipped scene's name or a file",
        )

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace, clock: Clock) -> RecorderService:
        if not 0.1 <= arguments.fps <= 30.0:
            raise ValueError(f"--fps {arguments.fps}: must be in [0.1, 30]")
        mirror = MujocoBackend(load_scene(arguments.scene))
        return cls(bus, mirror, Path(arguments.out), arguments.fps, clock)

    def setup(self) -> None:
        self.on(TOPICS.joint_state, self.on_state)
        self.on(TOPICS.world_objects, self.on_objects)
        self.on(TOPICS.human_hand, self.on_hand)

    def on_state(self, state: JointState, key: str) -> None:
        self.state = state

    def on_objects(self, objects: WorldObjects, key: str) -> None:
        self.objects = objects

    def on_hand(self, hand: HumanHand, key: str) -> None:
        try:
            self.mirror.hand.check(hand)
        except BackendError as error:
            self.bus.counters.error(key, str(error))
            return
        self.hand = hand

    def tick(self) -> None:
        if self.state is None or self.objects is None:
            return
        self.mirror.show(self.state, self.objects, self.hand)
        self.gif.add(self.snapshotter.frame())
        self.frames += 1

    def health(self) -> Health:
        return {"frames": float(self.frames), "output": str(self.gif.path)}

    def run(self) -> None:
        """Serves until stopped, then writes the GIF."""
        try:
            super().run()
        finally:
            if self.frames:
                log.info("wrote %d frames to %s", self.frames, self.gif.write())
            self.snapshotter.close()
