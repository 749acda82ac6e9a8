"""``tandem demo``: the screwing cooperation end to end, with a simulated human.

Starts the router and every service (or joins a running ``tandem up``), starts the simulated
human (:mod:`tandem.human.service`) with the sequence of actions to perform, and watches the bus
until the task's root is solved: every gesture, planner state and robot command goes into a
timeline, printed as it happens and summarised at the end.
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO

from tandem.bus import Bus, BusError, NoReply
from tandem.clock import Clock, WallClock
from tandem.config import BusConfig
from tandem.launcher import (
    LaunchError,
    Supervisor,
    cell_supervisor,
    die_with_parent,
    open_secure_cell,
    tandem_command,
)
from tandem.messages import (
    FINAL_STATUSES,
    TOPICS,
    Gesture,
    HumanHand,
    PlannerState,
    RobotCommand,
    RobotFeedback,
    WorldObjects,
)
from tandem.planner import Event, Planner, PlannerError, find_task, load_task
from tandem.planner.fixed_order import cut_to_plan
from tandem.security import SecureCell
from tandem.service import follow_cell_clock
from tandem.services import HUMAN, RECORDER, SERVICES, LaunchOptions

from .activity import Activity
from .errors import HumanError
from .motionfile import find_motions, load_motions
from .population import DEMO_PERSON, draw_person
from .sequence import parse_sequence, task_gestures, task_hyperarcs

READY_S = 60.0
FINISH_S = 30.0
"""Once the task is solved, how long the demo waits for the person to finish the motion under
way (a leg turned in after HAR recognised the screwing) [s, wall clock]."""
STALL_S = 30.0
"""The demo fails once the person's sequence is over and nothing happened for this long [s,
the cell's clock]."""
CAUSED_WITHIN_S = 0.5


class DemoError(HumanError, RuntimeError):
    """The demo cannot run as asked."""


@dataclass
class Timeline:
    """What the demo saw, in order, with the time since it started [s, ``clock``]: the wall
    clock's, or under ``--sim-time`` the cell's (from 0)."""

    clock: Clock = field(default_factory=WallClock)
    started: float = field(default_factory=time.monotonic)
    lines: list[str] = field(default_factory=list)
    modes: list[str] = field(default_factory=list)
    plan_executed: list[str] = field(default_factory=list)
    commands: dict[str, dict[str, str]] = field(default_factory=dict)
    human_actions: list[str] = field(default_factory=list)
    uncertain_gestures: list[str] = field(default_factory=list)
    min_confidence: float = 0.0
    gesture_to_command_ms: list[float] = field(default_factory=list)
    last_state: PlannerState | None = None
    objects: dict[str, list[float]] = field(default_factory=dict)
    seated: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Seated objects: what each is fastened to and how far it is driven in (0 to 1)."""
    last_progress: float = field(default_factory=time.monotonic)  # [s, clock]
    activity: Activity = field(default_factory=Activity)
    _last_gesture_at: float | None = None
    _run_start: tuple[float, float] | None = None  # (wall [s], clock [s])
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _early_feedback: dict[str, RobotFeedback] = field(default_factory=dict)  # by command id
    output: TextIO | None = None

    def note(self, who: str, what: str) -> None:
        state = self.last_state
        mode = state.mode if state else "-"
        cost = f"{state.remaining_cost:g}" if state else "-"
        line = f"{self.clock.now() - self.started:7.2f} s  {who:<10} {what:<44} {mode:<9} {cost}"
        with self._lock:
            self.lines.append(line)
            self.last_progress = self.clock.now()
        if self.output is not None:
            print(line, file=self.output, flush=True)

    def on_gesture(self, gesture: Gesture, key: str) -> None:
        self._last_gesture_at = time.monotonic()
        certain = gesture.confidence >= self.min_confidence
        (self.human_actions if certain else self.uncertain_gestures).append(gesture.label)
        uncertain = "" if certain else ", uncertain: not applied"
        self.note("human", f"gesture {gesture.label} ({gesture.confidence:.2f}{uncertain})")

    def on_state(self, state: PlannerState, key: str) -> None:
        previous = self.last_state
        if previous is not None and state.seq <= previous.seq:
            return
        self.last_state = state
        now = self.clock.now()
        self.activity.mode(state.mode, now)
        if state.solved:
            self.activity.solved(now)
        if not self.modes or self.modes[-1] != state.mode:
            self.modes.append(state.mode)
            if len(self.modes) > 1:
                self.note("planner", f"mode {state.mode}: {state.reason}".rstrip(": "))
        for name, label in state.hyperarcs.items():
            if label == "done" and name not in self.plan_executed:
                self.plan_executed.append(name)
                self.note("planner", f"{name} done")
        if state.solved and (previous is None or not previous.solved):
            self.note("planner", "task solved")

    def on_objects(self, objects: WorldObjects, key: str) -> None:
        self.objects = {item.name: list(item.position) for item in objects.objects}
        self.seated = {
            item.name: {"attached_to": item.attached_to, "driven": item.driven}
            for item in objects.objects
            if item.attached_to is not None
        }

    def on_hand(self, hand: HumanHand, key: str) -> None:
        self.activity.hand(hand.action, self.clock.now())

    def on_command(self, command: RobotCommand, key: str) -> None:
        self.activity.command_sent(command.id, self.clock.now())
        now = time.monotonic()
        if self._last_gesture_at is not None and now - self._last_gesture_at < CAUSED_WITHIN_S:
            self.gesture_to_command_ms.append((now - self._last_gesture_at) * 1000.0)
            self._last_gesture_at = None
        with self._lock:
            self.commands.setdefault(command.id, {"command": command.command, "status": "sent"})
            early = self._early_feedback.pop(command.id, None)
        target = command.pose or command.object or ""
        self.note("robot", f"{command.command} {command.arm} {target}".rstrip())
        if early is not None:
            self.on_feedback(early, key)

    def on_feedback(self, feedback: RobotFeedback, key: str) -> None:
        """Takes a command's feedback; feedback heard before its command (the two come from
        different publishers, and their order here is not guaranteed) waits for it."""
        with self._lock:
            entry = self.commands.get(feedback.id)
            if entry is None:
                self._early_feedback[feedback.id] = feedback
                return
        entry["status"] = feedback.status
        if feedback.reason:
            entry["reason"] = feedback.reason
        if feedback.status in FINAL_STATUSES:
            self.activity.command_ended(feedback.id, self.clock.now())
            reason = f": {feedback.reason}" if feedback.reason else ""
            self.note("robot", f"{entry['command']} {feedback.status}{reason}")

    def mark_run_start(self) -> None:
        """The person is about to start: the realtime factor counts from here."""
        self._run_start = (time.monotonic(), self.clock.now())

    def summary(self, solved: bool, wall_s: float) -> dict[str, Any]:
        """What the run did; ``wall_s`` [s] is how long it took (with starting the cell),
        and under ``--sim-time`` ``cell_s`` the cell's time at the end and
        ``realtime_factor`` the cell's seconds per wall second from the person's start."""
        latencies = self.gesture_to_command_ms
        cell_s = realtime_factor = None
        if self.clock.simulated:
            cell_s = self.clock.now() - self.started
            if self._run_start is not None:
                wall_start, cell_start = self._run_start
                run_wall_s = time.monotonic() - wall_start
                realtime_factor = (self.clock.now() - cell_start) / run_wall_s
        return {
            "solved": solved,
            "plan_executed": list(self.plan_executed),
            "modes": list(self.modes),
            "robot_commands": [dict(entry) for entry in self.commands.values()],
            "human_actions": list(self.human_actions),
            "uncertain_gestures": list(self.uncertain_gestures),
            "wall_s": wall_s,
            "cell_s": cell_s,
            "realtime_factor": realtime_factor,
            "makespan_s": self.last_state.elapsed_s if solved and self.last_state else None,
            "gesture_to_command_ms_median": statistics.median(latencies) if latencies else None,
            "object_positions": dict(self.objects),
            "objects_seated": dict(self.seated),
            **self.activity.metrics(self.clock.now()),
        }


def default_sequence(task_path: Path) -> str:
    """The human's part of the optimal plan, found by running the plan offline."""
    task = load_task(task_path)
    planner = Planner(task)
    humans: list[str] = []
    for _ in range(10 * len(task.hyperarcs) + 10):
        state = planner.state()
        if state.solved or not state.next:
            break
        action = state.next[0]
        if task.kind(action.agent) == "human":
            humans.append(action.action)
        else:
            planner.start(action)
        planner.apply(Event(action.agent, action.action, action.hyperarc))
    return ",".join(humans)


def run_demo(
    options: LaunchOptions,
    config: BusConfig,
    sequence: str | None,
    timeout_s: float,
    log_path: Path,
    output: TextIO,
    record: Path | None = None,
    person: int | None = None,
    seed: int = 0,
    fixed_order: bool = False,
) -> dict[str, Any]:
    """Runs the demo with the simulated ``person`` (default :data:`DEMO_PERSON`, held out of
    HAR's training) and the ``seed`` of its variation; returns the summary (``solved`` false
    with ``error`` on failure). With ``fixed_order`` the planner runs the task cut to its
    cheapest plan from the start (:func:`~tandem.planner.fixed_order.cut_to_plan`, written
    beside the log), and the person the whole task."""
    person = DEMO_PERSON if person is None else person
    person_options = options
    try:
        profile = draw_person(person)
        task_path = find_task(options.task)
        if fixed_order:
            cut = log_path.parent / f"{task_path.stem}.fixed-order.yaml"
            cut_to_plan(task_path, cut)
            options = replace(options, task=str(cut))
        task = load_task(task_path)
        sequence = sequence if sequence is not None else default_sequence(task_path)
        parse_sequence(sequence, task_gestures(task), task_hyperarcs(task))
        load_motions(find_motions(task), task)
    except (PlannerError, HumanError) as error:
        raise DemoError(str(error)) from None
    try:
        cell = open_secure_cell(options, config)
    except LaunchError as error:
        raise DemoError(str(error)) from None
    client = config if cell is None else cell.config("observer")
    timeline = Timeline(output=output, min_confidence=task.settings.min_confidence)
    started = time.monotonic()
    human: subprocess.Popen[bytes] | None = None
    recorder: subprocess.Popen[bytes] | None = None
    failure = ""
    recognition: dict[str, float | None] = {}
    with _cell(options, config, log_path, output, cell) as supervisor, Bus("demo", client) as bus:
        try:
            if options.sim_time:
                timeline.clock = follow_cell_clock(bus)
                timeline.started = timeline.last_progress = 0.0
            _await_services(bus, supervisor)
            bus.subscribe(TOPICS.gesture, timeline.on_gesture)
            bus.subscribe(TOPICS.planner_state, timeline.on_state)
            bus.subscribe(TOPICS.robot_command, timeline.on_command)
            bus.subscribe(TOPICS.robot_feedback, timeline.on_feedback)
            bus.subscribe(TOPICS.world_objects, timeline.on_objects)
            bus.subscribe(TOPICS.human_hand, timeline.on_hand)
            with suppress(NoReply):  # no state yet: its first published one will do
                timeline.on_state(bus.query_one(TOPICS.planner_state_query, 2.0), "")
            if record is not None:
                recorder = subprocess.Popen(
                    [*tandem_command(*RECORDER.command(options)), "--out", str(record)],
                    env=_environment(cell, RECORDER.name),
                    stdin=subprocess.DEVNULL,
                    preexec_fn=die_with_parent,
                )
            held = "held out of" if profile.held_out else "seen in"
            print(f"person: {profile.name} ({held} HAR's training)", file=output, flush=True)
            print(f"human sequence: {sequence or '(none)'}", file=output, flush=True)
            print(f"{'time':>9}  {'who':<10} {'what':<44} {'mode':<9} remaining cost", file=output)
            timeline.mark_run_start()
            human = subprocess.Popen(
                [
                    *tandem_command(*HUMAN.command(person_options)),
                    *("--sequence", sequence, "--person", str(person), "--seed", str(seed)),
                ],
                env=_environment(cell, HUMAN.name)
                | {"TANDEM_LOG": os.environ.get("TANDEM_LOG", "WARNING")},
                stdin=subprocess.DEVNULL,
                preexec_fn=die_with_parent,
            )
            failure = _watch(timeline, bus, human, timeout_s)
            recognition = _human_recognition(bus)
        finally:
            for process in (human, recorder):
                if process is not None and process.poll() is None:
                    process.send_signal(signal.SIGTERM)
                    process.wait(timeout=60)
    state = timeline.last_state
    summary = timeline.summary(bool(state and state.solved), time.monotonic() - started)
    summary |= recognition
    summary["person"] = profile.name
    summary["person_held_out"] = profile.held_out
    if failure:
        summary["error"] = failure
    return summary


def _environment(cell: SecureCell | None, name: str) -> dict[str, str]:
    """The environment of a helper process: this one's, with ``name``'s secure settings."""
    return dict(os.environ) | ({} if cell is None else cell.environment(name))


def _watch(timeline: Timeline, bus: Bus, human: subprocess.Popen[bytes], timeout_s: float) -> str:
    """Waits for the root to be solved; returns why not, or ``""``."""
    deadline = time.monotonic() + timeout_s
    next_check = 0.0
    sequence_over = False
    while True:
        state = timeline.last_state
        if state is not None and state.solved:
            _await_the_person(bus, human)
            return ""
        if state is not None and state.mode == "stuck":
            return f"the planner is stuck: {state.reason}"
        now = time.monotonic()
        if now > deadline:
            return f"not solved after {timeout_s:.0f} s; {_where(state)}"
        if human.poll() is not None:
            return f"the simulated human exited with code {human.returncode}; {_where(state)}"
        if now >= next_check:
            next_check = now + 1.0
            sequence_over = sequence_over or _human_done(bus)
        if sequence_over and timeline.clock.now() - timeline.last_progress > STALL_S:
            return (
                f"the human's sequence is over and nothing happened for {STALL_S:.0f} s; "
                + _where(state)
            )
        time.sleep(0.05)


def _human_recognition(bus: Bus) -> dict[str, float | None]:
    """HAR's misses and insertions as the simulated person saw them (None: it did not say)."""
    try:
        health = bus.query_one(TOPICS.status, 2.0, service=HUMAN.name).health
    except NoReply:
        health = {}
    return {
        f"har_{name}": value if isinstance(value := health.get(name), float) else None
        for name in ("misses", "insertions")
    }


def _await_the_person(bus: Bus, human: subprocess.Popen[bytes]) -> None:
    """Waits (up to :data:`FINISH_S`) until the simulated person's body is at no action, so
    that the cell ends as the person's motion left it."""
    deadline = time.monotonic() + FINISH_S
    while time.monotonic() < deadline and human.poll() is None:
        try:
            health = bus.query_one(TOPICS.status, 0.5, service=HUMAN.name).health
        except NoReply:
            return
        if not health.get("busy"):
            return
        time.sleep(0.2)


def _human_done(bus: Bus) -> bool:
    """Whether the simulated human has performed every entry of its sequence."""
    try:
        health = bus.query_one(TOPICS.status, 0.5, service=HUMAN.name).health
    except NoReply:
        return False
    return not health.get("acting") and health.get("performed") == health.get("entries")


def _where(state: PlannerState | None) -> str:
    if state is None:
        return "the planner never published its state"
    expected = ", ".join(f"{a.action} by {a.agent} ({a.hyperarc})" for a in state.next)
    reason = f" ({state.reason})" if state.reason else ""
    return f"mode {state.mode}{reason}; the plan waits for {expected or 'nothing'}"


@contextmanager
def _cell(
    options: LaunchOptions,
    config: BusConfig,
    log_path: Path,
    output: TextIO,
    secure: SecureCell | None = None,
) -> Iterator[Supervisor | None]:
    """Joins a cell whose services are all alive (yields None), or runs one in the background
    meanwhile (yields its supervisor; a ``secure`` one when given, joined as the observer)."""
    client = config if secure is None else secure.config("observer")
    try:
        with Bus("demo", client, connect_timeout_s=0.3) as bus:
            alive: set[str] | None = set(bus.alive(0.5))
    except BusError:
        alive = None
    needed = {spec.name for spec in SERVICES}
    if alive is not None:
        if not needed <= alive:
            raise DemoError(
                f"a router runs on {client.connect[0]} without "
                f"{', '.join(sorted(needed - alive))}: start the whole cell with `tandem up`, "
                "or stop it"
            )
        print("joining the running cell", file=output, flush=True)
        yield None
        return
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with log_path.open("w") as log_file:
        supervisor = cell_supervisor(options, config, log_file, secure)
        thread = threading.Thread(target=supervisor.run, name="supervisor", daemon=True)
        thread.start()
        print(f"started the cell; service logs in {log_path}", file=output, flush=True)
        try:
            yield supervisor
        finally:
            supervisor.stop()
            thread.join(timeout=15)


def _await_services(bus: Bus, supervisor: Supervisor | None) -> None:
    """Waits until every service of the cell is alive; raises :class:`DemoError` when the
    cell's ``supervisor`` stopped it (a service's configuration error) or after
    :data:`READY_S`."""
    needed = {spec.name for spec in SERVICES}
    deadline = time.monotonic() + READY_S
    while not needed <= set(bus.alive(0.5)):
        if supervisor is not None and supervisor.failure:
            raise DemoError(supervisor.failure)
        if time.monotonic() > deadline:
            missing = needed - set(bus.alive(0.5))
            raise DemoError(f"services not up after {READY_S:.0f} s: {', '.join(sorted(missing))}")
        time.sleep(0.1)


def print_summary(summary: dict[str, Any], as_json: bool, output: TextIO) -> None:
    """The end of the run: JSON, or a few lines for a person."""
    if as_json:
        print(json.dumps(summary, indent=2), file=output)
        return
    print("", file=output)
    print(f"solved: {summary['solved']} in {summary['wall_s']:.1f} s", file=output)
    if "person" in summary:
        held = "held out of" if summary.get("person_held_out") else "seen in"
        print(f"person: {summary['person']} ({held} HAR's training)", file=output)
    print(f"plan executed: {' '.join(summary['plan_executed'])}", file=output)
    latency = summary["gesture_to_command_ms_median"]
    if latency is not None:
        print(f"gesture to robot command: {latency:.2f} ms (median)", file=output)
    if "error" in summary:
        print(f"error: {summary['error']}", file=output)
