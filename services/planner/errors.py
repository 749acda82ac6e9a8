"""The planner's errors: one area error, :class:`PlannerError`, and the finer ones under it."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from tandem.errors import TandemError

if TYPE_CHECKING:
    from .taskfile import Problem

__all__ = ["JournalError", "PlannerError", "TaskError"]


class PlannerError(TandemError, ValueError):
    """A task, an events file or a journal the planner cannot use; the message says where."""


class TaskError(PlannerError):
    """A task that cannot be loaded; ``problems`` lists everything wrong with it."""

    def __init__(self, problems: Sequence[Problem]) -> None:
        self.problems = tuple(problems)
        super().__init__("\n".join(str(problem) for problem in problems))


class JournalError(PlannerError):
    """A journal cannot be used; the message names the file and line."""
