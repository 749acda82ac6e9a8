"""The cooperation state: which nodes are solved or consumed, and how far each hyperarc got.

A :class:`Situation` is an immutable value; every transition returns a new one, so the
planner can keep several of them side by side while an event is ambiguous.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from .graph import AgentKind, Task


class Dispatch(NamedTuple):
    """A robot step in progress: who does which step of which hyperarc."""

    agent: str
    hyperarc: int
    step: int


@dataclass(frozen=True, eq=False)
class Situation:
    """One consistent reading of what has happened so far.

    Attributes:
        solved: Per node. A node is solved if it started solved or a hyperarc into it is done.
        consumed: Per node: a done hyperarc used it, so nothing else can.
        done: Per hyperarc.
        blocked: Per hyperarc: its robot steps failed too often; never used again.
        progress: Hyperarc -> indices of its finished steps (unfinished hyperarcs only).
        committed: Hyperarcs a human has advanced: the plan assumes they will be finished.
        in_flight: Robot steps dispatched and not yet reported, one per robot agent.
        failures: (hyperarc, step) -> failed attempts so far.
    """

    task: Task
    solved: np.ndarray
    consumed: np.ndarray
    done: np.ndarray
    blocked: np.ndarray
    progress: Mapping[int, frozenset[int]]
    committed: frozenset[int]
    in_flight: Mapping[str, Dispatch]
    failures: Mapping[tuple[int, int], int]

    @classmethod
    def initial(cls, task: Task) -> Situation:
        """Nothing done yet: only the nodes marked solved are."""
        return cls(
            task=task,
            solved=np.array([node.solved for node in task.nodes], dtype=bool),
            consumed=np.zeros(len(task.nodes), dtype=bool),
            done=np.zeros(len(task.hyperarcs), dtype=bool),
            blocked=np.zeros(len(task.hyperarcs), dtype=bool),
            progress={},
            committed=frozenset(),
            in_flight={},
            failures={},
        )

    # --- queries ----------------------------------------------------------------------------

    def key(self) -> tuple:
        """Identifies the situation: equal keys, equal situations."""
        return (
            self.solved.tobytes(),
            self.consumed.tobytes(),
            self.blocked.tobytes(),
            tuple(sorted(self.progress.items(), key=lambda item: item[0])),
            tuple(sorted(self.committed)),
            tuple(sorted(self.in_flight.values())),
            tuple(sorted(self.failures.items())),
        )

    def is_active(self, hyperarc: int) -> bool:
        """Its parent is unsolved, it is not blocked, and every child is solved and unused."""
        task = self.task
        return (
            not self.solved[task.parent_of[hyperarc]]
            and not self.blocked[hyperarc]
            and all(self.solved[c] and not self.consumed[c] for c in task.children_of[hyperarc])
        )

    def node_label(self, node: int) -> str:
        """``consumed``, ``solved`` or ``unsolved``."""
        if self.consumed[node]:
            return "consumed"
        return "solved" if self.solved[node] else "unsolved"

    def hyperarc_label(self, hyperarc: int) -> str:
        """``done``, ``blocked``, ``active`` or ``inactive``."""
        if self.done[hyperarc]:
            return "done"
        if self.blocked[hyperarc]:
            return "blocked"
        return "active" if self.is_active(hyperarc) else "inactive"

    def pending_steps(self, hyperarc: int) -> list[int]:
        """Steps that may be done now: the next one if sequential, else any unfinished one."""
        finished = self.progress.get(hyperarc, frozenset())
        steps = self.task.hyperarcs[hyperarc].steps
        unfinished = [step for step in range(len(steps)) if step not in finished]
        if self.task.hyperarcs[hyperarc].sequential:
            return unfinished[:1]
        return unfinished

    def dispatched(self, hyperarc: int, step: int) -> str | None:
        """The agent doing ``step`` of ``hyperarc`` right now, if any."""
        for dispatch in self.in_flight.values():
            if (dispatch.hyperarc, dispatch.step) == (hyperarc, step):
                return dispatch.agent
        return None

    def started(self) -> list[int]:
        """Hyperarcs with finished or dispatched steps, in file order."""
        hyperarcs = set(self.progress) | {dispatch.hyperarc for dispatch in self.in_flight.values()}
        return sorted(hyperarcs)

    def busy(self) -> frozenset[str]:
        """Agents occupied by dispatched steps (including the arms a bimanual agent uses)."""
        agents = self.task.agents
        return frozenset().union(*(agents[agent].resources for agent in self.in_flight))

    def conflicts(self, first: int, second: int) -> bool:
        """Whether two hyperarcs cannot both be done: same parent, or a shared child."""
        task = self.task
        return task.parent_of[first] == task.parent_of[second] or not set(
            task.children_of[first]
        ).isdisjoint(task.children_of[second])

    def assuming_done(self, hyperarcs: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """(solved, consumed) as they will be once ``hyperarcs`` are done."""
        solved, consumed = self.solved.copy(), self.consumed.copy()
        for hyperarc in hyperarcs:
            solved[self.task.parent_of[hyperarc]] = True
            consumed[list(self.task.children_of[hyperarc])] = True
        return solved, consumed

    # --- transitions ------------------------------------------------------------------------

    def finish(self, hyperarc: int, step: int, agent: str) -> Situation:
        """``agent`` finished ``step``: progress, and completion once every step is finished.

        Other started hyperarcs that conflict with this one are reset (the latest event
        wins), and so is every started hyperarc that is no longer active.
        """
        in_flight = {
            name: dispatch
            for name, dispatch in self.in_flight.items()
            if (dispatch.hyperarc, dispatch.step) != (hyperarc, step)
        }
        finished = self.progress.get(hyperarc, frozenset()) | {step}
        progress = {**self.progress, hyperarc: finished}
        committed = self.committed
        if self.task.kind(agent) == AgentKind.HUMAN:
            committed = committed | {hyperarc}
        situation = replace(self, progress=progress, committed=committed, in_flight=in_flight)
        if len(finished) == len(self.task.hyperarcs[hyperarc].steps):
            situation = situation._complete(hyperarc)
        for other in situation.started():
            if other != hyperarc and (
                situation.conflicts(hyperarc, other) or not situation.is_active(other)
            ):
                situation = situation.reset(other)
        return situation

    def reset(self, hyperarc: int) -> Situation:
        """Forgets the progress of ``hyperarc``, and drops its dispatched steps."""
        return replace(
            self,
            progress={h: steps for h, steps in self.progress.items() if h != hyperarc},
            committed=self.committed - {hyperarc},
            in_flight={a: d for a, d in self.in_flight.items() if d.hyperarc != hyperarc},
            failures={k: n for k, n in self.failures.items() if k[0] != hyperarc},
        )

    def dispatch(self, agent: str, hyperarc: int, step: int) -> Situation:
        """``agent`` was sent to do ``step`` of ``hyperarc``."""
        return replace(self, in_flight={**self.in_flight, agent: Dispatch(agent, hyperarc, step)})

    def fail(self, hyperarc: int, step: int) -> tuple[Situation, bool]:
        """A robot attempt at ``step`` failed. Returns the new situation and whether the
        hyperarc is now blocked (its retries are used up; its progress is then dropped)."""
        attempts = self.failures.get((hyperarc, step), 0) + 1
        in_flight = {
            agent: dispatch
            for agent, dispatch in self.in_flight.items()
            if (dispatch.hyperarc, dispatch.step) != (hyperarc, step)
        }
        situation = replace(
            self, in_flight=in_flight, failures={**self.failures, (hyperarc, step): attempts}
        )
        if attempts <= self.task.hyperarcs[hyperarc].retries:
            return situation, False
        situation = situation.reset(hyperarc)
        blocked = situation.blocked.copy()
        blocked[hyperarc] = True
        return replace(situation, blocked=blocked), True

    def _complete(self, hyperarc: int) -> Situation:
        solved, consumed = self.assuming_done([hyperarc])
        done = self.done.copy()
        done[hyperarc] = True
        return replace(
            self,
            solved=solved,
            consumed=consumed,
            done=done,
            progress={h: steps for h, steps in self.progress.items() if h != hyperarc},
            committed=self.committed - {hyperarc},
            failures={k: n for k, n in self.failures.items() if k[0] != hyperarc},
        )
