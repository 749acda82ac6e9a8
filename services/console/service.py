"""``tandem run console`` (also ``tandem console``): the operator console on the bus.

An adapter: planner states and suggestions, gestures, robot commands and feedback, the
objects of the cell, Baxter's joint states, the person's hand, the backend's description,
liveliness and the services' status replies go to one :class:`~.model.ConsoleModel` with the
time, on the service thread; its updates go to every page (:class:`~.web.WebServer`). A
page's controls are checked (:func:`~.controls.parse_control`) on the server's thread and
carried out in order on a thread of their own (they query the planner, which may take up to
:data:`QUERY_S`); the status poller asks ``*/status`` every ``--status-period`` seconds on
another, and the backend's description until it has it. A stop goes ahead of them, on a
thread of its own: it pauses the planner (so that it does not send the cancelled step
again), then publishes ``stop`` for both arms.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import logging
import os
import queue
import threading
import time
from pathlib import Path

from tandem.bus import Bus, NoReply
from tandem.clock import Clock
from tandem.config import CONSOLE_PORT_VARIABLE
from tandem.messages import (
    TOPICS,
    BackendDescription,
    Gesture,
    HumanHand,
    JointState,
    PlannerState,
    RobotCommand,
    RobotFeedback,
    ServiceStatus,
    Suggestion,
    WorldObjects,
)
from tandem.planner import AgentKind, TaskError, find_task, load_task
from tandem.service import Health, Service
from tandem.services import DEFAULT_TASK, SERVICES

from .controls import ROLES, Control, parse_control
from .errors import ConsoleError, ControlError
from .graph_layout import GraphLayout, layout_task
from .model import ConsoleModel, Update
from .sessions import SESSION_S, Sessions, load_users, make_users
from .web import Reply, WebOptions, WebServer

log = logging.getLogger("tandem.console")

HOST_VARIABLE = "TANDEM_CONSOLE_HOST"
"""The environment variable that sets the default address (a container's: ``0.0.0.0``)."""
QUERY_S = 1.0
"""How long a control waits for the planner's reply [s]."""
STOP_PAUSE_S = 0.1
"""How long a stop's reply waits for the planner's answer to its pause [s]."""


class ConsoleService(Service):
    """Serves the operator console's page and carries out its controls."""

    name = "console"
    tick_s = 0.5

    def __init__(
        self,
        bus: Bus,
        layout: GraphLayout | None,
        robots: tuple[str, ...],
        options: WebOptions,
        sessions: Sessions | None,
        test_cell: bool,
        status_period_s: float,
        clock: Clock | None = None,
    ) -> None:
        super().__init__(bus, clock)
        self.model = ConsoleModel(tuple(spec.name for spec in SERVICES), layout, self.now())
        self.test_cell = test_cell
        self.robots = robots
        self.status_period_s = status_period_s
        self.lock = threading.Lock()  # the model, between the service and the server threads
        # logins expire on the wall clock, whatever the cell's time does
        self.web = WebServer(options, sessions, time.monotonic, self._snapshot, self._on_text)
        self._controls: queue.SimpleQueue[tuple[Control, Reply] | None] = queue.SimpleQueue()
        self._stop_ids = itertools.count(1)
        self._gesture_seq = itertools.count(time.time_ns() // 1000)  # above a predecessor's
        self.controls_done = 0
        self.controls_refused = 0

    def now(self) -> float:
        """The cell's time [s] (the timeline's): the one place it reads the clock."""
        return self.clock.now()

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--host",
            default=os.environ.get(HOST_VARIABLE, "127.0.0.1"),
            help=f"address to serve the page on (default ${HOST_VARIABLE} or 127.0.0.1)",
        )
        parser.add_argument(
            "--port",
            type=int,
            default=int(os.environ.get(CONSOLE_PORT_VARIABLE, "8080")),
            help=f"port (0: any free one; default ${CONSOLE_PORT_VARIABLE} or 8080)",
        )
        parser.add_argument(
            "--task", default=DEFAULT_TASK, help="the task whose graph is drawn (name or file)"
        )
        parser.add_argument(
            "--login",
            metavar="USERS",
            help="the page asks for a login against this users file (made, with an operator "
            "and a viewer, when missing)",
        )
        parser.add_argument(
            "--session-s", type=float, default=SESSION_S, help="how long a login lasts [s]"
        )
        parser.add_argument(
            "--role",
            choices=ROLES,
            default="operator",
            help="the role of every page when there is no login",
        )
        parser.add_argument(
            "--origin", action="append", default=[], help="another origin the page may have"
        )
        parser.add_argument(
            "--test-cell", action="store_true", help="a test cell: the page may inject gestures"
        )
        parser.add_argument(
            "--status-period", type=float, default=1.0, help="status queries every so often [s]"
        )

    @classmethod
    def create(cls, bus: Bus, arguments: argparse.Namespace, clock: Clock) -> ConsoleService:
        if not 0 <= arguments.port <= 65535:
            raise ValueError(f"--port {arguments.port}: expected 0 to 65535")
        if not arguments.session_s > 0 or not arguments.status_period > 0:
            raise ValueError("--session-s and --status-period must be positive")
        layout: GraphLayout | None = None
        robots: tuple[str, ...] = ()
        try:
            task = load_task(find_task(arguments.task))
            robots = tuple(a.name for a in task.agents.values() if a.kind == AgentKind.ROBOT)
            layout = layout_task(task)
        except (TaskError, ConsoleError) as error:
            log.warning("no graph drawn, agents not checked: %s", error)
        sessions = None
        if arguments.login:
            users = Path(arguments.login)
            if not users.exists():
                make_users(users)
                log.info("made %s: an operator and a viewer (passwords beside it)", users)
            sessions = Sessions(load_users(users), arguments.session_s)
        options = WebOptions(
            arguments.host,
            arguments.port,
            tuple(arguments.origin),
            arguments.role,
            arguments.test_cell,
        )
        return cls(
            bus,
            layout,
            robots,
            options,
            sessions,
            arguments.test_cell,
            arguments.status_period,
            clock,
        )

    def setup(self) -> None:
        self.command_publisher = self.bus.publisher(TOPICS.robot_command)
        self.gesture_publisher = self.bus.publisher(TOPICS.gesture)
        self.on(TOPICS.planner_state, self.on_state)
        self.on(TOPICS.suggestion, self.on_suggestion)
        self.on(TOPICS.gesture, self.on_gesture)
        self.on(TOPICS.robot_command, self.on_command)
        self.on(TOPICS.robot_feedback, self.on_feedback)
        self.on(TOPICS.world_objects, self.on_objects)
        self.on(TOPICS.human_hand, self.on_hand)
        self.on(TOPICS.joint_state, self.on_joint_state)
        self.on_liveliness(self.on_alive)
        self.web.start()
        log.info("console on %s", self.web.address)
        for work, name in ((self._carry_out_controls, "controls"), (self._poll_status, "status")):
            threading.Thread(target=work, name=f"console-{name}", daemon=True).start()
        with contextlib.suppress(NoReply):  # no planner yet: its first state comes on the topic
            self.on_state(self.bus.query_one(TOPICS.planner_state_query, 0.5), "")

    def run(self) -> None:
        try:
            super().run()
        finally:
            self._controls.put(None)
            self.web.stop()

    def health(self) -> Health:
        return {
            "address": self.web.address,
            "pages": float(self.web.pages),
            "controls_done": float(self.controls_done),
            "controls_refused": float(self.controls_refused),
        }

    # --- bus -> model -> pages (the service thread) -----------------------------------------

    def _apply(self, updates: list[Update]) -> None:
        self.web.broadcast(updates)

    def on_state(self, state: PlannerState, key: str) -> None:
        with self.lock:
            self._apply(self.model.on_state(state, self.now()))

    def on_suggestion(self, suggestion: Suggestion, key: str) -> None:
        with self.lock:
            self._apply(self.model.on_suggestion(suggestion, self.now()))

    def on_gesture(self, gesture: Gesture, key: str) -> None:
        with self.lock:
            self._apply(self.model.on_gesture(gesture, self.now()))

    def on_command(self, command: RobotCommand, key: str) -> None:
        with self.lock:
            self._apply(self.model.on_command(command, self.now()))

    def on_feedback(self, feedback: RobotFeedback, key: str) -> None:
        with self.lock:
            self._apply(self.model.on_feedback(feedback, self.now()))

    def on_objects(self, objects: WorldObjects, key: str) -> None:
        with self.lock:
            self._apply(self.model.on_objects(objects, self.now()))

    def on_hand(self, hand: HumanHand, key: str) -> None:
        with self.lock:
            self._apply(self.model.on_hand(hand, self.now()))

    def on_joint_state(self, state: JointState, key: str) -> None:
        with self.lock:
            self._apply(self.model.on_joint_state(state, self.now()))

    def on_description(self, description: BackendDescription, key: str) -> None:
        with self.lock:
            self._apply(self.model.on_description(description))

    def on_alive(self, alive: bool, name: str) -> None:
        with self.lock:
            self._apply(self.model.on_alive(name, alive, self.now()))

    def on_status(self, status: ServiceStatus, key: str) -> None:
        with self.lock:
            self._apply(self.model.on_status(status, self.now()))

    def tick(self) -> None:
        with self.lock:
            self._apply(self.model.on_tick(self.now()))

    def on_note(self, text: str, key: str) -> None:
        with self.lock:
            self._apply(self.model.note("operator", text, self.now()))

    def _snapshot(self) -> list[Update]:
        with self.lock:
            return self.model.snapshot()

    # --- pages -> bus -----------------------------------------------------------------------

    def _on_text(self, text: str, role: str, reply: Reply) -> None:
        """A page's message (on the server's thread): checked here, done in order later."""
        try:
            control = parse_control(text, role, self.test_cell)
        except ControlError as error:
            self.controls_refused += 1
            log.warning("refused a page's message: %s", error)
            reply({"ok": False, "error": str(error)})
            return
        if control.name == "stop":  # at once, ahead of any control queued
            threading.Thread(target=self._stop_now, args=(control, reply), daemon=True).start()
            return
        self._controls.put((control, reply))

    def _stop_now(self, control: Control, reply: Reply) -> None:
        """Pauses the planner, then stops both arms, without waiting for the planner's
        answer in between: the pause is sent first, and the planner takes its queries and
        reports in the order they come, so it takes the pause before the controller's report
        that the step was cancelled (which it would otherwise answer by sending the step
        again). A planner that does not answer within :data:`STOP_PAUSE_S` (gone, or
        frozen: it sends nothing either) is said so in the reply."""
        pause = self.bus.ask(TOPICS.planner_pause, STOP_PAUSE_S)
        self.command_publisher.put(
            RobotCommand(id=f"console-stop-{next(self._stop_ids)}", command="stop", arm="both")
        )
        try:
            self.bus.first_reply(TOPICS.planner_pause, pause(), STOP_PAUSE_S)
            paused = "the planner paused"
        except NoReply as error:
            paused = f"the planner not paused ({error})"
        self.controls_done += 1
        text = f"stop: both arms stopped, {paused}"
        self._inbox.put((self.on_note, text, "console/control"))
        reply({"ok": True, "request": control.request, "done": text})

    def _carry_out_controls(self) -> None:
        while (item := self._controls.get()) is not None:
            control, reply = item
            try:
                text = self._carry_out(control)
            except (NoReply, ConsoleError) as error:
                self.controls_refused += 1
                reply({"ok": False, "request": control.request, "error": str(error)})
                continue
            self.controls_done += 1
            self._inbox.put((self.on_note, text, "console/control"))
            reply({"ok": True, "request": control.request, "done": text})

    def _carry_out(self, control: Control) -> str:
        """Does ``control`` (on the controls' thread); returns what was done."""
        if control.name == "pause":
            self.bus.query_one(TOPICS.planner_pause, QUERY_S)
            return "planner paused"
        if control.name == "resume":
            self.bus.query_one(TOPICS.planner_resume, QUERY_S)
            return "planner resumed"
        if control.name == "restart":
            self.bus.query_one(TOPICS.planner_restart, QUERY_S)
            return "the task starts over"
        if control.name == "unblock":
            if control.agent and self.robots and control.agent not in self.robots:
                known = ", ".join(self.robots)
                raise ConsoleError(f"unblock: {control.agent!r} is no robot agent ({known})")
            agents = [control.agent] if control.agent else self._blocked_agents()
            if not agents:
                raise ConsoleError("unblock: no agent is blocked")
            for agent in agents:
                self.bus.query_one(TOPICS.planner_unblock, QUERY_S, agent=agent)
            return f"unblocked {', '.join(agents)}"
        # inject (parse_control allows it only in a test cell)
        stamp = self.now()
        self.gesture_publisher.put(
            Gesture(
                label=control.label,
                confidence=control.confidence,
                t_start=stamp,
                t_end=stamp,
                wearer="operator",
                seq=next(self._gesture_seq),
                source="console",
            )
        )
        return f"injected {control.label} ({control.confidence:.2f})"

    def _blocked_agents(self) -> list[str]:
        with self.lock:
            state = self.model.state
        return [] if state is None else sorted({blocked.agent for blocked in state.blocked})

    def _poll_status(self) -> None:
        described = False
        while not self._stopping.wait(self.status_period_s):
            wait_s = min(0.5, self.status_period_s)
            for _, status in self.bus.query(TOPICS.status, wait_s):
                if isinstance(status, ServiceStatus):
                    self._inbox.put((self.on_status, status, "status"))
            if not described:
                with contextlib.suppress(NoReply):
                    description = self.bus.query_one(TOPICS.describe, wait_s)
                    self._inbox.put((self.on_description, description, "describe"))
                    described = True
