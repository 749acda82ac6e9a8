"""Where the console draws a task's AND/OR graph: nodes in rows by their depth from the root.

The root is on top; a node's row is the longest chain of hyperarcs from the root down to it
(a hyperarc leads from its parent node down to its children), so every hyperarc points down.
A hyperarc is drawn as a dot between its parent and its children. Positions are in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tandem.planner import Task

from .errors import ConsoleError

ARC_SPACING = 0.12
"""Horizontal distance between the dots of hyperarcs of the same parent (of the width)."""


@dataclass(frozen=True)
class GraphLayout:
    """A task's graph, placed.

    Attributes:
        task: Task name.
        root: Root node.
        nodes: Node name -> (x, y), y = 0 at the root, 1 at the deepest row.
        hyperarcs: Hyperarc name -> (parent, children, cost, actions "agent: action").
        arc_positions: Hyperarc name -> (x, y) of its dot.
    """

    task: str
    root: str
    nodes: dict[str, tuple[float, float]]
    hyperarcs: dict[str, tuple[str, tuple[str, ...], float, tuple[str, ...]]]
    arc_positions: dict[str, tuple[float, float]]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, for the page."""
        return {
            "task": self.task,
            "root": self.root,
            "nodes": [{"name": n, "x": x, "y": y} for n, (x, y) in self.nodes.items()],
            "hyperarcs": [
                {
                    "name": name,
                    "parent": parent,
                    "children": list(children),
                    "cost": cost,
                    "actions": list(actions),
                    "x": self.arc_positions[name][0],
                    "y": self.arc_positions[name][1],
                }
                for name, (parent, children, cost, actions) in self.hyperarcs.items()
            ],
        }


def layout_task(task: Task) -> GraphLayout:
    """Places ``task``'s nodes and hyperarcs; raises ConsoleError for a cycle (a task file
    the planner would refuse)."""
    below: dict[str, list[str]] = {node.name: [] for node in task.nodes}
    for arc in task.hyperarcs:
        below[arc.parent].extend(arc.children)
    depth: dict[str, int] = {}

    def visit(name: str, level: int, path: frozenset[str]) -> None:
        if name in path:
            raise ConsoleError(f"task {task.name}: the graph has a cycle through {name}")
        if depth.get(name, -1) >= level:
            return
        depth[name] = level
        for child in below[name]:
            visit(child, level + 1, path | {name})

    visit(task.root, 0, frozenset())
    deepest = max(depth.values(), default=0) + 1
    for node in task.nodes:  # nodes the root does not reach: a row of their own at the bottom
        depth.setdefault(node.name, deepest)
    rows: dict[int, list[str]] = {}
    for node in task.nodes:
        rows.setdefault(depth[node.name], []).append(node.name)
    last = max(rows) or 1
    nodes = {
        name: ((index + 1) / (len(row) + 1), level / last)
        for level, row in sorted(rows.items())
        for index, name in enumerate(row)
    }
    hyperarcs = {
        arc.name: (
            arc.parent,
            arc.children,
            arc.cost,
            tuple(f"{', '.join(step.agents)}: {step.action}" for step in arc.steps),
        )
        for arc in task.hyperarcs
    }
    siblings: dict[str, list[str]] = {}
    for arc in task.hyperarcs:
        siblings.setdefault(arc.parent, []).append(arc.name)
    arc_positions = {}
    for arc in task.hyperarcs:  # below the parent, siblings side by side
        ys = [nodes[child][1] for child in arc.children] or [nodes[arc.parent][1]]
        parent_x, parent_y = nodes[arc.parent]
        row = siblings[arc.parent]
        offset = (row.index(arc.name) - (len(row) - 1) / 2) * ARC_SPACING
        arc_positions[arc.name] = (
            round(parent_x + offset, 4),
            round((parent_y + min(ys)) / 2, 4),
        )
    return GraphLayout(task.name, task.root, nodes, hyperarcs, arc_positions)
