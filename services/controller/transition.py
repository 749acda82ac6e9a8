"""Smooth activation and deactivation of tasks: a switch of the hierarchy blends the velocity
of the hierarchy before it into that of the hierarchy after it over a transition time.

Simetti and Casalino (2016) ramp a task in and out with an activation function inside one
regularised solution, so that the control is continuous in the activation and a task with
activation 0 has no effect. The same guarantees here, in a strict QP cascade whose solver
normalises every row (so a row's weight cannot carry an activation): while a switch is in
transition, both hierarchies are solved and the commanded velocity is

    qdot = a(t) qdot_after + (1 - a(t)) qdot_before,   a(t) = s(t / T),  s = 3x^2 - 2x^3

with ``T`` the transition time. ``a`` is 0 at the switch (the velocity is exactly the one
before it), 1 after ``T`` (exactly the new hierarchy's), C1 in between, so the velocity is
continuous through the switch whatever the acceleration limits. Every constraint of the
levels both hierarchies share (the bounds, the acceleration limits, the safety levels) is
linear, so a velocity that meets it in both meets it in the blend. A switch during a
transition blends the new hierarchy into the blend so far (at most :data:`MOST_BLENDED`
hierarchies are solved; beyond, the oldest is dropped).
"""

from __future__ import annotations

import numpy as np

from .cascade import Cascade, CascadeResult
from .errors import ControlTaskError
from .hierarchy import Hierarchy
from .model import RobotModel

__all__ = ["MOST_BLENDED", "TRANSITION_S", "TransitionBlend"]

TRANSITION_S = 0.25
"""Time a task takes to ramp in or out [s]."""
MOST_BLENDED = 4
"""Hierarchies solved at most in one step (switches closer than the transition pile up)."""


class TransitionBlend:
    """The hierarchies of the switches still in transition, newest last.

    Args:
        hierarchy: The hierarchy to start with.
        duration_s: Transition time ``T`` [s]; 0 switches at once.

    Raises:
        ControlTaskError: On a negative or non-finite transition time.
    """

    def __init__(self, hierarchy: Hierarchy, duration_s: float = TRANSITION_S) -> None:
        if not 0.0 <= duration_s < np.inf:
            raise ControlTaskError(f"transition time {duration_s}: need a finite value >= 0 s")
        self.duration_s = duration_s
        self._entries: list[list] = [[hierarchy, duration_s]]  # [hierarchy, age [s]]
        self._solved = False  # before the first step there is no velocity to keep

    @property
    def newest(self) -> Hierarchy:
        """The hierarchy of the last switch."""
        return self._entries[-1][0]

    @property
    def blending(self) -> int:
        """Hierarchies the next step solves (1 outside transitions)."""
        return len(self._entries)

    def switch(self, hierarchy: Hierarchy, smooth: bool = True) -> None:
        """From the next step, ramps ``hierarchy`` in (or puts it in at once when not
        ``smooth``: the velocity may then move by as much as the acceleration limits let it).
        Switches before a step is solved count as one; before the first step, a switch
        replaces the hierarchy."""
        if not smooth or self.duration_s == 0.0 or not self._solved:
            self._entries = [[hierarchy, self.duration_s]]
        elif self._entries[-1][1] == 0.0 and len(self._entries) > 1:
            self._entries[-1][0] = hierarchy  # no step since the last switch
        else:
            self._entries.append([hierarchy, 0.0])
            del self._entries[:-MOST_BLENDED]

    def solve(
        self, cascade: Cascade, model: RobotModel, dt: float, previous: np.ndarray | None
    ) -> CascadeResult:
        """The blended velocity for the configuration of ``model`` and a step of ``dt`` [s]
        (``previous``: the last commanded velocity [rad/s], for the acceleration limits)."""
        entries = self._entries
        self._solved = True
        if len(entries) == 1:
            return cascade.solve(entries[0][0], model, dt, previous)
        weights, remaining = [0.0] * len(entries), 1.0
        for index in range(len(entries) - 1, -1, -1):
            t = min(entries[index][1] / self.duration_s, 1.0) if index else 1.0
            activation = t * t * (3.0 - 2.0 * t)
            weights[index], remaining = remaining * activation, remaining * (1.0 - activation)
        velocity = np.zeros(model.size)
        failed: CascadeResult | None = None
        for (hierarchy, _), weight in zip(entries, weights, strict=True):
            if weight > 0.0:
                result = cascade.solve(hierarchy, model, dt, previous)
                velocity += weight * result.velocity
                if result.failed_level is not None and failed is None:
                    failed = result
        for entry in entries:
            entry[1] += dt
        done = max(i for i, entry in enumerate(entries) if i == 0 or entry[1] >= self.duration_s)
        del entries[:done]
        if failed is not None:
            return failed._replace(velocity=velocity)
        return CascadeResult(velocity, len(self.newest.partition), None, "solved")
