"""What each human action of a task physically does: a task's motion file, read and checked.

A motion file (``services/human/motions/<task>.yaml``, format in ``docs/human.md``) gives, per
hyperarc and action, the motion primitives the person performs (take the screw, place it in
the plate's hole, drive it with the screwdriver...). ``actions:`` gives an action's motion
wherever no hyperarc entry does (and for an action performed out of context).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import yaml

from tandem.planner import Task
from tandem.yamlerrors import yaml_error_line

from .errors import MotionFileError

__all__ = [
    "GESTURE_OF",
    "MOTIONS_DIR",
    "PRIMITIVE_KINDS",
    "Primitive",
    "PrimitiveKind",
    "TaskMotions",
    "find_motions",
    "load_motions",
    "motions_from_dict",
]

MOTIONS_DIR = Path(__file__).parent / "motions"
"""Where the shipped tasks' motion files are (``<task name>.yaml``)."""

PrimitiveKind = Literal["take", "place", "drive", "return", "release", "receive", "give"]
PRIMITIVE_KINDS: tuple[PrimitiveKind, ...] = get_args(PrimitiveKind)

GESTURE_OF: dict[PrimitiveKind, str | None] = {
    "take": "pick_up",
    "place": "put_down",
    "drive": "screwing",
    "return": "put_down",
    "release": "put_down",
    "receive": None,
    "give": None,
}
"""The gesture a primitive's motion looks like to the wrist sensor (``None``: not a gesture,
part of a robot's handover)."""

HANDOVER_KINDS = ("receive", "give")
"""The primitives a robot's action may ask of the person."""
DEFAULT_STROKES = 4
MAX_STROKES = 50

_KEYS: dict[PrimitiveKind, tuple[set[str], set[str]]] = {
    # kind -> (required keys besides the kind, optional keys)
    "take": (set(), set()),
    "place": ({"seat"}, {"keep"}),
    "drive": (set(), {"tool", "tip", "handle", "strokes", "keep"}),
    "return": (set(), set()),
    "release": (set(), set()),
    "receive": (set(), set()),
    "give": (set(), set()),
}


@dataclass(frozen=True)
class Primitive:
    """One motion primitive.

    Attributes:
        kind: ``take`` OBJECT; ``place`` OBJECT in ``seat``; ``drive`` the object of SEAT
            (``object`` holds the seat's name) with ``tool`` or by hand, ``strokes`` times;
            ``return`` OBJECT where it was first seen; ``release`` OBJECT where it is;
            ``receive`` OBJECT from a gripper; ``give`` OBJECT to a gripper.
        object: The object (for ``drive``: the seat).
        seat: For ``place``: the seat it goes in.
        tool: For ``drive``: the object held to drive with (``None``: by hand).
        tip: For ``drive`` with a tool: the tool's tip in its body frame (x, y, z) [m] (the
            scene's ``tip``): what is brought to the seated object and stays on it.
        handle: For ``drive`` by hand: where the hand takes the seated object to turn it, in
            the object's body frame (x, y, z) [m] (a leg's top): the hand closes on it there
            from above, the forearm pointing down along it, as it drives with a tool. Without
            it, the hand turns what it holds wherever it brought it.
        strokes: For ``drive``: pronation/supination strokes, at most (fewer once the seated
            object is driven fully in, as ``world/objects`` shows).
        keep: For ``place`` and ``drive`` by hand: keep holding the object once seated (a
            screw then turned, or let go of, by hand).
    """

    kind: PrimitiveKind
    object: str
    seat: str | None = None
    tool: str | None = None
    tip: tuple[float, float, float] | None = None
    strokes: int = DEFAULT_STROKES
    keep: bool = False
    handle: tuple[float, float, float] | None = None

    @property
    def gesture(self) -> str | None:
        """The gesture label this primitive looks like (:data:`GESTURE_OF`)."""
        return GESTURE_OF[self.kind]


@dataclass(frozen=True)
class TaskMotions:
    """The motions of one task's human actions.

    Attributes:
        task: The task's name.
        actions: Action -> primitives, wherever no hyperarc entry says otherwise.
        hyperarcs: (hyperarc, action) -> primitives.
        robot: (hyperarc, robot action) -> the person's part of it (``receive``, ``give``):
            performed when the planner asks the robot for that action.
        source: Where it was read from.
    """

    task: str
    actions: dict[str, tuple[Primitive, ...]]
    hyperarcs: dict[tuple[str, str], tuple[Primitive, ...]]
    robot: dict[tuple[str, str], tuple[Primitive, ...]] = field(default_factory=dict)
    source: str = "<data>"

    def motion(self, action: str, hyperarc: str | None = None) -> tuple[Primitive, ...]:
        """The primitives of ``action`` in ``hyperarc`` (or anywhere, without one)."""
        if hyperarc is not None and (hyperarc, action) in self.hyperarcs:
            return self.hyperarcs[(hyperarc, action)]
        if action in self.actions:
            return self.actions[action]
        where = f" in {hyperarc}" if hyperarc else ""
        raise MotionFileError(f"{self.source}: no motion for {action}{where}")

    def names(self) -> tuple[set[str], set[str]]:
        """(objects, seats) the primitives name, to check against a backend's description."""
        objects: set[str] = set()
        seats: set[str] = set()
        every = (*self.actions.values(), *self.hyperarcs.values(), *self.robot.values())
        for primitives in every:
            for primitive in primitives:
                if primitive.kind == "drive":
                    seats.add(primitive.object)
                    if primitive.tool:
                        objects.add(primitive.tool)
                else:
                    objects.add(primitive.object)
                if primitive.seat:
                    seats.add(primitive.seat)
        return objects, seats


def find_motions(task: Task) -> Path:
    """The shipped motion file of ``task`` (by its name); raises :class:`MotionFileError`."""
    path = MOTIONS_DIR / f"{task.name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in MOTIONS_DIR.glob("*.yaml")))
        raise MotionFileError(
            f"no motion file for task {task.name!r} in {MOTIONS_DIR}; known: {known or 'none'}"
        )
    return path


def load_motions(path: str | Path, task: Task) -> TaskMotions:
    """Reads and checks the motion file at ``path`` against ``task``."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise MotionFileError(f"{path}: cannot read: {error.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise MotionFileError(yaml_error_line(str(path), error)) from None
    return motions_from_dict(data, task, str(path))


def motions_from_dict(data: Any, task: Task, source: str = "<data>") -> TaskMotions:
    """Checks motions given as plain data against ``task``; raises :class:`MotionFileError`
    listing every problem (``source: where: what``)."""
    reader = _Reader(source, task)
    motions = reader.read(data)
    if reader.problems:
        raise MotionFileError("\n".join(reader.problems))
    return motions


class _Reader:
    def __init__(self, source: str, task: Task) -> None:
        self.source = source
        self.task = task
        self.problems: list[str] = []
        self.humans = {name for name, agent in task.agents.items() if agent.kind == "human"}

    def problem(self, where: str, what: str) -> None:
        self.problems.append(f"{self.source}: {where}: {what}")

    def read(self, data: Any) -> TaskMotions:
        motions = TaskMotions(self.task.name, {}, {}, {}, self.source)
        if not isinstance(data, dict):
            self.problem("top level", "expected a mapping with task, actions, hyperarcs")
            return motions
        for key in sorted(set(data) - {"task", "actions", "hyperarcs"}):
            self.problem(str(key), "unknown key; known: task, actions, hyperarcs")
        if data.get("task") != self.task.name:
            self.problem("task", f"{data.get('task')!r} is not the task's name {self.task.name!r}")
        human_actions = self._human_actions()
        for action, primitives in self._mapping(data.get("actions", {}), "actions").items():
            if action not in self.task.actions or all(
                action not in found for found in human_actions.values()
            ):
                self.problem(f"actions.{action}", "not a human action of the task")
            motions.actions[action] = self._primitives(primitives, f"actions.{action}")
        hyperarcs = {hyperarc.name for hyperarc in self.task.hyperarcs}
        for name, entries in self._mapping(data.get("hyperarcs", {}), "hyperarcs").items():
            if name not in hyperarcs:
                self.problem(f"hyperarcs.{name}", "not a hyperarc of the task")
                continue
            robot_actions = self._robot_actions(name)
            for action, primitives in self._mapping(entries, f"hyperarcs.{name}").items():
                where = f"hyperarcs.{name}.{action}"
                found = self._primitives(primitives, where)
                if action in robot_actions:  # the person's part of a robot's handover
                    if any(primitive.kind not in HANDOVER_KINDS for primitive in found):
                        self.problem(where, "a robot's action takes receive or give only")
                    motions.robot[(name, action)] = found
                    continue
                if action not in human_actions[name]:
                    self.problem(where, "not an action of it")
                motions.hyperarcs[(name, action)] = found
        for name, actions in human_actions.items():
            for action in sorted(actions):
                if (name, action) not in motions.hyperarcs and action not in motions.actions:
                    self.problem(f"hyperarcs.{name}", f"no motion for its human action {action}")
        return motions

    def _robot_actions(self, hyperarc: str) -> set[str]:
        """The actions of ``hyperarc`` that only robots do."""
        (found,) = (h for h in self.task.hyperarcs if h.name == hyperarc)
        return {step.action for step in found.steps if not set(step.agents) & self.humans}

    def _human_actions(self) -> dict[str, set[str]]:
        return {
            hyperarc.name: {
                step.action for step in hyperarc.steps if set(step.agents) & self.humans
            }
            for hyperarc in self.task.hyperarcs
        }

    def _mapping(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict) or not all(isinstance(key, str) for key in value):
            self.problem(where, "expected a mapping of names")
            return {}
        return value

    def _primitives(self, value: Any, where: str) -> tuple[Primitive, ...]:
        if not isinstance(value, list) or not value:
            self.problem(where, "expected a non-empty list of primitives")
            return ()
        found = []
        for index, item in enumerate(value):
            primitive = self._primitive(item, f"{where}[{index}]")
            if primitive is not None:
                found.append(primitive)
        return tuple(found)

    def _primitive(self, item: Any, where: str) -> Primitive | None:
        kinds = [key for key in item if key in PRIMITIVE_KINDS] if isinstance(item, dict) else []
        if len(kinds) != 1:
            self.problem(where, f"expected a mapping with one of {', '.join(PRIMITIVE_KINDS)}")
            return None
        kind: PrimitiveKind = kinds[0]
        required, optional = _KEYS[kind]
        for key in sorted(set(item) - {kind} - required - optional, key=str):
            known = ", ".join(sorted(required | optional)) or "none"
            self.problem(f"{where}.{key}", f"unknown key for {kind}; known: {known}")
        for key in sorted(required - set(item)):
            self.problem(where, f"{kind} needs {key}")
        names = {key: item.get(key) for key in (kind, "seat", "tool") if item.get(key) is not None}
        for key, name in names.items():
            if not isinstance(name, str) or not name:
                self.problem(f"{where}.{key}", f"expected a name, got {name!r}")
                return None
        strokes = item.get("strokes", DEFAULT_STROKES)
        if isinstance(strokes, bool) or not isinstance(strokes, int):
            self.problem(f"{where}.strokes", f"expected a whole number, got {strokes!r}")
            return None
        if not 1 <= strokes <= MAX_STROKES:
            self.problem(f"{where}.strokes", f"must be in [1, {MAX_STROKES}], got {strokes}")
            return None
        keep = item.get("keep", False)
        if not isinstance(keep, bool):
            self.problem(f"{where}.keep", f"expected true or false, got {keep!r}")
            return None
        points: dict[str, tuple[float, float, float] | None] = {}
        for key, needs_tool in (("tip", True), ("handle", False)):
            value = item.get(key)
            points[key] = None
            if value is None:
                continue
            if (
                not isinstance(value, list)
                or len(value) != 3
                or not all(_finite(number) and abs(number) <= 1.0 for number in value)
            ):
                self.problem(f"{where}.{key}", f"expected [x, y, z] within 1 m, got {value!r}")
                return None
            if needs_tool != ("tool" in names):
                what = "a tip needs a tool" if needs_tool else "a handle is for driving by hand"
                self.problem(f"{where}.{key}", what)
                return None
            points[key] = (float(value[0]), float(value[1]), float(value[2]))
        if kind not in names or (kind == "place" and "seat" not in names):
            return None
        return Primitive(
            kind,
            names[kind],
            names.get("seat"),
            names.get("tool"),
            points["tip"],
            strokes,
            keep,
            points["handle"],
        )


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
