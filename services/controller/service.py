"""``tandem run controller``: the task-priority controller on the bus.

Zenoh callbacks only store: the newest joint state and object poses (with their wall-clock
arrival time) and the incoming commands. A control thread wakes every ``--period`` on an
absolute schedule, checks that the joint state is fresh (at most 50 ms old), runs the
:class:`~tandem.controller.commander.Commander` and the cascade, and publishes the joint
velocity command stamped with the state it was computed from. A stale state makes it
command zero velocity and fail the running actions; commands that arrive meanwhile wait for
a fresh state for up to 1 s (a backend coming back), then are rejected. A joint state or
object list whose stamp goes back while its stream is fresh is rejected (a replay or a
foreign publisher); once the stream went stale, any stamp starts a new one (a restarted
backend starts again at 0). A control step that raises is counted and fails the running
actions; the thread goes on.
"""

from __future__ import annotations

import argparse
import logging
import queue
import threading
import time
from typing import NamedTuple

import numpy as np

from tandem.bus import Bus
from tandem.messages import (
    TOPICS,
    BackendDescription,
    JointCommand,
    JointState,
    RobotCommand,
    RobotFeedback,
    WorldObjects,
)
from tandem.service import Health, Service

from .cell import Cell
from .commander import Commander, Report, Snapshot
from .daqp_solver import DaqpSolver
from .dual_arm import DualArmController
from .model import RobotModel
from .proxqp_solver import ProxqpSolver
from .reach import ReachChecker

__all__ = ["STALE_AFTER_S", "STALE_WAIT_S", "ControllerService"]

log = logging.getLogger("tandem.controller")

STALE_AFTER_S = 0.050
"""Joint state older than this [s, wall since arrival] is stale: the controller stops."""
OBJECTS_STALE_AFTER_S = 0.5
"""An object list stream is new after this long without one [s, wall] (30 Hz nominal)."""
STALE_WAIT_S = 1.0
"""A command that arrives while the joint state is stale waits this long for a fresh one [s]."""
SOLVERS = {"daqp": DaqpSolver, "proxqp": ProxqpSolver}


class _Stamped(NamedTuple):
    message: object
    arrived: float  # wall clock [s, monotonic]


class _Waiting(NamedTuple):
    command: RobotCommand
    arrived: float  # wall clock [s, monotonic]


class ControllerService(Service):
    """Moves Baxter's arms for the planner's commands, under a strict task hierarchy."""

    name = "controller"
    tick_s = 0.5

    def __init__(self, bus: Bus, solver: str = "daqp", period_s: float = 0.002) -> None:
        super().__init__(bus)
        if solver not in SOLVERS:
            raise ValueError(f"--solver {solver!r}: expected one of {', '.join(SOLVERS)}")
        if not 0.0005 <= period_s <= 0.02:
            raise ValueError(f"--period {period_s}: expected 0.0005 to 0.02 s")
        self.solver_name = solver
        self.period_s = period_s
        self.model = RobotModel()
        self._joint_state: _Stamped | None = None
        self._objects: _Stamped | None = None
        self._commands: queue.SimpleQueue[RobotCommand] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._loop, name="control", daemon=True)
        self._halt = threading.Event()
        self.commander: Commander | None = None
        self.stats = {"steps": 0, "stale_steps": 0, "overruns": 0, "qp_failures": 0}
        self._step_us: list[float] = []
        self._rate_hz = 0.0
        self._stale = True
        self._stale_reason = "no joint state yet"
        self._waiting: list[_Waiting] = []  # commands that came while the state was stale

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--solver", choices=sorted(SOLVERS), default="daqp")
        parser.add_argument(
            "--period", type=float, default=0.002, help="control period [s] (default 0.002)"
        )

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace) -> ControllerService:
        return cls(bus, arguments.solver, arguments.period)

    # --- bus ------------------------------------------------------------------------------

    def setup(self) -> None:
        self.command_publisher = self.bus.publisher(TOPICS.joint_command)
        self.feedback_publisher = self.bus.publisher(TOPICS.robot_feedback)
        self.bus.subscribe(TOPICS.joint_state, self._store_state)
        self.bus.subscribe(TOPICS.world_objects, self._store_objects)
        self.bus.subscribe(TOPICS.robot_command, lambda command, key: self._commands.put(command))
        self._thread.start()

    def run(self) -> None:
        try:
            super().run()
        finally:
            self._halt.set()
            if self._thread.is_alive():
                self._thread.join(timeout=5.0)

    def stop(self) -> None:
        self._halt.set()
        super().stop()

    def _store_state(self, state: JointState, key: str) -> None:
        now = time.monotonic()
        if self._goes_back(self._joint_state, state.stamp, now, STALE_AFTER_S, key):
            return
        self._joint_state = _Stamped(state, now)

    def _store_objects(self, objects: WorldObjects, key: str) -> None:
        now = time.monotonic()
        if self._goes_back(self._objects, objects.stamp, now, OBJECTS_STALE_AFTER_S, key):
            return
        self._objects = _Stamped(objects, now)

    def _goes_back(
        self, newest: _Stamped | None, stamp: float, now: float, fresh_s: float, key: str
    ) -> bool:
        """Whether ``stamp`` [s, backend time] is older than the newest one of a stream that
        is still fresh (arrived less than ``fresh_s`` ago); counts it as an error if so."""
        if newest is None or now - newest.arrived > fresh_s:
            return False
        last = newest.message.stamp  # type: ignore[attr-defined]
        if stamp >= last:
            return False
        self.bus.counters.error(
            key, f"stamp: {stamp} s is older than the newest one, {last} s; dropped"
        )
        return True

    def health(self) -> Health:
        steps = sorted(self._step_us[-500:])
        commander = self.commander
        running = sorted({a.command.id for a in commander.running.values()}) if commander else []
        return {
            "solver": self.solver_name,
            "backend": commander.cell.backend if commander else None,
            "rate_hz": round(self._rate_hz, 1),
            "step_us_median": steps[len(steps) // 2] if steps else None,
            "stale": self._stale,
            "stale_reason": self._stale_reason if self._stale else "",
            "waiting": float(len(self._waiting)),
            "steps": float(self.stats["steps"]),
            "stale_steps": float(self.stats["stale_steps"]),
            "overruns": float(self.stats["overruns"]),
            "qp_failures": float(self.stats["qp_failures"]),
            "running": ",".join(running),
        }

    # --- the control thread ---------------------------------------------------------------

    def _loop(self) -> None:
        description = self._describe()
        if description is None:
            return
        cell = Cell(description)
        missing = [joint for joint in self.model.joints if joint not in cell.joints]
        if missing:
            log.error("the backend does not offer joints %s; not controlling", missing)
            return
        controller = DualArmController(self.model, SOLVERS[self.solver_name](), cell.table_height)
        self.commander = Commander(controller, cell, ReachChecker(DaqpSolver(), cell.table_height))
        log.info(
            "controlling %s with %s at %.0f Hz", cell.backend, self.solver_name, 1 / self.period_s
        )
        next_wake = time.monotonic()
        window_start, window_steps = next_wake, 0
        while not self._halt.is_set():
            next_wake += self.period_s
            delay = next_wake - time.monotonic()
            if delay > 0:
                self._halt.wait(delay)
            else:
                self.stats["overruns"] += 1
                next_wake = time.monotonic()  # do not try to catch up in a burst
            started = time.perf_counter()
            try:
                self._control_step()
            except Exception as error:  # a failed step must not end the control thread
                self._on_step_failure(error)
            self._step_us.append((time.perf_counter() - started) * 1e6)
            if len(self._step_us) > 2000:
                del self._step_us[:1000]
            window_steps += 1
            now = time.monotonic()
            if now - window_start >= 1.0:
                self._rate_hz = window_steps / (now - window_start)
                window_start, window_steps = now, 0

    def _describe(self) -> BackendDescription | None:
        """Asks the backend for its description until it answers (or the service stops)."""
        waiting = False
        while not self._halt.is_set():
            for _, reply in self.bus.query(TOPICS.describe, timeout_s=1.0):
                if isinstance(reply, BackendDescription):
                    return reply
                log.warning("bad backend description: %s", reply)
            if not waiting:
                log.info("waiting for the backend's description")
                waiting = True
            self._halt.wait(0.2)  # no queryable: the query returns at once
        return None

    def _control_step(self) -> None:
        assert self.commander is not None
        commander = self.commander
        stamped = self._joint_state
        now = time.monotonic()
        commands = []
        while not self._commands.empty():
            commands.append(self._commands.get_nowait())
        if stamped is None or now - stamped.arrived > STALE_AFTER_S:
            self._on_stale(stamped, now, commands)
            return
        state: JointState = stamped.message  # type: ignore[assignment]
        q = self._positions(state)
        if q is None:
            return
        if self._stale:
            self._stale = False
            commander.hold_all()
            log.info("joint state fresh again; %d waiting commands go ahead", len(self._waiting))
            commands = [waiting.command for waiting in self._waiting] + commands
            self._waiting = []
        objects = self._objects.message.objects if self._objects else ()  # type: ignore[attr-defined]
        snapshot = Snapshot(q, state.grippers, {o.name: o for o in objects}, now)
        self._publish(commander.step(snapshot, commands), state.stamp)
        result = commander.controller.step(q, self.period_s)
        if result.failed_level is not None:
            self.stats["qp_failures"] += 1
        self.command_publisher.put(
            JointCommand(
                stamp=state.stamp,
                names=self.model.joints,
                velocities=tuple(float(v) for v in result.velocity),
                grippers=dict(commander.closure),
            )
        )
        self.stats["steps"] += 1

    def _on_stale(self, stamped: _Stamped | None, now: float, commands: list[RobotCommand]) -> None:
        """No fresh joint state: zero velocity, fail what runs; new commands wait for a fresh
        state for :data:`STALE_WAIT_S` (or their timeout, if shorter), then fail."""
        assert self.commander is not None
        self.stats["stale_steps"] += 1
        age = (
            "no joint state yet"
            if stamped is None
            else f"{(now - stamped.arrived) * 1e3:.0f} ms old"
        )
        reason = f"joint state stale ({age}; limit {STALE_AFTER_S * 1e3:.0f} ms)"
        stamp = stamped.message.stamp if stamped else 0.0  # type: ignore[attr-defined]
        reports = self.commander.fail_running(reason)
        waiting = self._waiting + [_Waiting(command, now) for command in commands]
        self._waiting = []
        for entry in waiting:
            timeout = entry.command.timeout_s
            limit = STALE_WAIT_S if timeout is None else min(STALE_WAIT_S, timeout)
            if now - entry.arrived <= limit:
                self._waiting.append(entry)
                continue
            waited = f"waited {now - entry.arrived:.1f} s"
            reports.append(Report(entry.command.id, "failed", f"rejected: {reason}, {waited}"))
        self._publish(reports, stamp)
        if not self._stale:
            log.warning("%s: commanding zero velocity", reason)
            self._stale_reason = reason
        self._stale = True
        if stamped is not None:
            self.command_publisher.put(
                JointCommand(
                    stamp=stamp,
                    names=self.model.joints,
                    velocities=(0.0,) * self.model.size,
                    grippers=dict(self.commander.closure),
                )
            )

    def _on_step_failure(self, error: Exception) -> None:
        """A control step raised: counted, the running actions fail, nothing is commanded
        (the backend's deadman holds the arms unless the next step succeeds)."""
        log.exception("control step failed")
        reason = f"control step failed: {type(error).__name__}: {error}"
        self.bus.counters.error("control", reason)
        if self.commander is not None:
            stamped = self._joint_state
            stamp = stamped.message.stamp if stamped else 0.0  # type: ignore[attr-defined]
            self._publish(self.commander.fail_running(reason), stamp)

    def _positions(self, state: JointState) -> np.ndarray | None:
        index = {name: i for i, name in enumerate(state.names)}
        try:
            return np.array([state.positions[index[joint]] for joint in self.model.joints])
        except KeyError as error:
            self.bus.counters.error(
                self.bus.key(TOPICS.joint_state), f"joint state lacks joint {error.args[0]}"
            )
            return None

    def _publish(self, reports: list[Report], stamp: float) -> None:
        for report in reports:
            log.info("command %s: %s %s", report.id, report.status, report.reason)
            self.feedback_publisher.put(
                RobotFeedback(id=report.id, status=report.status, reason=report.reason, stamp=stamp)  # type: ignore[arg-type]
            )
