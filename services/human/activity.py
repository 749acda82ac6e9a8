"""Who was busy when in a cooperation run, and what that makes of it: idle times and stalls.

An :class:`Activity` takes, with their times on the cell's clock: the robot's commands (busy
from sent to their final feedback), the person's hand (busy while its ``action`` is set), and
the planner's modes and states. :meth:`Activity.metrics` turns them into the figures of a run
(docs/human.md, "Cooperation benchmark"). It never reads a clock: times are given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["STALL_S", "Activity", "Interval"]

STALL_S = 5.0
"""A stall: longer than this [s, cell time] with nobody acting while the task is unsolved."""

Interval = tuple[float, float]


@dataclass
class Activity:
    """The busy intervals of a run's agents and its planner's modes, on the cell's clock."""

    robot_busy: list[Interval] = field(default_factory=list)
    human_busy: list[Interval] = field(default_factory=list)
    modes: list[tuple[float, str]] = field(default_factory=list)
    first_action_s: float | None = None
    solved_s: float | None = None
    _commands: dict[str, float] = field(default_factory=dict)
    _human_since: float | None = None

    def command_sent(self, command_id: str, now: float) -> None:
        """The planner sent a robot command at ``now`` [s]."""
        self._commands.setdefault(command_id, now)
        self._first(now)

    def command_ended(self, command_id: str, now: float) -> None:
        """A robot command reached its final status at ``now`` [s]."""
        start = self._commands.pop(command_id, None)
        if start is not None:
            self.robot_busy.append((start, now))

    def hand(self, action: str, stamp: float) -> None:
        """The person's hand at ``stamp`` [s], performing ``action`` (empty: none)."""
        if action and self._human_since is None:
            self._human_since = stamp
            self._first(stamp)
        elif not action and self._human_since is not None:
            self.human_busy.append((self._human_since, stamp))
            self._human_since = None

    def mode(self, mode: str, now: float) -> None:
        """The planner's mode at ``now`` [s]."""
        if not self.modes or self.modes[-1][1] != mode:
            self.modes.append((now, mode))

    def solved(self, now: float) -> None:
        """The task's root was solved at ``now`` [s]."""
        if self.solved_s is None:
            self.solved_s = now

    def metrics(self, end_s: float) -> dict[str, Any]:
        """The run's figures, the run ending at ``end_s`` [s] unless solved before:
        ``human_idle_s``, ``robot_idle_s``, the ``null`` and ``ambiguous`` episodes (each
        one's duration [s]) and the ``stalls`` (each one's start and duration [s])."""
        start = self.first_action_s if self.first_action_s is not None else end_s
        end = self.solved_s if self.solved_s is not None else end_s
        robot = self.robot_busy + [(begin, end) for begin in self._commands.values()]
        human = self.human_busy + ([(self._human_since, end)] if self._human_since else [])
        span = max(0.0, end - start)
        return {
            "human_idle_s": span - _covered(human, start, end),
            "robot_idle_s": span - _covered(robot, start, end),
            "null_episodes_s": self._episodes("null", end),
            "ambiguous_episodes_s": self._episodes("ambiguous", end),
            "stalls": [
                {"at_s": begin, "duration_s": stop - begin}
                for begin, stop in _gaps(robot + human, start, end)
                if stop - begin > STALL_S
            ],
        }

    def _first(self, now: float) -> None:
        if self.first_action_s is None or now < self.first_action_s:
            self.first_action_s = now

    def _episodes(self, mode: str, end: float) -> list[float]:
        durations = []
        for index, (at, name) in enumerate(self.modes):
            if name == mode:
                until = self.modes[index + 1][0] if index + 1 < len(self.modes) else end
                durations.append(until - at)
        return durations


def _merged(intervals: list[Interval], start: float, end: float) -> list[Interval]:
    """``intervals`` cut to [start, end], sorted and merged where they overlap."""
    merged: list[Interval] = []
    for begin, stop in sorted((max(b, start), min(s, end)) for b, s in intervals):
        if stop <= begin:
            continue
        if merged and begin <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], stop))
        else:
            merged.append((begin, stop))
    return merged


def _covered(intervals: list[Interval], start: float, end: float) -> float:
    return sum(stop - begin for begin, stop in _merged(intervals, start, end))


def _gaps(intervals: list[Interval], start: float, end: float) -> list[Interval]:
    """The parts of [start, end] that no interval covers."""
    gaps, cursor = [], start
    for begin, stop in _merged(intervals, start, end):
        if begin > cursor:
            gaps.append((cursor, begin))
        cursor = max(cursor, stop)
    if end > cursor:
        gaps.append((cursor, end))
    return gaps
