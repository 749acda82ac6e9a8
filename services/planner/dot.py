"""Graphviz DOT drawing of a task, coloured by a planner state."""

from __future__ import annotations

import json

from .graph import Task
from .planner import PlannerSnapshot

NODE_FILL = {"solved": "palegreen", "consumed": "gray80", "unsolved": "white"}
HYPERARC_FILL = {"done": "palegreen", "blocked": "tomato", "active": "orange", "inactive": "white"}
PLAN_COLOUR = "blue"


def _quote(text: str) -> str:
    return json.dumps(text)  # a JSON string is a valid DOT string


def to_dot(task: Task, state: PlannerSnapshot | None = None) -> str:
    """The task as a DOT digraph: ellipses are nodes, boxes hyperarcs (children -> box ->
    parent). With ``state``: fills show labels, thick blue outlines the plan."""
    plan = set(() if state is None else state.plan)
    lines = [
        f"digraph {_quote(task.name)} {{",
        "  rankdir=BT;",
        '  node [fontname="Helvetica", style=filled];',
        "  edge [arrowsize=0.6];",
    ]
    for node in task.nodes:
        label = (
            ("solved" if node.solved else "unsolved") if state is None else (state.nodes[node.name])
        )
        peripheries = 2 if node.name == task.root else 1
        lines.append(
            f"  {_quote('n:' + node.name)} [label={_quote(node.name)}, shape=ellipse, "
            f"fillcolor={NODE_FILL[label]}, peripheries={peripheries}];"
        )
    for hyperarc in task.hyperarcs:
        label = "inactive" if state is None else state.hyperarcs[hyperarc.name]
        outline = f", color={PLAN_COLOUR}, penwidth=3" if hyperarc.name in plan else ""
        box = _quote("h:" + hyperarc.name)
        text = f"{hyperarc.name} ({hyperarc.cost:g})"
        lines.append(
            f"  {box} [label={_quote(text)}, shape=box, fontsize=10, "
            f"fillcolor={HYPERARC_FILL[label]}{outline}];"
        )
        edge_style = f" [color={PLAN_COLOUR}, penwidth=2]" if hyperarc.name in plan else ""
        for child in hyperarc.children:
            lines.append(f"  {_quote('n:' + child)} -> {box} [arrowhead=none]{edge_style};")
        lines.append(f"  {box} -> {_quote('n:' + hyperarc.parent)}{edge_style};")
    lines.append("}")
    return "\n".join(lines) + "\n"
