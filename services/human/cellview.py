"""What the person sees of the cell: the objects' live poses and states, and the seats.

Fed from ``world/objects`` (:meth:`CellView.on_objects`) and ``backend/describe``
(:meth:`CellView.on_description`); until they arrive, from the scene's defaults given.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from tandem.messages import BackendDescription, ObjectPose, Seat, WorldObjects

from .errors import HumanError

__all__ = ["HAND", "CellLacksError", "CellView", "seat_world_pose"]

HAND = "human"
"""``held_by`` of an object the person's hand holds."""


class CellLacksError(HumanError):
    """A motion names an object or seat the cell does not have."""


def _rotation(quaternion: tuple[float, float, float, float] | np.ndarray) -> Rotation:
    w, x, y, z = quaternion
    return Rotation.from_quat([x, y, z, w])


def seat_world_pose(seat: Seat, on: ObjectPose | None) -> tuple[np.ndarray, np.ndarray]:
    """(position [m], rotation matrix) of ``seat`` in the world frame, ``on`` its object's
    pose (``None`` for a seat on the world)."""
    local_position = np.asarray(seat.pose[:3])
    local = _rotation(seat.pose[3:])
    if on is None:
        return local_position, local.as_matrix()
    frame = _rotation(on.orientation)
    position = np.asarray(on.position) + frame.apply(local_position)
    return position, (frame * local).as_matrix()


class CellView:
    """The objects and seats of the cell as last seen.

    Args:
        objects: Object poses known before ``world/objects`` arrives (the scene file's).
        seats: Seats known before ``backend/describe`` answers.
    """

    def __init__(
        self, objects: Mapping[str, ObjectPose] | None = None, seats: tuple[Seat, ...] = ()
    ) -> None:
        self.objects: dict[str, ObjectPose] = dict(objects or {})
        self.first: dict[str, ObjectPose] = dict(self.objects)
        self.seats: dict[str, Seat] = {seat.name: seat for seat in seats}
        self.grippers: tuple[str, ...] = ()
        self.handover_points: tuple[np.ndarray, ...] = ()
        self.grasp_points: dict[str, tuple[tuple[float, float, float], ...]] = {}
        self.stamp = -1.0

    def on_objects(self, message: WorldObjects) -> None:
        """Takes the newest object list (an older one than the newest seen changes nothing)."""
        if message.stamp < self.stamp:
            return
        self.stamp = message.stamp
        for item in message.objects:
            self.objects[item.name] = item
            self.first.setdefault(item.name, item)

    def on_description(self, description: BackendDescription) -> None:
        """Takes the backend's seats, grippers, grasp points and the positions of its
        ``handover`` poses (the middle pose, where a gripper waits for what the person
        hands it)."""
        self.seats.update({seat.name: seat for seat in description.seats})
        self.grippers = description.grippers
        self.grasp_points = dict(description.grasp_points)
        self.handover_points = tuple(
            np.asarray(pose[:3], dtype=float)
            for name, pose in sorted(description.named_poses.items())
            if name.rpartition("/")[2] == "handover"
        )

    def check(self, objects: set[str], seats: set[str]) -> None:
        """Raises :class:`CellLacksError` naming the objects and seats the cell lacks."""
        missing = sorted(objects - set(self.objects)) + sorted(seats - set(self.seats))
        if missing:
            raise CellLacksError(
                f"the cell has no {', '.join(missing)} (objects: "
                f"{', '.join(sorted(self.objects)) or 'none'}; seats: "
                f"{', '.join(sorted(self.seats)) or 'none'})"
            )

    def position(self, name: str) -> np.ndarray:
        """Where object ``name`` is now [m]."""
        return np.asarray(self._object(name).position, dtype=float)

    def first_position(self, name: str) -> np.ndarray:
        """Where object ``name`` was first seen [m]."""
        self._object(name)
        return np.asarray(self.first[name].position, dtype=float)

    def tool_point(self, name: str, point: tuple[float, float, float]) -> np.ndarray:
        """Where ``point`` [m, in object ``name``'s body frame] is now [m, world]."""
        pose = self._object(name)
        return np.asarray(pose.position) + _rotation(pose.orientation).apply(np.asarray(point))

    def rotation(self, name: str) -> np.ndarray:
        """How object ``name`` is turned now: its rotation matrix in the world frame."""
        return _rotation(self._object(name).orientation).as_matrix()

    def first_rotation(self, name: str) -> np.ndarray:
        """How object ``name`` was turned when first seen (its rotation matrix)."""
        self._object(name)
        return _rotation(self.first[name].orientation).as_matrix()

    def grasp_points_of(self, name: str) -> tuple[np.ndarray, ...]:
        """Where a gripper may grasp object ``name`` now [m, world]; none if it has no grasp
        point."""
        return tuple(self.tool_point(name, point) for point in self.grasp_points.get(name, ()))

    def held_by(self, name: str) -> str | None:
        """Who holds object ``name``."""
        return self._object(name).held_by

    def held_by_gripper(self, name: str) -> bool:
        """Whether a gripper (not the hand) holds object ``name``."""
        holder = self._object(name).held_by
        return holder is not None and holder != HAND

    def seat(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(position [m], rotation matrix) of seat ``name`` in the world frame, now."""
        try:
            seat = self.seats[name]
        except KeyError:
            raise CellLacksError(
                f"no seat {name!r}; known: {', '.join(sorted(self.seats)) or 'none'}"
            ) from None
        on = None if seat.on is None else self._object(seat.on)
        return seat_world_pose(seat, on)

    def _object(self, name: str) -> ObjectPose:
        try:
            return self.objects[name]
        except KeyError:
            raise CellLacksError(
                f"no object {name!r}; known: {', '.join(sorted(self.objects)) or 'none'}"
            ) from None
