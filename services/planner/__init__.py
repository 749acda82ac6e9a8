"""The AND/OR-graph cooperation planner (Darvish et al.): task model, optimal completion,
event matching with hypotheses, and the cooperation around them (journal, dispatch, faults).
A library; the Zenoh service (``service.py``) is an adapter over :class:`Cooperation`.

Names are imported on first use, so that a command needs only the modules it uses
(``tandem graph`` never loads the bus contracts)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from tandem.lazy import lazy_getattr

if TYPE_CHECKING:
    from .cooperation import Cooperation, Publication
    from .errors import JournalError, PlannerError, TaskError
    from .graph import (
        ActionMeaning,
        Agent,
        AgentKind,
        Command,
        Hyperarc,
        HyperarcStep,
        Node,
        Settings,
        Task,
    )
    from .journal import (
        CancelRecord,
        ClearRecord,
        DispatchRecord,
        FeedbackRecord,
        GestureRecord,
        Journal,
        Record,
    )
    from .planner import (
        MAX_HYPOTHESES,
        Event,
        HistoryEntry,
        Mode,
        Outcome,
        PlannedAction,
        Planner,
        PlannerSnapshot,
        Result,
    )
    from .search import Completion, CompletionSearch, Deadline
    from .shipped import find_task, shipped_tasks
    from .taskfile import Problem, check_task, load_task, task_from_dict, task_from_yaml

_MODULES = {
    "Cooperation": "cooperation",
    "Publication": "cooperation",
    "JournalError": "errors",
    "PlannerError": "errors",
    "TaskError": "errors",
    "ActionMeaning": "graph",
    "Agent": "graph",
    "AgentKind": "graph",
    "Command": "graph",
    "Hyperarc": "graph",
    "HyperarcStep": "graph",
    "Node": "graph",
    "Settings": "graph",
    "Task": "graph",
    "CancelRecord": "journal",
    "ClearRecord": "journal",
    "DispatchRecord": "journal",
    "FeedbackRecord": "journal",
    "GestureRecord": "journal",
    "Journal": "journal",
    "Record": "journal",
    "MAX_HYPOTHESES": "planner",
    "Event": "planner",
    "HistoryEntry": "planner",
    "Mode": "planner",
    "Outcome": "planner",
    "PlannedAction": "planner",
    "Planner": "planner",
    "PlannerSnapshot": "planner",
    "Result": "planner",
    "Completion": "search",
    "CompletionSearch": "search",
    "Deadline": "search",
    "find_task": "shipped",
    "shipped_tasks": "shipped",
    "Problem": "taskfile",
    "check_task": "taskfile",
    "load_task": "taskfile",
    "task_from_dict": "taskfile",
    "task_from_yaml": "taskfile",
}
"""Public name -> the module that defines it."""


__getattr__ = lazy_getattr(__name__, _MODULES)


__all__ = [
    "MAX_HYPOTHESES",
    "ActionMeaning",
    "Agent",
    "AgentKind",
    "CancelRecord",
    "ClearRecord",
    "Command",
    "Completion",
    "CompletionSearch",
    "Cooperation",
    "Deadline",
    "DispatchRecord",
    "Event",
    "FeedbackRecord",
    "GestureRecord",
    "HistoryEntry",
    "Hyperarc",
    "HyperarcStep",
    "Journal",
    "JournalError",
    "Mode",
    "Node",
    "Outcome",
    "PlannedAction",
    "Planner",
    "PlannerError",
    "PlannerSnapshot",
    "Problem",
    "Publication",
    "Record",
    "Result",
    "Settings",
    "Task",
    "TaskError",
    "check_task",
    "find_task",
    "load_task",
    "shipped_tasks",
    "task_from_dict",
    "task_from_yaml",
]
