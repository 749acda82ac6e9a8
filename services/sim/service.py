"""``tandem run sim``: a robot backend (MuJoCo or kinematic) on the bus.

Publishes ``robot/joint_state`` every loop turn (about 250 per second of backend time) and
``world/objects`` at 30 Hz of backend time, consumes ``robot/joint_command`` and
``world/human_hand``, and answers ``backend/describe``. Stamps are backend time; the loop
keeps real time by default, ``--speed X`` scales it and ``--fast`` runs as fast as it can.

A joint command must carry the stamp of a joint state this process published less than
:data:`COMMAND_STAMP_WINDOW_S` ago (wall time): a command computed from an old state, from
another run of the backend, or with a made-up stamp is rejected and never applied.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections import deque

from tandem.bus import Bus
from tandem.messages import TOPICS, BackendDescription, HumanHand, JointCommand
from tandem.service import Health, Service

from .backend import Backend
from .errors import BackendError
from .pacing import Pacer
from .scene import DEFAULT_SCENE, load_scene
from .viewer import Viewer, open_viewer

__all__ = [
    "BACKEND_NAMES",
    "COMMAND_STAMP_WINDOW_S",
    "OBJECTS_PERIOD_S",
    "SimService",
    "create_backend",
]

log = logging.getLogger("tandem.sim")

BACKEND_NAMES = ("mujoco", "kinematic")
OBJECTS_PERIOD_S = 1 / 30
COMMAND_STAMP_WINDOW_S = 0.5
"""A joint command's stamp must be that of a joint state published this recently [s, wall]."""


def create_backend(name: str, scene_path: str = str(DEFAULT_SCENE)) -> Backend:
    """The backend ``name`` (``mujoco`` or ``kinematic``) over the scene file ``scene_path``.

    Raises:
        ValueError: Unknown backend; :class:`~tandem.sim.SceneError` or
            :class:`~tandem.sim.BackendError` for an unusable scene.
    """
    scene = load_scene(scene_path)
    if name == "kinematic":
        from .kinematic import KinematicBackend

        return KinematicBackend(scene)
    if name == "mujoco":
        from .mujoco_backend import MujocoBackend

        return MujocoBackend(scene)
    raise ValueError(f"unknown backend {name!r}; known: {', '.join(BACKEND_NAMES)}")


class SimService(Service):
    """The Baxter work cell as a robot backend: MuJoCo physics or plain kinematics."""

    name = "sim"
    tick_s = 0.004

    def __init__(self, bus: Bus, backend: Backend, pacer: Pacer, viewer: bool = False) -> None:
        super().__init__(bus)
        self.backend = backend
        self.pacer = pacer
        self.viewer = viewer
        if pacer.speed is None:
            self.tick_s = 0.0
        self.description: BackendDescription = backend.describe()
        self._next_objects_s = 0.0
        self._wall_start_s = time.monotonic()
        self._sim_start_s = backend.time_s
        self._viewer: Viewer | None = None
        self._published: deque[tuple[float, float]] = deque()  # (wall [s], stamp [s])
        self._recent_stamps: set[float] = set()

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--backend", choices=BACKEND_NAMES, default="mujoco")
        parser.add_argument("--scene", default=str(DEFAULT_SCENE), help="work cell file (YAML)")
        parser.add_argument("--headless", action="store_true", help="no viewer window")
        pacing = parser.add_mutually_exclusive_group()
        pacing.add_argument("--speed", type=float, default=1.0, help="backend s per wall s")
        pacing.add_argument("--fast", action="store_true", help="as fast as possible")

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace) -> SimService:
        backend = create_backend(arguments.backend, arguments.scene)
        pacer = Pacer(None if arguments.fast else arguments.speed)
        return cls(bus, backend, pacer, viewer=not arguments.headless)

    def setup(self) -> None:
        self.joint_states = self.bus.publisher(TOPICS.joint_state)
        self.objects = self.bus.publisher(TOPICS.world_objects)
        self.on(TOPICS.joint_command, self.on_command)
        self.on(TOPICS.human_hand, self.on_hand)
        self.bus.queryable(TOPICS.describe, lambda: self.description)
        if self.viewer:
            self._viewer = open_viewer(self.backend)
        self._wall_start_s = time.monotonic()
        self._sim_start_s = self.backend.time_s

    def on_command(self, command: JointCommand, key: str) -> None:
        self._forget_stamps(time.monotonic())
        if command.stamp not in self._recent_stamps:
            reason = (
                f"stamp: {command.stamp} s is not that of a joint state published in the last "
                f"{COMMAND_STAMP_WINDOW_S:g} s (now {self.backend.time_s:.3f} s); not applied"
            )
            self.bus.counters.error(key, str(self.backend.reject(reason)))
            return
        try:
            self.backend.command(command)
        except BackendError as error:
            self.bus.counters.error(key, str(error))

    def _forget_stamps(self, now: float) -> None:
        published = self._published
        while published and now - published[0][0] > COMMAND_STAMP_WINDOW_S:
            self._recent_stamps.discard(published.popleft()[1])

    def on_hand(self, action: HumanHand, key: str) -> None:
        try:
            self.backend.human_hand(action)
        except BackendError as error:
            self.bus.counters.error(key, str(error))

    def tick(self) -> None:
        self.backend.step(self.pacer.due(time.monotonic()))
        state = self.backend.joint_state()
        self.joint_states.put(state)
        if state.stamp not in self._recent_stamps:
            now = time.monotonic()
            self._published.append((now, state.stamp))
            self._recent_stamps.add(state.stamp)
            self._forget_stamps(now)
        if self.backend.time_s >= self._next_objects_s:
            self._next_objects_s = self.backend.time_s + OBJECTS_PERIOD_S
            self.objects.put(self.backend.world_objects())
        if self._viewer is not None and not self._viewer.sync():
            self.stop()

    def health(self) -> Health:
        wall_s = time.monotonic() - self._wall_start_s
        sim_s = self.backend.time_s - self._sim_start_s
        return {
            "backend": self.backend.name,
            "time_s": self.backend.time_s,
            "realtime_factor": sim_s / wall_s if wall_s > 0 else 0.0,
            "holding": self.backend.holding,
            "held_since_s": self.backend.held_since_s,
            "last_command_s": self.backend.last_command_s,
            "deadman_holds": self.backend.deadman_holds,
            "rejected_commands": self.backend.rejected_commands,
            "last_rejection": self.backend.last_rejection,
            "lag_drops": self.pacer.lag_drops,
        }
