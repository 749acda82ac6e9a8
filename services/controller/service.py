"""``tandem run controller``: the task-priority controller on the bus.

Zenoh callbacks only store: the newest joint state, object list and hand pose (with their
arrival time on the monotonic clock, stamps that go back dropped and counted) and the incoming
commands.
A control thread waits for the backend's description, then wakes every ``--period`` on an
absolute schedule, runs one :class:`~tandem.controller.loop.ControlLoop` step on what was
stored, and publishes the feedback and the joint command it returns. The staleness rules
are the loop's (docs/controller.md).

Its clock is the wall clock, or with ``--sim-time`` the backend's time as the joint states'
stamps carry it (a :class:`~tandem.clock.SimClock` advanced by each joint state before it is
stored): a control step then runs on the state of its own time, and the backend, which waits
for the command computed from each state, steps in lockstep with it.
"""

from __future__ import annotations

import argparse
import logging
import queue
import threading
import time

from tandem.bus import Bus, NoReply
from tandem.clock import Clock, ClockError, SimClock
from tandem.messages import (
    TOPICS,
    BackendDescription,
    HumanHand,
    JointState,
    RobotCommand,
    RobotFeedback,
    WorldObjects,
)
from tandem.service import Health, Service

from .cell import Cell
from .daqp_solver import DaqpSolver
from .errors import CellError, ControllerError
from .loop import (
    HAND_STALE_AFTER_S,
    NO_JOINT_STATE,
    OBJECTS_STALE_AFTER_S,
    STALE_AFTER_S,
    ControlLoop,
    ControlStats,
    ControlStep,
    StampedStream,
)
from .model import RobotModel
from .proxqp_solver import ProxqpSolver
from .reach_worker import ProcessReach
from .solver import QPSolver

__all__ = ["DEFAULT_PERIOD_S", "ControllerService"]

log = logging.getLogger("tandem.controller")

SOLVERS: dict[str, type[QPSolver]] = {"daqp": DaqpSolver, "proxqp": ProxqpSolver}
REACH_READY_WAIT_S = 30.0
"""How long the control thread waits, before its first step, for the reach worker to come up
(under ``--sim-time`` the cell's time would run on meanwhile, and the first commands' checks
with it) [s]."""
DEFAULT_PERIOD_S = 0.002
"""The control period when none is given [s] (500 Hz)."""
PERIOD_WINDOW = 1000
"""The control periods the health's ``period_us_median`` and ``period_us_p99`` are over (the
latest: 2 s at 500 Hz)."""


class ControllerService(Service):
    """Moves Baxter's arms for the planner's commands, under a strict task hierarchy."""

    name = "controller"
    tick_s = 0.5
    follows_cell_clock = False  # under --sim-time, the joint states' stamps are its clock

    def __init__(
        self,
        bus: Bus,
        solver: str = "daqp",
        period_s: float = DEFAULT_PERIOD_S,
        require_person: bool = False,
        clock: Clock | None = None,
    ) -> None:
        super().__init__(bus, clock)
        if solver not in SOLVERS:
            raise ControllerError(f"--solver {solver!r}: expected one of {', '.join(SOLVERS)}")
        if not 0.0005 <= period_s <= 0.02:
            raise ControllerError(f"--period {period_s}: expected 0.0005 to 0.02 s")
        self.solver_name = solver
        self.period_s = period_s
        self.require_person = require_person
        self.model = RobotModel()
        self.joint_states = StampedStream[JointState](STALE_AFTER_S)
        self.world_objects = StampedStream[WorldObjects](OBJECTS_STALE_AFTER_S)
        self.human_hands = StampedStream[HumanHand](HAND_STALE_AFTER_S)
        self._commands: queue.SimpleQueue[RobotCommand] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run_loop, name="control", daemon=True)
        self._halt = threading.Event()
        self.loop: ControlLoop | None = None
        self.overruns = 0
        self._step_us: list[float] = []
        self._period_us: list[float] = []  # wall time from one step's start to the next's
        self._rate_hz = 0.0

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--solver", choices=sorted(SOLVERS), default="daqp")
        parser.add_argument(
            "--period",
            type=float,
            default=DEFAULT_PERIOD_S,
            help=f"control period [s] (default {DEFAULT_PERIOD_S:g})",
        )
        parser.add_argument(
            "--require-person",
            action="store_true",
            help="stop the robot until the person's pose comes on world/human_hand"
            " (default: a cell without one is fenced)",
        )

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace, clock: Clock) -> ControllerService:
        if arguments.sim_time:
            clock = SimClock()
        return cls(bus, arguments.solver, arguments.period, arguments.require_person, clock)

    # --- bus ------------------------------------------------------------------------------

    def setup(self) -> None:
        self.command_publisher = self.bus.publisher(TOPICS.joint_command)
        self.feedback_publisher = self.bus.publisher(TOPICS.robot_feedback)
        clock = self.clock
        self.bus.subscribe(TOPICS.joint_state, self._on_joint_state)
        self.bus.subscribe(
            TOPICS.world_objects,
            lambda objects, key: self._count(key, self.world_objects.offer(objects, clock.now())),
        )
        self.bus.subscribe(
            TOPICS.human_hand,
            lambda hand, key: self._count(key, self.human_hands.offer(hand, clock.now())),
        )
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

    def _on_joint_state(self, state: JointState, key: str) -> None:
        """Stores the newest joint state; under ``--sim-time`` its stamp is the time first."""
        if isinstance(self.clock, SimClock):
            try:
                self.clock.advance(state.stamp)
            except ClockError as error:
                self._count(key, str(error))
                return
        self._count(key, self.joint_states.offer(state, self.clock.now()))

    def _count(self, key: str, dropped: str | None) -> None:
        """Counts a message of ``key`` that was dropped, and why."""
        if dropped is not None:
            self.bus.counters.error(key, dropped)

    def health(self) -> Health:
        steps = sorted(self._step_us[-500:])
        periods = sorted(self._period_us[-PERIOD_WINDOW:])
        loop = self.loop
        stats = loop.stats if loop is not None else ControlStats()
        stale = loop.stale if loop is not None else True
        hand = self.human_hands.newest
        return {
            "solver": self.solver_name,
            "backend": loop.cell.backend if loop is not None else None,
            "rate_hz": round(self._rate_hz, 1),
            "step_us_median": steps[len(steps) // 2] if steps else None,
            "period_us_median": periods[len(periods) // 2] if periods else None,
            "period_us_p99": periods[int(0.99 * (len(periods) - 1))] if periods else None,
            "stale": stale,
            "stale_reason": (loop.stale_reason if loop is not None else NO_JOINT_STATE)
            if stale
            else "",
            "waiting": float(loop.waiting if loop is not None else 0),
            "steps": float(stats.steps),
            "stale_steps": float(stats.stale_steps),
            "overruns": float(self.overruns),
            "qp_failures": float(stats.qp_failures),
            "running": ",".join(loop.running() if loop is not None else []),
            "reach_pending": ",".join(loop.commander.pending if loop is not None else []),
            "hand_age_s": None if hand is None else round(self.clock.now() - hand.arrived, 3),
            "protective_stop": loop.controller.halted if loop is not None else "",
            "protective_stops": float(stats.protective_stops),
            "separation_m": loop.separation() if loop is not None else None,
        }

    # --- the control thread ---------------------------------------------------------------

    def _run_loop(self) -> None:
        reach = ProcessReach()  # the reach checks, off this thread; it starts up meanwhile
        try:
            description = self._describe()
            deadline = time.monotonic() + REACH_READY_WAIT_S
            while not reach.wait_ready(0.2) and not self._halt.is_set():
                if time.monotonic() > deadline:  # commands wait for it (or time out)
                    log.warning("the reach worker is not ready after %.0f s", REACH_READY_WAIT_S)
                    break
            if description is not None and not self._halt.is_set():
                self._start_control(description, reach)
        finally:
            reach.close()

    def _start_control(self, description: BackendDescription, reach: ProcessReach) -> None:
        """Builds the control loop for the backend of ``description`` and runs it."""
        try:
            cell = Cell(description)
            loop = ControlLoop(
                cell,
                SOLVERS[self.solver_name](),
                self.period_s,
                self.model,
                self.require_person,
                reach,
            )
        except CellError as error:
            log.error("%s; not controlling", error)
            return
        self.loop = loop
        self._control(loop)

    def _control(self, loop: ControlLoop) -> None:
        """Steps ``loop`` every period until the service stops."""
        cell = loop.cell
        log.info(
            "controlling %s with %s at %.0f Hz", cell.backend, self.solver_name, 1 / self.period_s
        )
        clock = self.clock
        if isinstance(clock, SimClock) and not clock.wait_started(self._halt):
            return
        next_wake = clock.now() - self.period_s  # the first step at once
        window_start, window_steps = clock.now(), 0
        previous_start: float | None = None
        while not self._halt.is_set():
            next_wake += self.period_s
            if clock.timeout(next_wake) != 0.0:
                if not clock.sleep_until(next_wake, self._halt):
                    break
            else:  # do not try to catch up in a burst
                if not clock.simulated:  # a simulated clock may step over a period
                    self.overruns += 1
                next_wake = clock.now()
            started = time.perf_counter()
            if previous_start is not None:
                self._period_us.append((started - previous_start) * 1e6)
            previous_start = started
            self._publish(self._step(loop))
            self._step_us.append((time.perf_counter() - started) * 1e6)
            for kept in (self._step_us, self._period_us):
                if len(kept) > 2 * PERIOD_WINDOW:
                    del kept[:PERIOD_WINDOW]
            window_steps += 1
            now = clock.now()
            if now - window_start >= 1.0:
                self._rate_hz = window_steps / (now - window_start)
                window_start, window_steps = now, 0

    def _describe(self) -> BackendDescription | None:
        """Asks the backend for its description until it answers (or the service stops)."""
        said = ""
        while not self._halt.is_set():
            try:
                return self.bus.query_one(TOPICS.describe, timeout_s=1.0)
            except NoReply as error:
                if str(error) != said:
                    log.info("waiting for the backend's description: %s", error)
                    said = str(error)
            self._halt.wait(0.2)  # no queryable: the query returns at once
        return None

    def _step(self, loop: ControlLoop) -> ControlStep:
        now = self.clock.now()
        commands = []
        while not self._commands.empty():
            commands.append(self._commands.get_nowait())
        objects = self.world_objects.newest
        state = self.joint_states.newest
        hand = self.human_hands.newest
        return loop.step(now, state, objects.message if objects else None, commands, hand)

    def _publish(self, step: ControlStep) -> None:
        if step.bad_state is not None:
            self.bus.counters.error(self.bus.key(TOPICS.joint_state), step.bad_state)
        if step.failure is not None:
            self.bus.counters.error("control", step.failure)
        for report in step.reports:
            log.info("command %s: %s %s", report.id, report.status, report.reason)
            self.feedback_publisher.put(
                RobotFeedback(
                    id=report.id, status=report.status, reason=report.reason, stamp=step.stamp
                )
            )
        if step.command is not None:
            self.command_publisher.put(step.command)
