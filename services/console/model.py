"""The console's picture of the cell, fed by decoded bus messages.

:class:`ConsoleModel` keeps what the page shows: the planner's state and the suggestion, what
the person is asked and why the robot waits, a timeline of gestures, robot commands and
feedback and mode changes, each service's liveliness and status, and the cell in 3D: Baxter's
arms from the joint states, the objects, the person's hand and forearm. Every input returns
the updates for the page (JSON-ready dicts with a ``type``), and
:meth:`ConsoleModel.snapshot` gives the whole picture to a page that connects.
It never reads the clock: every input comes with ``now``, a monotonic time [s].
"""

from __future__ import annotations

from collections import deque
from typing import Any

from tandem.baxter import ARMS
from tandem.kinematics import BaxterLinks
from tandem.messages import (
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

from .graph_layout import GraphLayout

Update = dict[str, Any]
"""One change for the page: ``{"type": ..., ...}``, JSON-ready."""

TIMELINE_LENGTH = 300
"""Timeline entries kept (the oldest go first)."""
CELL_PERIOD_S = 0.2
"""The view of the cell is sent at most this often [s]."""
ARM_CHAIN = (
    "arm_mount",
    "upper_shoulder",
    "lower_shoulder",
    "upper_elbow",
    "lower_elbow",
    "upper_forearm",
    "lower_forearm",
    "wrist",
    "hand_link",
    "gripper_base_link",
)
"""Baxter's links (``<arm>_<link>``) from the torso to the gripper, drawn as one line."""
FINGERS = ("l_finger", "r_finger")
"""Each gripper's fingers (``<a>_gripper_<finger>`` to its ``_tip``, ``a`` the arm's initial)."""
STATUS_STALE_S = 3.0
"""A process without a liveliness token (the launcher) counts as down when its status is
older than this [s]."""


class ConsoleModel:
    """What the console shows.

    Args:
        services: Names of the cell's services, shown even before they are first seen.
        layout: The task's graph drawn (``None``: no task file; the graph shows labels only).
        started: Monotonic time [s] the timeline counts from.
    """

    def __init__(
        self, services: tuple[str, ...], layout: GraphLayout | None, started: float
    ) -> None:
        self.started = started
        self.layout = layout
        self.state: PlannerState | None = None
        self.suggestion: Suggestion | None = None
        self.timeline: deque[Update] = deque(maxlen=TIMELINE_LENGTH)
        self.services: dict[str, dict[str, Any]] = {name: _unseen(name) for name in services}
        self.objects: list[dict[str, Any]] = []
        self.hand: dict[str, Any] | None = None
        self.robot: dict[str, Any] | None = None
        self.table_height: float | None = None
        self._links: BaxterLinks | None = None  # built with the first joint state
        self._joint_state: JointState | None = None
        self._cell_sent_at = float("-inf")
        self._commands: dict[str, RobotCommand] = {}
        self._event_seq = 0

    # --- inputs -----------------------------------------------------------------------------

    def on_state(self, state: PlannerState, now: float) -> list[Update]:
        """A planner state; older ones (a lower ``seq`` of the same run) are dropped."""
        previous = self.state
        if previous is not None and previous.run == state.run and state.seq <= previous.seq:
            return []
        self.state = state
        updates = [self._state_update()]
        if previous is None or previous.mode != state.mode or previous.run != state.run:
            text = f"mode {state.mode}" + (f": {state.reason}" if state.reason else "")
            updates.append(self._event(now, "planner", "mode", text))
        if previous is not None and previous.paused != state.paused:
            updates.append(
                self._event(now, "planner", "mode", "paused" if state.paused else "resumed")
            )
        if state.solved and (previous is None or not previous.solved):
            updates.append(self._event(now, "planner", "mode", "task solved"))
        for name, label in state.hyperarcs.items():
            if label == "done" and (previous is None or previous.hyperarcs.get(name) != "done"):
                updates.append(self._event(now, "planner", "step", f"{name} done"))
        return updates

    def on_suggestion(self, suggestion: Suggestion, now: float) -> list[Update]:
        """What the person is asked to do."""
        self.suggestion = suggestion
        return [self._state_update()]

    def on_gesture(self, gesture: Gesture, now: float) -> list[Update]:
        """A recognised (or injected) gesture, with its confidence."""
        text = f"gesture {gesture.label} ({gesture.confidence:.2f})"
        if gesture.source != "har":
            text += f" from {gesture.source}"
        return [self._event(now, "human", "gesture", text)]

    def on_command(self, command: RobotCommand, now: float) -> list[Update]:
        """A robot command (the planner's, or an operator's stop); one sent again under the
        same id is not shown again."""
        if command.id in self._commands:
            return []
        self._commands[command.id] = command
        if len(self._commands) > TIMELINE_LENGTH:
            self._commands.pop(next(iter(self._commands)))
        target = command.pose or command.object or ""
        text = f"{command.command} {command.arm}" + (f" {target}" if target else "")
        return [self._event(now, "robot", "command", text)]

    def on_feedback(self, feedback: RobotFeedback, now: float) -> list[Update]:
        """The end of a robot command (accepted and running are not shown)."""
        if feedback.status in ("accepted", "running"):
            return []
        command = self._commands.get(feedback.id)
        what = command.command if command is not None else feedback.id
        text = f"{what} {feedback.status}" + (f": {feedback.reason}" if feedback.reason else "")
        return [self._event(now, "robot", "feedback", text)]

    def on_alive(self, name: str, alive: bool, now: float) -> list[Update]:
        """A liveliness token appeared or vanished."""
        row = self.services.setdefault(name, _unseen(name))
        row["token"] = True
        if row["alive"] == alive:
            return []
        row["alive"] = alive
        row["since_s"] = round(now - self.started, 3)
        return [
            {"type": "service", "service": dict(row)},
            self._event(now, name, "service", "up" if alive else "down"),
        ]

    def on_status(self, status: ServiceStatus, now: float) -> list[Update]:
        """A service's reply to ``<service>/status``."""
        row = self.services.setdefault(status.service, _unseen(status.service))
        row.update(
            known=True,
            pid=status.pid,
            uptime_s=round(status.uptime_s, 1),
            errors=sum(status.errors.values()),
            last_error=status.last_error,
            health={key: value for key, value in status.health.items() if _scalar(value)},
            status_at_s=round(now - self.started, 3),
        )
        if not row["token"]:
            row["alive"] = True  # it answers: alive, as far as a process without a token goes
        return [{"type": "service", "service": dict(row)}]

    def on_tick(self, now: float) -> list[Update]:
        """Processes without a liveliness token whose status is stale count as down."""
        updates = []
        for row in self.services.values():
            stale = now - self.started - row.get("status_at_s", -STATUS_STALE_S) > STATUS_STALE_S
            if not row["token"] and row["alive"] and stale:
                row["alive"] = False
                updates.append({"type": "service", "service": dict(row)})
        return updates

    def on_objects(self, objects: WorldObjects, now: float) -> list[Update]:
        """The objects of the cell, for its view; at most every :data:`CELL_PERIOD_S`."""
        self.objects = [
            {
                "name": pose.name,
                "x": round(pose.position[0], 4),
                "y": round(pose.position[1], 4),
                "z": round(pose.position[2], 4),
                "held_by": pose.held_by,
            }
            for pose in objects.objects
        ]
        return self._cell_update(now)

    def on_hand(self, hand: HumanHand, now: float) -> list[Update]:
        """The person's hand and forearm, for the view of the cell; at most every
        :data:`CELL_PERIOD_S` together with the objects."""
        self.hand = {
            "person": hand.person,
            "x": round(hand.wrist[0], 4),
            "y": round(hand.wrist[1], 4),
            "z": round(hand.wrist[2], 4),
            "elbow_x": round(hand.elbow[0], 4),
            "elbow_y": round(hand.elbow[1], 4),
            "elbow_z": round(hand.elbow[2], 4),
            "grip": hand.grip,
            "action": hand.action,
        }
        return self._cell_update(now)

    def on_joint_state(self, state: JointState, now: float) -> list[Update]:
        """Baxter's joints, for the view of the cell: its links are worked out only when the
        view is sent (at most every :data:`CELL_PERIOD_S`)."""
        self._joint_state = state
        return self._cell_update(now)

    def on_description(self, description: BackendDescription) -> list[Update]:
        """The backend's description: the table's height for the view."""
        self.table_height = description.table_height
        return [self._cell()]

    def _cell_update(self, now: float) -> list[Update]:
        if now - self._cell_sent_at < CELL_PERIOD_S:
            return []
        self._cell_sent_at = now
        if self._joint_state is not None:
            self.robot = self._robot(self._joint_state)
            self._joint_state = None
        return [self._cell()]

    def _robot(self, state: JointState) -> dict[str, Any]:
        """Each arm's links as a line of [x, y, z] points [m], and its two fingers as lines
        from the gripper's base to their tips."""
        if self._links is None:
            self._links = BaxterLinks()
        poses = {name: pose.translation for name, pose in self._links.poses(state)}

        def point(link: str) -> list[float]:
            return [round(float(value), 4) for value in poses[link]]

        robot: dict[str, Any] = {"head": [point("torso"), point("head")]}
        for arm in ARMS:
            robot[arm] = [point(f"{arm}_{link}") for link in ARM_CHAIN]
            gripper = f"{arm[0]}_gripper"
            robot[f"{arm}_fingers"] = [
                [point(f"{arm}_gripper_base_link"), point(f"{gripper}_{finger}_tip")]
                for finger in FINGERS
            ]
        return robot

    def _cell(self) -> Update:
        return {
            "type": "cell",
            "objects": self.objects,
            "hand": self.hand,
            "robot": self.robot,
            "table_height": self.table_height,
        }

    def note(self, who: str, text: str, now: float) -> list[Update]:
        """An entry of the console's own (an operator's control) in the timeline."""
        return [self._event(now, who, "control", text)]

    # --- outputs ----------------------------------------------------------------------------

    def snapshot(self) -> list[Update]:
        """Everything the page shows, for a page that just connected."""
        updates: list[Update] = [
            {"type": "graph", "layout": None if self.layout is None else self.layout.as_dict()},
            self._state_update(),
            self._cell(),
        ]
        updates += [{"type": "service", "service": dict(row)} for row in self.services.values()]
        updates += list(self.timeline)
        return updates

    def _state_update(self) -> Update:
        state, suggestion = self.state, self.suggestion
        update: Update = {
            "type": "state",
            "suggestion": _headline(state, suggestion),
            "waiting": waiting_reason(state, suggestion),
        }
        if state is not None:
            update |= {
                "task": state.task,
                "mode": state.mode,
                "remaining_cost": state.remaining_cost,
                "solved": state.solved,
                "paused": state.paused,
                "plan": list(state.plan),
                "nodes": state.nodes,
                "hyperarcs": state.hyperarcs,
                "progress": {name: len(steps) for name, steps in state.progress.items()},
                "next": [_action(action) for action in state.next],
                "blocked": [_action(action) for action in state.blocked],
                "elapsed_s": round(state.elapsed_s, 1),
                "run": state.run,
            }
        return update

    def _event(self, now: float, who: str, kind: str, text: str) -> Update:
        self._event_seq += 1
        entry = {
            "type": "event",
            "seq": self._event_seq,
            "t": round(now - self.started, 3),
            "who": who,
            "kind": kind,
            "text": text,
        }
        self.timeline.append(entry)
        return entry


def waiting_reason(state: PlannerState | None, suggestion: Suggestion | None) -> str:
    """Why the robot waits, for the person to read (empty when it does not)."""
    if state is None:
        return "No planner state yet: is the planner running?"
    if state.solved:
        return ""
    if state.paused:
        return "Paused by the operator"
    if state.mode == "stuck":
        return f"Stuck: {state.reason}"
    if state.blocked:
        steps = ", ".join(f"{b.action} by {b.agent} ({b.hyperarc})" for b in state.blocked)
        return f"Blocked: {steps}; an operator must clear it"
    robot = [action for action in state.next if action.wait_s > 0 or action.started]
    if state.mode == "null":
        unexpected = suggestion.unexpected.split(" was not expected")[0] if suggestion else ""
        wait = max((action.wait_s for action in state.next), default=0.0)
        return f"Not expected now: {unexpected or 'the last gesture'}. Waiting {wait:.0f} s"
    if state.mode == "ambiguous":
        choices = " or ".join(
            dict.fromkeys(a.action for a in (suggestion.actions if suggestion else ()))
        )
        return f"Which branch? {choices or state.reason}"
    if not any(action.started for action in robot) and suggestion and suggestion.actions:
        return f"Waiting for you: {suggestion.actions[0].action}"
    return ""


def _headline(state: PlannerState | None, suggestion: Suggestion | None) -> str:
    """The person's line in large type: their turn, or what the robot does."""
    if state is not None and state.solved:
        return "Task solved"
    if suggestion is not None and suggestion.actions:
        choices = " or ".join(dict.fromkeys(action.action for action in suggestion.actions))
        return f"Your turn: {choices}"
    if state is not None:
        working = [action for action in state.next if action.started]
        if working:
            return "Robot: " + ", ".join(f"{a.action} ({a.agent})" for a in working)
    if suggestion is not None:
        return suggestion.text[:1].upper() + suggestion.text[1:]
    return "Waiting for the planner"


def _action(action: Any) -> dict[str, Any]:
    return {
        "agent": action.agent,
        "action": action.action,
        "hyperarc": action.hyperarc,
        "wait_s": round(action.wait_s, 1),
        "started": action.started,
    }


def _unseen(name: str) -> dict[str, Any]:
    return {
        "name": name,
        "alive": False,
        "token": False,
        "known": False,
        "errors": 0,
        "last_error": "",
    }


def _scalar(value: object) -> bool:
    return value is None or isinstance(value, str | float | int | bool)
