"""Optimal completion: the cheapest solution tree from the current labelling to the root.

A completion picks one hyperarc for the root and for every unsolved node it needs, down to
solved, unconsumed nodes (free leaves). Every node appears at most once in it, so a free
leaf feeds one hyperarc only (single use). Its cost is the sum of the costs of its hyperarcs
and of their (unsolved) parent nodes.

Dynamic programming over the graph gives, for every node, the cost of its cheapest subtree
when nodes may be shared (a lower bound). When the cheapest tree it picks shares no node
it is optimal and the search ends there: this is always so on assembly graphs whose
hyperarcs join disjoint sets of parts, as the subset lattice. Otherwise a depth-first branch
and bound, guided and pruned by those bounds, enforces the at-most-once rule exactly.

Ties are broken by one rule on both paths: the first optimal completion in depth-first order,
trying the hyperarcs into a node by increasing bound, then file order.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from functools import partial
from typing import NamedTuple

import numpy as np

from .graph import Task, children_first


class Completion(NamedTuple):
    """A cheapest completion: its cost and its hyperarc indices, children before parents."""

    cost: float
    hyperarcs: tuple[int, ...]


class _Layer(NamedTuple):
    """Hyperarcs whose parents are at one depth, grouped by parent (then in file order)."""

    hyperarcs: np.ndarray  # hyperarc indices
    costs: np.ndarray  # their costs
    children: tuple[np.ndarray, ...]  # k-th child of each (the zero-bound sentinel if none)
    parents: np.ndarray  # one per group
    parent_costs: np.ndarray  # their costs
    starts: np.ndarray  # first position of each group


class _Relaxation(NamedTuple):
    """Lower bounds of every node, and each layer's hyperarc values they were taken from."""

    bound: np.ndarray
    values: list[np.ndarray]


class CompletionSearch:
    """Finds optimal completions of one task's graph, for any labelling of it."""

    def __init__(self, task: Task) -> None:
        self.task = task
        self.node_costs = np.array([node.cost for node in task.nodes], dtype=float)
        self.hyperarc_costs = np.array([hyperarc.cost for hyperarc in task.hyperarcs], dtype=float)
        self._children = task.children_of
        self._parents = task.parent_of
        self._layers = _layers(task)
        self._group = [(-1, 0, 0)] * len(task.nodes)  # node -> (layer, first position, count)
        for number, layer in enumerate(self._layers):
            ends = [*layer.starts[1:].tolist(), len(layer.hyperarcs)]
            for parent, start, end in zip(
                layer.parents.tolist(), layer.starts.tolist(), ends, strict=True
            ):
                self._group[parent] = (number, start, end - start)

    def _relax(self, solved: np.ndarray, consumed: np.ndarray, blocked: np.ndarray) -> _Relaxation:
        """Cheapest subtree cost of every node when nodes may be shared (``inf``: none).

        ``solved``, ``consumed``: per node; ``blocked``: per hyperarc (not usable).
        """
        count = len(self.node_costs)
        bound = np.zeros(count + 1)  # the last entry is the padding sentinel, always 0
        bound[:count] = np.where(solved & ~consumed, 0.0, math.inf)
        unsolved = ~solved
        any_blocked = bool(blocked.any())
        values_of_layers = []
        for layer in self._layers:
            values = layer.costs + bound[layer.children[0]]
            for column in layer.children[1:]:
                values += bound[column]
            if any_blocked:
                values[blocked[layer.hyperarcs]] = math.inf
            best = np.minimum.reduceat(values, layer.starts)
            bound[layer.parents] = np.where(
                unsolved[layer.parents], layer.parent_costs + best, bound[layer.parents]
            )
            values_of_layers.append(values)
        return _Relaxation(bound[:count], values_of_layers)

    def solve(
        self, solved: np.ndarray, consumed: np.ndarray, blocked: np.ndarray
    ) -> Completion | None:
        """The optimal completion, or ``None`` when the root cannot be solved any more."""
        root = self.task.root_index
        if solved[root]:
            return Completion(0.0, ())
        relaxation = self._relax(solved, consumed, blocked)
        if not math.isfinite(relaxation.bound[root]):
            return None
        unsolved = (~solved).tolist()
        tree = self._tree(root, partial(self._cheapest, relaxation.values), unsolved)
        if tree is None:
            bound = relaxation.bound.tolist()
            tree = _BranchAndBound(self, bound, unsolved, blocked).run(root)
            if tree is None:
                return None
        return Completion(self.cost(tree), tree)

    def cost(self, hyperarcs: tuple[int, ...]) -> float:
        """Cost of doing ``hyperarcs`` from now: theirs plus their parents'."""
        return sum(
            float(self.hyperarc_costs[h]) + float(self.node_costs[self._parents[h]])
            for h in hyperarcs
        )

    def _cheapest(self, values: list[np.ndarray], node: int) -> int:
        """The hyperarc into ``node`` of least value (the first in file order on ties)."""
        number, start, count = self._group[node]
        position = start + int(values[number][start : start + count].argmin())
        return int(self._layers[number].hyperarcs[position])

    def _tree(
        self, root: int, pick: Callable[[int], int], unsolved: Sequence[bool]
    ) -> tuple[int, ...] | None:
        """The tree ``pick`` (node -> hyperarc) grows under ``root``, children first;
        ``None`` if a node would appear twice."""
        used = {root}
        order: list[int] = []

        def visit(node: int) -> bool:
            hyperarc = pick(node)
            for child in self._children[hyperarc]:
                if child in used:
                    return False
                used.add(child)
                if unsolved[child] and not visit(child):
                    return False
            order.append(hyperarc)
            return True

        return tuple(order) if visit(root) else None


class _BranchAndBound:
    """Exact search for graphs where the cheapest relaxed tree shares a node."""

    def __init__(
        self,
        search: CompletionSearch,
        bound: list[float],
        unsolved: list[bool],
        blocked: np.ndarray,
    ) -> None:
        self.search = search
        self.bound = bound
        self.unsolved = unsolved
        self.blocked = blocked.tolist()
        self.node_costs = search.node_costs.tolist()
        self.hyperarc_costs = search.hyperarc_costs.tolist()
        self.children = search.task.children_of
        self.alternatives: dict[int, list[tuple[float, int]]] = {}
        self.best_cost = math.inf
        self.best: dict[int, int] | None = None

    def options(self, node: int) -> list[tuple[float, int]]:
        """Usable hyperarcs into ``node`` with their bounds, cheapest first, then file order."""
        if node not in self.alternatives:
            options = []
            for hyperarc in self.search.task.into[node]:
                value = self.hyperarc_costs[hyperarc] + sum(
                    self.bound[child] for child in self.children[hyperarc]
                )
                if not self.blocked[hyperarc] and math.isfinite(value):
                    options.append((value, hyperarc))
            self.alternatives[node] = sorted(options)
        return self.alternatives[node]

    def run(self, root: int) -> tuple[int, ...] | None:
        self.expand([root], {root}, {}, 0.0)
        if self.best is None:
            return None
        return self.search._tree(root, self.best.__getitem__, self.unsolved)

    def expand(
        self, frontier: list[int], used: set[int], picks: dict[int, int], cost: float
    ) -> None:
        if not frontier:
            if cost < self.best_cost:
                self.best_cost, self.best = cost, dict(picks)
            return
        node, rest = frontier[-1], frontier[:-1]
        rest_bound = sum(self.bound[other] for other in rest)
        for value, hyperarc in self.options(node):
            if cost + self.node_costs[node] + value + rest_bound >= self.best_cost:
                break
            children = self.children[hyperarc]
            if any(child in used for child in children):
                continue
            used.update(children)
            picks[node] = hyperarc
            opened = [child for child in reversed(children) if self.unsolved[child]]
            self.expand(
                rest + opened,
                used,
                picks,
                cost + self.node_costs[node] + self.hyperarc_costs[hyperarc],
            )
            del picks[node]
            used.difference_update(children)


def _layers(task: Task) -> list[_Layer]:
    """Hyperarcs grouped by the depth of their parent (leaves are at depth 0)."""
    depth = [0] * len(task.nodes)
    for node in children_first(len(task.nodes), task.parent_of, task.children_of):
        for hyperarc in task.into[node]:
            children = task.children_of[hyperarc]
            depth[node] = max(depth[node], 1 + max(depth[child] for child in children))
    widest = max((len(children) for children in task.children_of), default=1)
    sentinel = len(task.nodes)
    by_depth: dict[int, list[int]] = {}
    for node in sorted(range(len(task.nodes)), key=lambda n: (depth[n], n)):
        if task.into[node]:
            by_depth.setdefault(depth[node], []).extend(task.into[node])
    layers = []
    for _, hyperarcs in sorted(by_depth.items()):
        columns = [[sentinel] * len(hyperarcs) for _ in range(widest)]
        for row, hyperarc in enumerate(hyperarcs):
            for column, child in enumerate(task.children_of[hyperarc]):
                columns[column][row] = child
        parents = np.array([task.parent_of[h] for h in hyperarcs])
        starts = np.flatnonzero(np.r_[True, parents[1:] != parents[:-1]])
        layers.append(
            _Layer(
                hyperarcs=np.array(hyperarcs),
                costs=np.array([task.hyperarcs[h].cost for h in hyperarcs], dtype=float),
                children=tuple(np.array(column) for column in columns),
                parents=parents[starts],
                parent_costs=np.array([task.nodes[p].cost for p in parents[starts]], dtype=float),
                starts=starts,
            )
        )
    return layers
