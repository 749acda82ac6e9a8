"""The cooperation planner: matches events to hyperarcs, keeps hypotheses, replans.

See ``docs/planner.md`` for the semantics: matching, ambiguity, commitment to what the
human started, cancellation, retries and modes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Any, NamedTuple

from .graph import AgentKind, Task
from .search import CompletionSearch
from .state import Dispatch, Situation

MAX_HYPOTHESES = 64
"""Default bound on the readings kept while events are ambiguous."""


class Event(NamedTuple):
    """An agent finished an action.

    Attributes:
        agent: Who did it.
        action: The action name, or the gesture label the vocabulary gives it.
        hyperarc: Only match this hyperarc (optional; a dispatched step is matched anyway).
    """

    agent: str
    action: str
    hyperarc: str | None = None


class PlannedAction(NamedTuple):
    """An action the plan asks for: who, what, and for which hyperarc."""

    agent: str
    action: str
    hyperarc: str


class Result(StrEnum):
    APPLIED = "applied"  # the event fitted exactly one reading
    AMBIGUOUS = "ambiguous"  # it fitted several: they are all kept
    RESOLVED = "resolved"  # it left one of several readings
    OUT_OF_CONTEXT = "out_of_context"  # it fitted none: nothing changed (null mode)
    REJECTED = "rejected"  # not accepted: nothing changed
    STARTED = "started"  # a robot step was dispatched
    RETRIED = "retried"  # a robot step failed and will be offered again
    BLOCKED = "blocked"  # a robot step failed for the last time: its hyperarc is blocked


class Mode(StrEnum):
    NORMAL = "normal"
    NULL = "null"  # the last event was out of context: the robot waits for one that fits
    AMBIGUOUS = "ambiguous"  # several readings: the robot waits for one to remain
    STUCK = "stuck"  # no completion can solve the root any more


class Outcome(NamedTuple):
    """What an event did.

    Attributes:
        result: See :class:`Result`.
        reason: One line for people.
        cancelled: Dispatched robot actions that no reading needs any more: stop them.
        hyperarcs: Hyperarcs the event was applied to (several when ambiguous).
    """

    result: Result
    reason: str
    cancelled: tuple[PlannedAction, ...] = ()
    hyperarcs: tuple[str, ...] = ()


class HistoryEntry(NamedTuple):
    """One call of apply, start or fail, and its result."""

    agent: str
    action: str
    result: Result


class Plan(NamedTuple):
    """The plan of one reading.

    Attributes:
        hyperarcs: Hyperarc indices still to finish, in executable order.
        remaining_cost: Cost of finishing them (``None`` when the root cannot be solved).
        reason: Why there is no plan, when there is none.
    """

    hyperarcs: tuple[int, ...]
    remaining_cost: float | None
    reason: str = ""


class _Hypothesis(NamedTuple):
    situation: Situation
    plan: Plan


@dataclass(frozen=True)
class PlannerSnapshot:
    """A snapshot of the planner. Labels and progress are those of the first (cheapest)
    reading; ``hypotheses`` tells how many readings there are.

    Attributes:
        remaining_cost: Cost of the plan (``None`` when stuck).
        spent_cost: Cost of the hyperarcs done so far (and of the nodes they solved).
        plan: Hyperarc names still to finish, in executable order.
        next: Robot actions to dispatch now (normal mode only) and human actions the plan
            suggests; while ambiguous, the human actions that would tell the readings apart.
        nodes: Node name -> ``solved``, ``consumed`` or ``unsolved``.
        hyperarcs: Hyperarc name -> ``done``, ``blocked``, ``active`` or ``inactive``.
        progress: Hyperarc name -> indices of its finished actions (started ones only).
        in_flight: Dispatched robot actions not yet reported.
        events: Every apply, start and fail so far, with its result.
        reason: Why the mode is what it is (empty in normal mode).
    """

    task: str
    solved: bool
    mode: Mode
    remaining_cost: float | None
    spent_cost: float
    plan: tuple[str, ...]
    next: tuple[PlannedAction, ...]
    hypotheses: int
    nodes: dict[str, str]
    hyperarcs: dict[str, str]
    progress: dict[str, tuple[int, ...]]
    in_flight: tuple[PlannedAction, ...]
    events: tuple[HistoryEntry, ...]
    reason: str

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON- and msgpack-able data."""
        return {
            "task": self.task,
            "solved": self.solved,
            "mode": str(self.mode),
            "remaining_cost": self.remaining_cost,
            "spent_cost": self.spent_cost,
            "plan": list(self.plan),
            "next": [action._asdict() for action in self.next],
            "hypotheses": self.hypotheses,
            "nodes": dict(self.nodes),
            "hyperarcs": dict(self.hyperarcs),
            "progress": {name: list(steps) for name, steps in self.progress.items()},
            "in_flight": [action._asdict() for action in self.in_flight],
            "events": [
                {"agent": e.agent, "action": e.action, "result": str(e.result)} for e in self.events
            ],
            "reason": self.reason,
        }


class Planner:
    """The planner of one task run. Deterministic: the same calls give the same states."""

    def __init__(self, task: Task, *, max_hypotheses: int = MAX_HYPOTHESES) -> None:
        self.task = task
        self.max_hypotheses = max_hypotheses
        self._search = CompletionSearch(task)
        self._steps_by_label = _steps_by_label(task)
        self._hypotheses = [self._replan(Situation.initial(task))]
        self._history: list[HistoryEntry] = []
        self._null_reason = ""
        self._ambiguity = ""

    # --- inputs -----------------------------------------------------------------------------

    def apply(self, event: Event) -> Outcome:
        """An agent finished an action (a human gesture, or a robot reporting success)."""
        if event.agent not in self.task.agents:
            return self._record(event, Outcome(Result.REJECTED, f"unknown agent {event.agent!r}"))
        successors: dict[tuple, tuple[_Hypothesis, str]] = {}
        completed: set[Dispatch] = set()
        for hypothesis in self._hypotheses:
            for hyperarc, step in self._matches(hypothesis.situation, event):
                successor = self._replan(hypothesis.situation.finish(hyperarc, step, event.agent))
                name = self.task.hyperarcs[hyperarc].name
                successors.setdefault(successor.situation.key(), (successor, name))
                completed.add(Dispatch(event.agent, hyperarc, step))
        said = f"{event.action} by {event.agent}"
        if not successors:
            self._null_reason = f"{said}: no active hyperarc expects it next"
            return self._record(event, Outcome(Result.OUT_OF_CONTEXT, self._null_reason))
        if len(successors) > self.max_hypotheses:
            reason = (
                f"{said}: ambiguous overflow, {len(successors)} readings exceed the limit of "
                f"{self.max_hypotheses}"
            )
            return self._record(event, Outcome(Result.REJECTED, reason))
        before = len(self._hypotheses)
        cancelled = self._replace([successor for successor, _ in successors.values()], completed)
        names = tuple(dict.fromkeys(name for _, name in successors.values()))
        self._null_reason = ""
        if len(successors) > 1:
            self._ambiguity = f"{said} fits {' or '.join(names)}"
            result, reason = Result.AMBIGUOUS, self._ambiguity
        else:
            result = Result.RESOLVED if before > 1 else Result.APPLIED
            reason = f"{said} on {names[0]}"
        return self._record(event, Outcome(result, reason, cancelled, names))

    def start(self, action: PlannedAction) -> Outcome:
        """A robot action from :meth:`state`'s ``next`` was dispatched: its agent is busy."""
        said = f"{action.action} by {action.agent} on {action.hyperarc}"
        if self.mode != Mode.NORMAL:
            reason = f"{said}: the robot waits in {self.mode} mode"
            return self._record(action, Outcome(Result.REJECTED, reason))
        hypothesis = self._hypotheses[0]
        for candidate, step in self._next_steps(hypothesis):
            if candidate == action and self.task.kind(action.agent) == AgentKind.ROBOT:
                hyperarc = self.task.hyperarc_index[action.hyperarc]
                situation = hypothesis.situation.dispatch(action.agent, hyperarc, step)
                self._hypotheses = [_Hypothesis(situation, hypothesis.plan)]
                return self._record(action, Outcome(Result.STARTED, f"{said}: started"))
        reason = f"{said} is not a robot action the plan asks for now"
        return self._record(action, Outcome(Result.REJECTED, reason))

    def fail(self, event: Event, reason: str = "") -> Outcome:
        """A robot action failed: it is offered again until its hyperarc's retries are used
        up; then the hyperarc is blocked and the plan goes around it."""
        successors: dict[tuple, _Hypothesis] = {}
        completed: set[Dispatch] = set()
        messages: list[str] = []
        blocked = False
        for hypothesis in self._hypotheses:
            target = self._failed_step(hypothesis, event)
            if target is None:
                successors.setdefault(hypothesis.situation.key(), hypothesis)
                continue
            hyperarc, step = target
            situation, now_blocked = hypothesis.situation.fail(hyperarc, step)
            successor = self._replan(situation)
            successors.setdefault(successor.situation.key(), successor)
            completed.add(Dispatch(event.agent, hyperarc, step))
            blocked |= now_blocked
            spec = self.task.hyperarcs[hyperarc]
            attempts = hypothesis.situation.failures.get(target, 0) + 1
            messages.append(
                f"{spec.name} blocked after {attempts} failed attempts"
                if now_blocked
                else f"retry {attempts} of {spec.retries} on {spec.name}"
            )
        said = f"{event.action} by {event.agent} failed" + (f" ({reason})" if reason else "")
        if not completed:
            return self._record(
                event, Outcome(Result.REJECTED, f"{said}: no such action is in progress")
            )
        cancelled = self._replace(list(successors.values()), completed)
        result = Result.BLOCKED if blocked else Result.RETRIED
        names = tuple(self.task.hyperarcs[d.hyperarc].name for d in sorted(completed))
        return self._record(
            event,
            Outcome(result, f"{said}: {'; '.join(dict.fromkeys(messages))}", cancelled, names),
        )

    def withdraw(self, event: Event, reason: str = "") -> Outcome:
        """A dispatched robot action did not happen through no fault of its own (the robot's
        state was unavailable): it is offered again and no retry is used up."""
        successors: dict[tuple, _Hypothesis] = {}
        completed: set[Dispatch] = set()
        for hypothesis in self._hypotheses:
            target = self._failed_step(hypothesis, event)
            situation = hypothesis.situation
            if target is not None:
                in_flight = {
                    agent: dispatch
                    for agent, dispatch in situation.in_flight.items()
                    if (dispatch.hyperarc, dispatch.step) != target
                }
                situation = replace(situation, in_flight=in_flight)
                completed.add(Dispatch(event.agent, *target))
            successor = self._replan(situation) if target is not None else hypothesis
            successors.setdefault(successor.situation.key(), successor)
        said = f"{event.action} by {event.agent} withdrawn" + (f" ({reason})" if reason else "")
        if not completed:
            return self._record(
                event, Outcome(Result.REJECTED, f"{said}: no such action is in progress")
            )
        cancelled = self._replace(list(successors.values()), completed)
        names = tuple(self.task.hyperarcs[d.hyperarc].name for d in sorted(completed))
        return self._record(
            event,
            Outcome(Result.RETRIED, f"{said}: offered again, no retry used", cancelled, names),
        )

    # --- outputs ----------------------------------------------------------------------------

    @property
    def mode(self) -> Mode:
        if len(self._hypotheses) > 1:
            return Mode.AMBIGUOUS
        if self._hypotheses[0].plan.remaining_cost is None:
            return Mode.STUCK
        return Mode.NULL if self._null_reason else Mode.NORMAL

    def next_actions(self) -> tuple[PlannedAction, ...]:
        """What to do now (see :attr:`PlannerSnapshot.next`), without building a full state."""
        mode = self.mode
        if mode == Mode.STUCK:
            return ()
        if mode == Mode.NORMAL:
            return tuple(action for action, _ in self._next_steps(self._hypotheses[0]))
        readings = self._hypotheses if mode == Mode.AMBIGUOUS else self._hypotheses[:1]
        human = [
            action
            for hypothesis in readings
            for action, _ in self._next_steps(hypothesis)
            if self.task.kind(action.agent) == AgentKind.HUMAN
        ]
        return tuple(dict.fromkeys(human))

    def state(self) -> PlannerSnapshot:
        """A full snapshot of the cooperation state."""
        task = self.task
        hypothesis = self._hypotheses[0]
        situation, plan = hypothesis
        mode = self.mode
        reason = {
            Mode.NORMAL: "",
            Mode.NULL: self._null_reason,
            Mode.AMBIGUOUS: self._ambiguity,
            Mode.STUCK: plan.reason,
        }[mode]
        done = [h for h in range(len(task.hyperarcs)) if situation.done[h]]
        return PlannerSnapshot(
            task=task.name,
            solved=all(h.situation.solved[task.root_index] for h in self._hypotheses),
            mode=mode,
            remaining_cost=plan.remaining_cost,
            spent_cost=self._search.cost(tuple(done)),
            plan=tuple(task.hyperarcs[h].name for h in plan.hyperarcs),
            next=self.next_actions(),
            hypotheses=len(self._hypotheses),
            nodes={node.name: situation.node_label(i) for i, node in enumerate(task.nodes)},
            hyperarcs={
                hyperarc.name: situation.hyperarc_label(i)
                for i, hyperarc in enumerate(task.hyperarcs)
            },
            progress={
                task.hyperarcs[h].name: tuple(sorted(steps))
                for h, steps in sorted(situation.progress.items())
            },
            in_flight=tuple(self._as_action(d) for d in situation.in_flight.values()),
            events=tuple(self._history),
            reason=reason,
        )

    # --- internals --------------------------------------------------------------------------

    def _record(self, event: Event | PlannedAction, outcome: Outcome) -> Outcome:
        self._history.append(HistoryEntry(event.agent, event.action, outcome.result))
        return outcome

    def _as_action(self, dispatch: Dispatch) -> PlannedAction:
        hyperarc = self.task.hyperarcs[dispatch.hyperarc]
        return PlannedAction(dispatch.agent, hyperarc.steps[dispatch.step].action, hyperarc.name)

    def _replace(
        self, successors: list[_Hypothesis], completed: set[Dispatch]
    ) -> tuple[PlannedAction, ...]:
        """Makes ``successors`` (cheapest first) the readings; returns the dispatched actions
        no reading keeps any more, except those ``completed`` by the event itself."""
        before = [d for h in self._hypotheses for d in h.situation.in_flight.values()]
        kept = {d for h in successors for d in h.situation.in_flight.values()}
        successors.sort(key=lambda h: (h.plan.remaining_cost is None, h.plan.remaining_cost or 0))
        self._hypotheses = successors
        dropped = dict.fromkeys(d for d in before if d not in kept and d not in completed)
        return tuple(self._as_action(d) for d in dropped)

    def _step_fits(self, hyperarc: int, step: int, event: Event) -> bool:
        spec = self.task.hyperarcs[hyperarc]
        action = spec.steps[step].action
        return (
            event.action in (action, self.task.gesture(action))
            and event.agent in spec.steps[step].agents
            and event.hyperarc in (None, spec.name)
        )

    def _matches(self, situation: Situation, event: Event) -> list[tuple[int, int]]:
        """Steps ``event`` can be: active hyperarcs expecting it next (one step each)."""
        dispatch = situation.in_flight.get(event.agent)
        if dispatch is not None and self._step_fits(dispatch.hyperarc, dispatch.step, event):
            return [(dispatch.hyperarc, dispatch.step)]
        matches: list[tuple[int, int]] = []
        for hyperarc, step in self._steps_by_label.get(event.action, ()):
            if matches and matches[-1][0] == hyperarc:
                continue
            if (
                self._step_fits(hyperarc, step, event)
                and situation.is_active(hyperarc)
                and step in situation.pending_steps(hyperarc)
                and situation.dispatched(hyperarc, step) in (None, event.agent)
            ):
                matches.append((hyperarc, step))
        return matches

    def _failed_step(self, hypothesis: _Hypothesis, event: Event) -> tuple[int, int] | None:
        """The step a robot failure is about: its dispatched one, else the first on the plan."""
        if event.agent not in self.task.agents or self.task.kind(event.agent) != AgentKind.ROBOT:
            return None
        matches = self._matches(hypothesis.situation, event)
        on_plan = [m for m in matches if m[0] in hypothesis.plan.hyperarcs]
        candidates = on_plan or matches
        return candidates[0] if candidates else None

    def _replan(self, situation: Situation) -> _Hypothesis:
        """The plan of a situation. Hyperarcs a human started are assumed finished; a robot's
        started hyperarc stays only if it is on the optimal plan (or ties with it), else its
        progress is reset and its dispatched steps dropped."""
        task, search = self.task, self._search
        if situation.solved[task.root_index]:
            return _Hypothesis(situation, Plan((), 0.0))
        committed = sorted(situation.committed)
        completion = search.solve(*situation.assuming_done(committed), situation.blocked)
        for hyperarc in situation.started():
            if hyperarc in situation.committed:
                continue
            if completion is None:
                situation = situation.reset(hyperarc)
                continue
            if hyperarc in completion.hyperarcs:
                continue
            if not any(situation.conflicts(hyperarc, other) for other in committed):
                trial = search.solve(
                    *situation.assuming_done([*committed, hyperarc]), situation.blocked
                )
                if trial is not None and search.cost((hyperarc,)) + trial.cost <= completion.cost:
                    committed.append(hyperarc)
                    completion = trial
                    continue
            situation = situation.reset(hyperarc)
        if completion is None:
            return _Hypothesis(situation, Plan((), None, self._stuck_reason(situation)))
        committed.sort()
        plan = (*committed, *completion.hyperarcs)
        return _Hypothesis(situation, Plan(plan, search.cost(tuple(committed)) + completion.cost))

    def _stuck_reason(self, situation: Situation) -> str:
        names = self.task.hyperarcs
        reason = f"no completion can solve {self.task.root!r}"
        committed = [names[h].name for h in sorted(situation.committed)]
        if committed:
            reason += f" once {', '.join(committed)} {'is' if len(committed) == 1 else 'are'} done"
        blocked = [hyperarc.name for h, hyperarc in enumerate(names) if situation.blocked[h]]
        if blocked:
            reason += f" (blocked: {', '.join(blocked)})"
        return reason

    def _next_steps(self, hypothesis: _Hypothesis) -> list[tuple[PlannedAction, int]]:
        """Next actions of a reading's plan, with their step indices. A robot step goes to the
        first free robot agent it lists (costs do not depend on the agent); if none is free
        and a human may do it, it is suggested to the human."""
        situation, plan = hypothesis
        agents = self.task.agents
        busy = set(situation.busy())
        actions: list[tuple[PlannedAction, int]] = []
        for hyperarc in plan.hyperarcs:
            if not situation.is_active(hyperarc):
                continue
            spec = self.task.hyperarcs[hyperarc]
            for step in situation.pending_steps(hyperarc):
                if situation.dispatched(hyperarc, step) is not None:
                    continue
                allowed = spec.steps[step].agents
                robot = next(
                    (
                        name
                        for name in allowed
                        if agents[name].kind == AgentKind.ROBOT
                        and agents[name].resources.isdisjoint(busy)
                    ),
                    None,
                )
                human = next((n for n in allowed if agents[n].kind == AgentKind.HUMAN), None)
                agent = robot or human
                if agent is None:
                    continue
                if robot is not None:
                    busy |= agents[robot].resources
                actions.append((PlannedAction(agent, spec.steps[step].action, spec.name), step))
        return actions


def _steps_by_label(task: Task) -> dict[str, list[tuple[int, int]]]:
    """Action name or gesture label -> (hyperarc, step) pairs that carry it, in file order."""
    index: dict[str, list[tuple[int, int]]] = {}
    for hyperarc, spec in enumerate(task.hyperarcs):
        for step, action in enumerate(spec.steps):
            for label in dict.fromkeys((action.action, task.gesture(action.action))):
                if label is not None:
                    index.setdefault(label, []).append((hyperarc, step))
    return index
