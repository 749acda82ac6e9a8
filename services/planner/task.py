"""The task model: an AND/OR graph of assembly states, its loader and its validation.

Nodes are assembly states; a hyperarc joins its children (AND) into its parent, and the
hyperarcs into one node are alternatives (OR). See ``docs/task-format.md``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from functools import cached_property
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from .yamlsource import Document, child_path, parse_yaml

Scalar = str | int | float | bool


class Problem(NamedTuple):
    """One thing wrong with a task file.

    Attributes:
        path: Where in the document (``hyperarcs[3].children[1]``; ``""`` for the whole file).
        message: What is wrong.
        source: File name (or ``<data>`` for a dict).
        line: 1-based line, when the YAML gives one.
    """

    path: str
    message: str
    source: str = "<data>"
    line: int | None = None

    @property
    def location(self) -> str:
        """``file:line: path`` (parts that are unknown are left out)."""
        place = self.source if self.line is None else f"{self.source}:{self.line}"
        return f"{place}: {self.path}" if self.path else place

    def __str__(self) -> str:
        return f"{self.location}: {self.message}"


class TaskError(Exception):
    """A task that cannot be loaded; ``problems`` lists everything wrong with it."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = tuple(problems)
        super().__init__("\n".join(str(problem) for problem in problems))


class AgentKind(StrEnum):
    HUMAN = "human"
    ROBOT = "robot"


@dataclass(frozen=True)
class Agent:
    """Who performs actions.

    Attributes:
        name: Agent name, as used in events.
        kind: Human or robot.
        uses: Other agents it occupies while acting (a bimanual agent uses both arms).
        parameters: Extra command parameters for the controller (e.g. ``arm: left``).
    """

    name: str
    kind: AgentKind
    uses: tuple[str, ...] = ()
    parameters: Mapping[str, Scalar] = field(default_factory=dict)

    @property
    def resources(self) -> frozenset[str]:
        """Agents that are busy while this one acts (itself included)."""
        return frozenset((self.name, *self.uses))


@dataclass(frozen=True)
class ActionMeaning:
    """What an action name means to the services.

    Attributes:
        gesture: Gesture label the activity recogniser reports for it (human actions).
        command: Controller command it is carried out with (robot actions).
        parameters: Command parameters (``object``, ``pose``, ...).
    """

    gesture: str | None = None
    command: str | None = None
    parameters: Mapping[str, Scalar] = field(default_factory=dict)


class Command(NamedTuple):
    """A controller command: its name and parameters (agent's merged with the action's)."""

    name: str
    parameters: dict[str, Scalar]


@dataclass(frozen=True)
class Step:
    """One action of a hyperarc and the agents allowed to do it (any one of them)."""

    action: str
    agents: tuple[str, ...]


@dataclass(frozen=True)
class Node:
    """An assembly state; ``solved`` ones are where the task starts from."""

    name: str
    cost: float = 0.0
    solved: bool = False


@dataclass(frozen=True)
class Hyperarc:
    """A transition that turns all its children into its parent by doing its steps.

    Attributes:
        retries: How often a failed robot step is retried before the hyperarc is blocked.
        sequential: Steps must be done in the listed order (otherwise in any order).
    """

    name: str
    parent: str
    children: tuple[str, ...]
    steps: tuple[Step, ...]
    cost: float = 0.0
    sequential: bool = True
    retries: int = 1


@dataclass(frozen=True)
class Task:
    """A validated task. Nodes and hyperarcs keep file order; indices below refer to it."""

    name: str
    root: str
    nodes: tuple[Node, ...]
    hyperarcs: tuple[Hyperarc, ...]
    agents: Mapping[str, Agent]
    actions: Mapping[str, ActionMeaning]
    description: str = ""
    source: str = "<data>"

    @cached_property
    def node_index(self) -> dict[str, int]:
        return {node.name: index for index, node in enumerate(self.nodes)}

    @cached_property
    def hyperarc_index(self) -> dict[str, int]:
        return {hyperarc.name: index for index, hyperarc in enumerate(self.hyperarcs)}

    @cached_property
    def root_index(self) -> int:
        return self.node_index[self.root]

    @cached_property
    def parent_of(self) -> tuple[int, ...]:
        """Parent node index of each hyperarc."""
        return tuple(self.node_index[hyperarc.parent] for hyperarc in self.hyperarcs)

    @cached_property
    def children_of(self) -> tuple[tuple[int, ...], ...]:
        """Child node indices of each hyperarc, in listed order."""
        return tuple(
            tuple(self.node_index[child] for child in hyperarc.children)
            for hyperarc in self.hyperarcs
        )

    @cached_property
    def into(self) -> tuple[tuple[int, ...], ...]:
        """Hyperarc indices into each node, in file order."""
        into: list[list[int]] = [[] for _ in self.nodes]
        for index, parent in enumerate(self.parent_of):
            into[parent].append(index)
        return tuple(tuple(hyperarcs) for hyperarcs in into)

    def kind(self, agent: str) -> AgentKind:
        """Whether ``agent`` is a human or a robot."""
        return self.agents[agent].kind

    def gesture(self, action: str) -> str | None:
        """The gesture label of ``action``, if the vocabulary gives one."""
        meaning = self.actions.get(action)
        return None if meaning is None else meaning.gesture

    def command(self, agent: str, action: str) -> Command | None:
        """The controller command for ``agent`` doing ``action``, if the vocabulary gives one."""
        meaning = self.actions.get(action)
        if meaning is None or meaning.command is None:
            return None
        return Command(meaning.command, {**self.agents[agent].parameters, **meaning.parameters})


def load_task(path: str | Path) -> Task:
    """Loads and validates a task file; raises :class:`TaskError` listing every problem."""
    task, problems = _load(Path(path))
    if task is None:
        raise TaskError(problems)
    return task


def check_task(path: str | Path) -> list[Problem]:
    """Every problem of a task file (empty when it is valid)."""
    return _load(Path(path))[1]


def task_from_dict(data: Mapping[str, Any], source: str = "<data>") -> Task:
    """Validates a task given as plain data (as parsed from YAML); raises :class:`TaskError`."""
    task, problems = _Reader(source, {}).read(data)
    if task is None:
        raise TaskError(problems)
    return task


def task_from_yaml(text: str, source: str = "<yaml>") -> Task:
    """Validates a task given as YAML text; raises :class:`TaskError`."""
    task, problems = _parse(text, source)
    if task is None:
        raise TaskError(problems)
    return task


def _load(path: Path) -> tuple[Task | None, list[Problem]]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        return None, [Problem("", f"cannot read the file: {error}", str(path))]
    return _parse(text, str(path))


def _parse(text: str, source: str) -> tuple[Task | None, list[Problem]]:
    try:
        document = parse_yaml(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        line = None if mark is None else mark.line + 1
        reason = getattr(error, "problem", None) or str(error)
        return None, [Problem("", f"not valid YAML: {reason}", source, line)]
    return _Reader(source, document.lines).read(document.data, document)


_TOP_KEYS = ("name", "description", "root", "agents", "actions", "nodes", "hyperarcs")
_NODE_KEYS = ("name", "cost", "solved")
_HYPERARC_KEYS = ("name", "parent", "children", "cost", "sequential", "retries", "actions")
_STEP_KEYS = ("action", "agent")
_AGENT_KEYS = ("kind", "uses")


def _is_name(value: object) -> bool:
    return isinstance(value, str) and bool(value.strip())


def _is_scalar(value: object) -> bool:
    return isinstance(value, Scalar) and not (isinstance(value, float) and not math.isfinite(value))


def _inferred_kind(agent: str) -> AgentKind:
    return AgentKind.HUMAN if agent.lower().startswith("human") else AgentKind.ROBOT


class _Reader:
    """Reads one task document, collecting every problem instead of stopping at the first."""

    def __init__(self, source: str, lines: Mapping[str, int]) -> None:
        self.source = source
        self.lines = lines
        self.problems: list[Problem] = []

    def problem(self, path: str, message: str) -> None:
        line = self.lines.get(path)
        parent = path
        while line is None and parent:
            parent = (
                parent.rpartition("[")[0] if parent.endswith("]") else parent.rpartition(".")[0]
            )
            line = self.lines.get(parent)
        self.problems.append(Problem(path, message, self.source, line))

    def read(
        self, data: object, document: Document | None = None
    ) -> tuple[Task | None, list[Problem]]:
        for path in () if document is None else document.duplicate_keys:
            self.problem(path, "key given more than once")
        if not isinstance(data, Mapping):
            self.problem("", "a task file must be a mapping with name, root, nodes and hyperarcs")
            return None, self.problems
        self.unknown_keys(data, "", _TOP_KEYS)
        name = self.name_field(data, "", "name")
        description = data.get("description", "")
        if not isinstance(description, str):
            self.problem("description", "must be text")
            description = ""
        agents = self.read_agents(data.get("agents"))
        actions = self.read_vocabulary(data.get("actions"))
        nodes = self.read_nodes(data.get("nodes"))
        hyperarcs = self.read_hyperarcs(data.get("hyperarcs"), nodes, agents, actions)
        root = self.name_field(data, "", "root")
        if root is not None and nodes and root not in nodes:
            self.problem("root", f"unknown node {root!r}")
        if agents is None:
            agents = {
                agent: Agent(agent, _inferred_kind(agent))
                for hyperarc in hyperarcs
                for step in hyperarc.steps
                for agent in step.agents
            }
        self.check_vocabulary_use(hyperarcs, agents, actions or {})
        self.check_graph(root, nodes, hyperarcs)
        if self.problems or root is None or name is None:
            return None, self.problems
        task = Task(
            name=name,
            root=root,
            nodes=tuple(nodes.values()),
            hyperarcs=tuple(hyperarcs),
            agents=agents,
            actions=actions or {},
            description=description.strip(),
            source=self.source,
        )
        return task, self.problems

    # --- fields -----------------------------------------------------------------------------

    def unknown_keys(self, data: Mapping[Any, Any], path: str, known: tuple[str, ...]) -> None:
        for key in data:
            if key not in known:
                self.problem(
                    child_path(path, str(key)), f"unknown key {key!r} (known: {', '.join(known)})"
                )

    def mapping_items(self, value: object, path: str, what: str) -> Iterator[tuple[int, Any]]:
        if value is None:
            self.problem(path, f"missing: a list of {what}")
            return
        if not isinstance(value, list):
            self.problem(path, f"must be a list of {what}")
            return
        for index, item in enumerate(value):
            item_path = child_path(path, index)
            if isinstance(item, Mapping):
                yield index, item
            else:
                self.problem(item_path, f"must be a mapping (one of the {what})")

    def name_field(self, data: Mapping[str, Any], path: str, key: str) -> str | None:
        value = data.get(key)
        if value is None:
            self.problem(child_path(path, key) if path else key, "missing")
            return None
        if not _is_name(value):
            self.problem(child_path(path, key), "must be a non-empty name")
            return None
        return value

    def cost_field(self, data: Mapping[str, Any], path: str) -> float:
        value = data.get("cost", 0)
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.problem(child_path(path, "cost"), f"must be a number, not {value!r}")
            return 0.0
        if not math.isfinite(value) or value < 0:
            self.problem(child_path(path, "cost"), f"must be finite and not negative, not {value}")
            return 0.0
        return float(value)

    def bool_field(self, data: Mapping[str, Any], path: str, key: str, default: bool) -> bool:
        value = data.get(key, default)
        if not isinstance(value, bool):
            self.problem(child_path(path, key), f"must be true or false, not {value!r}")
            return default
        return value

    def names_field(self, value: object, path: str) -> tuple[str, ...]:
        """A name or a non-empty list of distinct names."""
        names = [value] if isinstance(value, str) else value
        if not isinstance(names, list) or not names:
            self.problem(path, "must be a name or a non-empty list of names")
            return ()
        result: list[str] = []
        for index, name in enumerate(names):
            item_path = path if isinstance(value, str) else child_path(path, index)
            if not _is_name(name):
                self.problem(item_path, f"must be a non-empty name, not {name!r}")
            elif name in result:
                self.problem(item_path, f"{name!r} is listed twice")
            else:
                result.append(name)
        return tuple(result)

    def parameters(self, data: Mapping[str, Any], path: str, known: tuple[str, ...]) -> dict:
        parameters = {}
        for key, value in data.items():
            if key in known:
                continue
            if not isinstance(key, str) or not _is_scalar(value):
                self.problem(child_path(path, str(key)), "parameters must be plain values")
            else:
                parameters[key] = value
        return parameters

    # --- sections ---------------------------------------------------------------------------

    def read_agents(self, section: object) -> dict[str, Agent] | None:
        if section is None:
            return None
        if not isinstance(section, Mapping):
            self.problem("agents", "must map agent names to {kind: human | robot}")
            return {}
        agents: dict[str, Agent] = {}
        for name, entry in section.items():
            path = child_path("agents", str(name))
            if not _is_name(name):
                self.problem(path, "agent names must be non-empty names")
                continue
            if not isinstance(entry, Mapping):
                self.problem(path, "must be a mapping like {kind: robot}")
                continue
            kind = entry.get("kind")
            if kind not in tuple(AgentKind):
                self.problem(child_path(path, "kind"), f"must be human or robot, not {kind!r}")
                continue
            uses = ()
            if "uses" in entry:
                uses = self.names_field(entry["uses"], child_path(path, "uses"))
            parameters = self.parameters(entry, path, _AGENT_KEYS)
            agents[name] = Agent(name, AgentKind(kind), uses, parameters)
        for agent in agents.values():
            for index, used in enumerate(agent.uses):
                used_path = child_path(child_path(child_path("agents", agent.name), "uses"), index)
                other = agents.get(used)
                if other is None:
                    self.problem(used_path, f"unknown agent {used!r}")
                elif used == agent.name or other.kind != AgentKind.ROBOT:
                    self.problem(used_path, "must name another robot agent")
                elif agent.kind != AgentKind.ROBOT:
                    self.problem(used_path, "only robot agents use other agents")
        return agents

    def read_vocabulary(self, section: object) -> dict[str, ActionMeaning] | None:
        if section is None:
            return None
        if not isinstance(section, Mapping):
            self.problem("actions", "must map action names to {gesture: ...} or {command: ...}")
            return {}
        vocabulary: dict[str, ActionMeaning] = {}
        for name, entry in section.items():
            path = child_path("actions", str(name))
            if not _is_name(name):
                self.problem(path, "action names must be non-empty names")
                continue
            if not isinstance(entry, Mapping):
                self.problem(path, "must be a mapping like {gesture: pick_up} or {command: grasp}")
                continue
            gesture, command = entry.get("gesture"), entry.get("command")
            for key, value in (("gesture", gesture), ("command", command)):
                if value is not None and not _is_name(value):
                    self.problem(child_path(path, key), "must be a non-empty name")
            if gesture is None and command is None:
                self.problem(path, "needs a gesture (human action) or a command (robot action)")
            if command is None:
                self.unknown_keys(entry, path, ("gesture",))
                parameters = {}
            else:
                parameters = self.parameters(entry, path, ("gesture", "command"))
            vocabulary[name] = ActionMeaning(gesture, command, parameters)
        return vocabulary

    def read_nodes(self, section: object) -> dict[str, Node]:
        nodes: dict[str, Node] = {}
        for index, entry in self.mapping_items(section, "nodes", "nodes"):
            path = child_path("nodes", index)
            self.unknown_keys(entry, path, _NODE_KEYS)
            name = self.name_field(entry, path, "name")
            cost = self.cost_field(entry, path)
            solved = self.bool_field(entry, path, "solved", False)
            if name is None:
                continue
            if name in nodes:
                self.problem(child_path(path, "name"), f"duplicate node name {name!r}")
                continue
            nodes[name] = Node(name, cost, solved)
        return nodes

    def read_hyperarcs(
        self,
        section: object,
        nodes: Mapping[str, Node],
        agents: Mapping[str, Agent] | None,
        vocabulary: Mapping[str, ActionMeaning] | None,
    ) -> list[Hyperarc]:
        hyperarcs: list[Hyperarc] = []
        names: set[str] = set()
        for index, entry in self.mapping_items(section, "hyperarcs", "hyperarcs"):
            path = child_path("hyperarcs", index)
            self.unknown_keys(entry, path, _HYPERARC_KEYS)
            name = self.name_field(entry, path, "name")
            if name is not None and name in names:
                self.problem(child_path(path, "name"), f"duplicate hyperarc name {name!r}")
                name = None
            parent = self.name_field(entry, path, "parent")
            if parent is not None and parent not in nodes:
                self.problem(child_path(path, "parent"), f"unknown node {parent!r}")
                parent = None
            elif parent is not None and nodes[parent].solved:
                self.problem(
                    child_path(path, "parent"),
                    f"hyperarc into {parent!r}, which is marked solved (a leaf)",
                )
            children = self.read_children(entry.get("children"), path, nodes, parent)
            cost = self.cost_field(entry, path)
            sequential = self.bool_field(entry, path, "sequential", True)
            retries = entry.get("retries", 1)
            if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
                self.problem(
                    child_path(path, "retries"), f"must be a whole number >= 0, not {retries!r}"
                )
                retries = 1
            steps = self.read_steps(entry.get("actions"), path, agents, vocabulary)
            if name is None or parent is None or children is None or not steps:
                continue
            names.add(name)
            hyperarcs.append(Hyperarc(name, parent, children, steps, cost, sequential, retries))
        return hyperarcs

    def read_children(
        self, value: object, path: str, nodes: Mapping[str, Node], parent: str | None
    ) -> tuple[str, ...] | None:
        children_path = child_path(path, "children")
        if not isinstance(value, list) or not value:
            self.problem(children_path, "must be a non-empty list of node names")
            return None
        children: list[str] = []
        for index, child in enumerate(value):
            child_at = child_path(children_path, index)
            if not _is_name(child):
                self.problem(child_at, f"must be a node name, not {child!r}")
            elif child not in nodes:
                self.problem(child_at, f"unknown node {child!r}")
            elif child in children:
                self.problem(child_at, f"{child!r} is listed twice")
            elif child == parent:
                self.problem(child_at, f"cycle: {child!r} is its own child")
            else:
                children.append(child)
                continue
            return None
        return tuple(children)

    def read_steps(
        self,
        value: object,
        path: str,
        agents: Mapping[str, Agent] | None,
        vocabulary: Mapping[str, ActionMeaning] | None,
    ) -> tuple[Step, ...]:
        actions_path = child_path(path, "actions")
        if value is None or value == []:
            self.problem(actions_path, "a hyperarc needs at least one action")
            return ()
        steps: list[Step] = []
        for index, entry in self.mapping_items(value, actions_path, "actions"):
            step_path = child_path(actions_path, index)
            self.unknown_keys(entry, step_path, _STEP_KEYS)
            action = self.name_field(entry, step_path, "action")
            if action is not None and vocabulary is not None and action not in vocabulary:
                self.problem(child_path(step_path, "action"), f"unknown action {action!r}")
            if "agent" not in entry:
                self.problem(child_path(step_path, "agent"), "missing")
                continue
            names = self.names_field(entry["agent"], child_path(step_path, "agent"))
            for position, agent in enumerate(names):
                if agents is not None and agent not in agents:
                    agent_path = child_path(step_path, "agent")
                    if not isinstance(entry["agent"], str):
                        agent_path = child_path(agent_path, position)
                    self.problem(agent_path, f"unknown agent {agent!r}")
            if action is not None and names:
                steps.append(Step(action, names))
        return tuple(steps)

    # --- whole-task checks ------------------------------------------------------------------

    def check_vocabulary_use(
        self,
        hyperarcs: list[Hyperarc],
        agents: Mapping[str, Agent],
        vocabulary: Mapping[str, ActionMeaning],
    ) -> None:
        """Every action a human may do has a gesture, every robot action a command."""
        if not vocabulary:
            return
        for index, hyperarc in enumerate(hyperarcs):
            for position, step in enumerate(hyperarc.steps):
                meaning = vocabulary.get(step.action)
                if meaning is None:
                    continue
                kinds = {agents[agent].kind for agent in step.agents if agent in agents}
                path = child_path(child_path(child_path("hyperarcs", index), "actions"), position)
                if AgentKind.HUMAN in kinds and meaning.gesture is None:
                    self.problem(path, f"a human does {step.action!r} but it has no gesture")
                if AgentKind.ROBOT in kinds and meaning.command is None:
                    self.problem(path, f"a robot does {step.action!r} but it has no command")

    def check_graph(
        self, root: str | None, nodes: Mapping[str, Node], hyperarcs: list[Hyperarc]
    ) -> None:
        """Cycles; then, if all else is well, nodes nothing produces and an unreachable root."""
        for component in _cycles(nodes, hyperarcs):
            first = next(
                index
                for index, hyperarc in enumerate(hyperarcs)
                if hyperarc.parent in component and any(c in component for c in hyperarc.children)
            )
            self.problem(
                child_path("hyperarcs", first),
                "cycle through nodes " + ", ".join(name for name in nodes if name in component),
            )
        if self.problems or root is None:
            return
        produced = {hyperarc.parent for hyperarc in hyperarcs}
        for index, node in enumerate(nodes.values()):
            if not node.solved and node.name not in produced:
                self.problem(
                    child_path("nodes", index),
                    f"{node.name!r} is not solved and no hyperarc leads to it "
                    "(mark it `solved: true` if the task starts with it)",
                )
        reachable = {name for name, node in nodes.items() if node.solved}
        changed = True
        while changed:
            changed = False
            for hyperarc in hyperarcs:
                if hyperarc.parent not in reachable and reachable.issuperset(hyperarc.children):
                    reachable.add(hyperarc.parent)
                    changed = True
        if root not in reachable:
            self.problem("root", f"root {root!r} cannot be solved from the solved nodes")


def _cycles(nodes: Mapping[str, Node], hyperarcs: list[Hyperarc]) -> list[set[str]]:
    """Strongly connected components with more than one node (Tarjan, iterative)."""
    edges: dict[str, list[str]] = {name: [] for name in nodes}
    for hyperarc in hyperarcs:
        edges[hyperarc.parent].extend(hyperarc.children)
    order: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []
    for start in nodes:
        if start in order:
            continue
        work = [(start, 0)]
        while work:
            name, position = work.pop()
            if position == 0:
                order[name] = low[name] = len(order)
                stack.append(name)
                on_stack.add(name)
            successors = edges[name]
            if position < len(successors):
                work.append((name, position + 1))
                successor = successors[position]
                if successor not in order:
                    work.append((successor, 0))
                elif successor in on_stack:
                    low[name] = min(low[name], order[successor])
                continue
            if low[name] == order[name]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == name:
                        break
                if len(component) > 1:
                    components.append(component)
            if work:
                caller = work[-1][0]
                low[caller] = min(low[caller], low[name])
    return components
