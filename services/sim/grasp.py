"""Who holds what, and the grasp rules every backend applies.

A gripper whose closure set-point is at least :data:`GRASP_CLOSURE` grasps the object with a
grasp point within :data:`GRASP_DISTANCE_M` of its frame; a set-point below
:data:`RELEASE_CLOSURE` releases it. The human hand takes an object a gripper holds within
:data:`TAKE_DISTANCE_M` of the hand, and gives what it holds to a closed gripper within the
grasp distance when the hand is in the handover zone (elsewhere it just lets go).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal, NamedTuple

import numpy as np

from tandem.baxter import GRIPPERS

from .errors import HandActionRejected
from .scene import Scene, SceneObject
from .spatial import Transform

__all__ = [
    "GRASP_CLOSURE",
    "GRASP_DISTANCE_M",
    "GRIPPER_NAMES",
    "HUMAN",
    "RELEASE_CLOSURE",
    "TAKE_DISTANCE_M",
    "GraspEvent",
    "GraspRules",
    "Holdings",
]

GRASP_CLOSURE = 0.8
RELEASE_CLOSURE = 0.5
GRASP_DISTANCE_M = 0.03
TAKE_DISTANCE_M = 0.10
HUMAN = "human"
GRIPPER_NAMES: tuple[str, ...] = tuple(GRIPPERS.values())


class GraspEvent(NamedTuple):
    """A change of hold: ``holder`` (a gripper or ``human``) grasps or releases ``object``."""

    kind: Literal["grasp", "release"]
    object: str
    holder: str


class Holdings:
    """The holders of every movable object, in the order they grasped it."""

    def __init__(self, objects: tuple[str, ...]) -> None:
        self._holders: dict[str, list[str]] = {name: [] for name in objects}

    def holders(self, name: str) -> tuple[str, ...]:
        """Every holder of ``name``, first grasp first."""
        return tuple(self._holders[name])

    def held_by(self, name: str) -> str | None:
        """The holder reported on ``world/objects``: the most recent one, or None."""
        holders = self._holders[name]
        return holders[-1] if holders else None

    def carrier(self, name: str) -> str | None:
        """The holder the object moves with: the first one, or None."""
        holders = self._holders[name]
        return holders[0] if holders else None

    def held(self, holder: str) -> str | None:
        """The object ``holder`` holds, or None."""
        for name, holders in self._holders.items():
            if holder in holders:
                return name
        return None

    def apply(self, event: GraspEvent) -> None:
        holders = self._holders[event.object]
        if event.kind == "grasp" and event.holder not in holders:
            holders.append(event.holder)
        elif event.kind == "release" and event.holder in holders:
            holders.remove(event.holder)


class GraspRules:
    """Decides grasps, releases, takes and gives from poses and closure set-points."""

    def __init__(self, scene: Scene) -> None:
        self._objects = {item.name: item for item in scene.movable}
        self._zone = scene.handover_zone

    def distance(self, name: str, pose: Transform, point: np.ndarray) -> float:
        """Distance from ``point`` [m] to the nearest grasp point of object ``name`` [m]."""
        item: SceneObject = self._objects[name]
        if not item.grasp_points:
            return float(np.linalg.norm(pose.position - point))
        return min(
            float(np.linalg.norm(pose.apply(np.asarray(grasp)) - point))
            for grasp in item.grasp_points
        )

    def changes(
        self,
        holdings: Holdings,
        objects: Mapping[str, Transform],
        grippers: Mapping[str, Transform],
        closures: Mapping[str, float],
    ) -> list[GraspEvent]:
        """The grasps and releases the grippers' set-points ``closures`` [0, 1] cause now."""
        events = []
        for gripper in GRIPPER_NAMES:
            held = holdings.held(gripper)
            closure = closures[gripper]
            if held is not None and closure < RELEASE_CLOSURE:
                events.append(GraspEvent("release", held, gripper))
            elif held is None and closure >= GRASP_CLOSURE:
                name = self._nearest(holdings, objects, grippers[gripper].position)
                if name is not None:
                    events.append(GraspEvent("grasp", name, gripper))
        return events

    def take(
        self,
        holdings: Holdings,
        objects: Mapping[str, Transform],
        hand: np.ndarray,
        name: str | None,
    ) -> list[GraspEvent]:
        """The events of the hand at ``hand`` [m] taking ``name`` (or the nearest held object)
        from the grippers; raises :class:`HandActionRejected`."""
        if holdings.held(HUMAN) is not None:
            raise HandActionRejected(f"take: the hand already holds {holdings.held(HUMAN)}")
        if name is not None and name not in self._objects:
            raise HandActionRejected(
                f"take: unknown object {name!r}; movable: {', '.join(self._objects)}"
            )
        offered = [
            (self.distance(candidate, objects[candidate], hand), candidate)
            for candidate in self._objects
            if (name is None or candidate == name)
            and any(holder in GRIPPER_NAMES for holder in holdings.holders(candidate))
        ]
        near = sorted(item for item in offered if item[0] <= TAKE_DISTANCE_M)
        if not near:
            what = name or "any object"
            raise HandActionRejected(
                f"take: no gripper holds {what} within {TAKE_DISTANCE_M} m of the hand"
            )
        taken = near[0][1]
        return [
            *(GraspEvent("release", taken, holder) for holder in holdings.holders(taken)),
            GraspEvent("grasp", taken, HUMAN),
        ]

    def give(
        self,
        holdings: Holdings,
        objects: Mapping[str, Transform],
        grippers: Mapping[str, Transform],
        closures: Mapping[str, float],
        hand: np.ndarray,
    ) -> list[GraspEvent]:
        """The events of the hand at ``hand`` [m] letting go of what it holds: a closed gripper
        near a grasp point takes it if the hand is in the handover zone."""
        held = holdings.held(HUMAN)
        if held is None:
            raise HandActionRejected("give: the hand holds nothing")
        events = [GraspEvent("release", held, HUMAN)]
        if self._zone.contains(tuple(hand)):
            for gripper in GRIPPER_NAMES:
                if (
                    closures[gripper] >= GRASP_CLOSURE
                    and holdings.held(gripper) is None
                    and self.distance(held, objects[held], grippers[gripper].position)
                    <= GRASP_DISTANCE_M
                ):
                    events.append(GraspEvent("grasp", held, gripper))
        return events

    def _nearest(
        self, holdings: Holdings, objects: Mapping[str, Transform], point: np.ndarray
    ) -> str | None:
        candidates = [
            (self.distance(name, objects[name], point), name)
            for name in self._objects
            if HUMAN not in holdings.holders(name)
        ]
        near = [item for item in candidates if item[0] <= GRASP_DISTANCE_M]
        return min(near)[1] if near else None
