"""A fixed-order baseline: a task cut to the cheapest plan found at the start.

A robot whose planner runs the cut task follows that plan whatever the person does: an
action of any other hyperarc is out of context (null mode), and after the task's wait the
robot goes on with its plan. It is the baseline that adaptive cooperation is measured
against (``tandem demo --fixed-order``, ``tandem bench cooperation``).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from .errors import PlannerError
from .planner import Planner
from .taskfile import load_task

__all__ = ["cut_to_plan"]


def cut_to_plan(task_path: Path, out_path: Path) -> tuple[str, ...]:
    """Writes to ``out_path`` the task of ``task_path`` with only the hyperarcs of its
    cheapest plan from the start (and their nodes); returns that plan. Raises a
    :class:`PlannerError` when the task cannot be read or has no plan."""
    plan = Planner(load_task(task_path)).state().plan
    if not plan:
        raise PlannerError(f"{task_path}: no plan to fix the order to")
    document = yaml.safe_load(task_path.read_text())
    arcs = [arc for arc in document["hyperarcs"] if arc["name"] in plan]
    used = {document["root"]} | {arc["parent"] for arc in arcs}
    used |= {child for arc in arcs for child in arc["children"]}
    document["hyperarcs"] = arcs
    document["nodes"] = [node for node in document["nodes"] if node["name"] in used]
    document["description"] = (
        f"{document.get('description', '')} Cut to its cheapest plan from the start "
        f"({', '.join(plan)}): a fixed-order baseline."
    ).strip()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(yaml.safe_dump(document, sort_keys=False))
    load_task(out_path)  # what was written is a task
    return plan
