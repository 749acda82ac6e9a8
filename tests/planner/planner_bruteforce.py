"""Brute-force enumeration of completions, the reference the planner is tested against."""

from __future__ import annotations

import math

from tandem.planner import Task


def all_completions(task: Task, solved, consumed, blocked) -> list[tuple[float, frozenset[int]]]:
    """Every solution tree to the root that uses each node at most once, with its cost."""
    root = task.root_index
    if solved[root]:
        return [(0.0, frozenset())]
    found: list[frozenset[int]] = []

    def grow(frontier: list[int], used: frozenset[int], chosen: frozenset[int]) -> None:
        if not frontier:
            found.append(chosen)
            return
        node, rest = frontier[0], frontier[1:]
        for hyperarc in task.into[node]:
            children = task.children_of[hyperarc]
            if blocked[hyperarc] or any(c in used or consumed[c] for c in children):
                continue
            opened = [c for c in children if not solved[c]]
            grow(rest + opened, used | set(children), chosen | {hyperarc})

    grow([root], frozenset([root]), frozenset())
    return [(tree_cost(task, tree), tree) for tree in found]


def tree_cost(task: Task, hyperarcs) -> float:
    return sum(task.hyperarcs[h].cost + task.nodes[task.parent_of[h]].cost for h in hyperarcs)


def relaxed_root_cost(task: Task, solved, consumed, blocked) -> float:
    """Cheapest subtree cost of the root when nodes may be shared (``inf``: none), by plain
    recursion: the lower bound the search prunes with."""
    memo: dict[int, float] = {}

    def cost(node: int) -> float:
        if solved[node]:
            return 0.0 if not consumed[node] else math.inf
        if node not in memo:
            memo[node] = task.nodes[node].cost + min(
                (
                    task.hyperarcs[h].cost + sum(cost(c) for c in task.children_of[h])
                    for h in task.into[node]
                    if not blocked[h]
                ),
                default=math.inf,
            )
        return memo[node]

    return cost(task.root_index)
