"""The task files shipped with Tandem, found wherever it is installed.

A task is named on the command line either by the name of a shipped task (``screwing``, the
paper's) or by a path to a YAML file, taken relative to the current folder.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["SHIPPED_TASKS", "find_task", "shipped_tasks"]

SHIPPED_TASKS = Path(__file__).with_name("tasks")
"""The folder of the shipped task files (package data)."""


def shipped_tasks() -> tuple[str, ...]:
    """Names of the shipped tasks, sorted."""
    return tuple(sorted(path.stem for path in SHIPPED_TASKS.glob("*.yaml")))


def find_task(reference: str | Path) -> Path:
    """The file of a task: a shipped one by its name, otherwise ``reference`` as a path.

    A name with no folder and no suffix that a shipped task has is that task; anything else
    is a path, relative to the current folder, whether or not it exists (the reader reports
    a missing file with its name).
    """
    text = str(reference)
    if "/" not in text and not text.endswith((".yaml", ".yml")):
        shipped = SHIPPED_TASKS / f"{text}.yaml"
        if shipped.is_file():
            return shipped
    return Path(reference)
