"""``tandem run sim``: a robot backend (MuJoCo or kinematic) on the bus.

An adapter over one :class:`~.backend_loop.BackendLoop`: every tick (about 250 per second of
backend time) it turns the loop with the monotonic time and publishes the
``robot/joint_state`` and, at 30 Hz of backend time, the ``world/objects`` it returns;
``robot/joint_command`` and ``world/human_hand`` go to the loop, and what it rejects is
counted as an error on the key; ``backend/describe`` is answered. Stamps are backend time;
the loop keeps real time by default, ``--speed X`` scales it and ``--fast`` runs as fast as
it can. The rule on command stamps is the loop's.

With ``--sim-time`` the backend is the cell's clock: it steps ``--step`` at a time, publishes
``cell/clock`` (:data:`CLOCK_PERIOD_S`), and moves on only when the
:class:`~.lockstep.Lockstep` allows it (the controller has answered the state
``--command-delay`` steps back, the person has caught up), at most ``--speed`` times real time
(default: as fast as the slowest service allows). A joint command then acts
``--command-delay`` steps after the state it answers (:mod:`.command_delay`), and the rule on
command stamps counts cell time.
"""

from __future__ import annotations

import argparse
import time

from tandem.bus import Bus
from tandem.clock import RESOLUTION_S, Clock
from tandem.messages import (
    TOPICS,
    BackendDescription,
    ClockTick,
    HumanHand,
    JointCommand,
    JointState,
    WorldObjects,
)
from tandem.service import Health, Service
from tandem.services import BACKENDS

from .backend_loop import BackendLoop
from .backends import create_backend
from .command_delay import CommandDelay
from .lockstep import CONTROLLER, PARTICIPANTS, PERSON, Lockstep
from .pacing import Pacer
from .scene import DEFAULT_SCENE
from .viewer import Viewer, open_viewer

__all__ = ["CLOCK_PERIOD_S", "SimService"]

CLOCK_PERIOD_S = 0.01
"""``cell/clock`` is published this often [s, cell time] (and with every held turn)."""
HELD_REPUBLISH_S = 0.05
"""While the clock is held, the joint state and the clock go out again this often [s, wall]."""


class SimService(Service):
    """The Baxter work cell as a robot backend: MuJoCo physics or plain kinematics."""

    name = "sim"
    tick_s = 0.004
    follows_cell_clock = False

    def __init__(
        self,
        bus: Bus,
        loop: BackendLoop,
        viewer: bool = False,
        lockstep: Lockstep | None = None,
        speed: float | None = None,
        clock: Clock | None = None,
    ) -> None:
        super().__init__(bus, clock)
        self.loop = loop
        self.viewer = viewer
        self.lockstep = lockstep
        if loop.pacer.speed is None:
            self.tick_s = 0.0
        self._speed = speed
        self._paced_from = (time.monotonic(), loop.backend.time_s)  # (wall [s], cell [s])
        self._next_clock_s = 0.0
        self._last_publish_wall = 0.0
        self.description: BackendDescription = loop.backend.describe()
        self._viewer: Viewer | None = None
        self.delayed = CommandDelay(0.0 if lockstep is None else lockstep.command_delay_s)

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--backend", choices=BACKENDS, default="mujoco")
        parser.add_argument(
            "--scene",
            default=str(DEFAULT_SCENE),
            help="work cell: a shipped scene's name or a file",
        )
        parser.add_argument("--headless", action="store_true", help="no viewer window")
        pacing = parser.add_mutually_exclusive_group()
        pacing.add_argument(
            "--speed",
            type=float,
            default=None,
            help="backend s per wall s (default 1; with --sim-time: as fast as allowed)",
        )
        pacing.add_argument("--fast", action="store_true", help="as fast as possible")
        parser.add_argument(
            "--step",
            type=float,
            default=0.004,
            help="with --sim-time: backend time per step [s] (default 0.004)",
        )
        parser.add_argument(
            "--command-delay",
            type=int,
            default=1,
            help="with --sim-time: a joint command acts this many steps after the state it "
            "answers (default 1: the backend steps while the controller computes; 0: in turn)",
        )
        parser.add_argument(
            "--await",
            dest="awaited",
            default="",
            help="with --sim-time: hold the clock at 0 until these are heard "
            f"({','.join(PARTICIPANTS)})",
        )

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace, clock: Clock) -> SimService:
        backend = create_backend(arguments.backend, arguments.scene)
        if arguments.sim_time:
            awaited = tuple(name for name in arguments.awaited.split(",") if name)
            if arguments.command_delay < 0:
                raise ValueError(f"--command-delay {arguments.command_delay}: expected >= 0")
            delay_s = arguments.command_delay * arguments.step
            lockstep = Lockstep(arguments.step, awaited, command_delay_s=delay_s)
            loop = BackendLoop(backend, Pacer(None, step_s=arguments.step), time.monotonic())
            speed = None if arguments.fast else arguments.speed
            return cls(bus, loop, not arguments.headless, lockstep, speed, clock)
        pacer = Pacer(None if arguments.fast else (arguments.speed or 1.0))
        loop = BackendLoop(backend, pacer, time.monotonic())
        return cls(bus, loop, viewer=not arguments.headless, clock=clock)

    def setup(self) -> None:
        self.joint_states = self.bus.publisher(TOPICS.joint_state)
        self.objects = self.bus.publisher(TOPICS.world_objects)
        self.cell_clock = self.bus.publisher(TOPICS.clock)
        self.on(TOPICS.joint_command, self.on_command)
        self.on(TOPICS.human_hand, self.on_hand)
        self.bus.queryable(TOPICS.describe, lambda: self.description)
        if self.viewer:
            self._viewer = open_viewer(self.loop.backend)
        self.loop.start(time.monotonic())

    def on_command(self, command: JointCommand, key: str) -> None:
        if self.lockstep is None:
            rejection = self.loop.on_command(command, time.monotonic())
            if rejection is not None:
                self.bus.counters.error(key, rejection)
            return
        checked = self.loop.check(command, self.loop.backend.time_s)  # stamps in cell time
        if isinstance(checked, str):
            self.bus.counters.error(key, checked)
            return
        self.delayed.add(command.stamp, checked)
        self.lockstep.heard(CONTROLLER, command.stamp, time.monotonic())
        self._step_cell()

    def on_hand(self, action: HumanHand, key: str) -> None:
        rejection = self.loop.on_hand(action)
        if rejection is not None:
            self.bus.counters.error(key, rejection)
        elif self.lockstep is not None:
            self.lockstep.heard(PERSON, action.stamp, time.monotonic())
            self._step_cell()

    def tick(self) -> None:
        if self.lockstep is not None:
            self._step_cell()
            return
        turn = self.loop.turn(time.monotonic())
        self._publish_state(turn.joint_state, turn.objects)
        self._sync_viewer()

    def health(self) -> Health:
        health = self.loop.health(time.monotonic())
        if self.lockstep is not None:
            health |= self.lockstep.health()
        return health

    def _step_cell(self) -> None:
        """One step of a simulated cell, when the lockstep and the pace allow it; while the
        clock is held, the state and the clock go out again now and then. It sets when the
        loop looks again (at once after a step)."""
        assert self.lockstep is not None
        backend = self.loop.backend
        wall = time.monotonic()
        if self.lockstep.waiting_for(backend.time_s, wall) is not None:
            self._paced_from = (wall, backend.time_s)  # a hold is not made up for later
            self.tick_s = HELD_REPUBLISH_S
            if wall - self._last_publish_wall >= HELD_REPUBLISH_S:
                state = backend.joint_state()
                self.loop.stamps.add(state.stamp, state.stamp)  # a command may answer it
                self._publish_state(state, None, clock=True)
            return
        if self._speed is not None:  # no faster than --speed
            since_wall, since_time = self._paced_from
            due = since_wall + (backend.time_s + self.lockstep.step_s - since_time) / self._speed
            if wall < due:
                self.tick_s = due - wall
                return
        self.tick_s = 0.0
        command = self.delayed.due(backend.time_s)
        if command is not None:
            backend.apply(command)
        turn = self.loop.turn(backend.time_s)
        due_clock = backend.time_s >= self._next_clock_s - RESOLUTION_S
        if due_clock:
            self._next_clock_s = backend.time_s + CLOCK_PERIOD_S
        self._publish_state(turn.joint_state, turn.objects, clock=due_clock)
        self._sync_viewer()

    def _publish_state(
        self, state: JointState, objects: WorldObjects | None, clock: bool = False
    ) -> None:
        """Publishes the joint state, the objects when given, and the cell's clock (at the
        state's stamp) when asked."""
        self.joint_states.put(state)
        if objects is not None:
            self.objects.put(objects)
        if clock:
            self._last_publish_wall = time.monotonic()
            self.cell_clock.put(ClockTick(time_s=state.stamp))

    def _sync_viewer(self) -> None:
        if self._viewer is not None and not self._viewer.sync():
            self.stop()
