"""A stand-in cell for a person without a bus or a sim: for generating data, and for tests.

It applies the sim's rules simply (``docs/sim.md`` has the real ones): the closed hand takes
the nearest object whose origin (or a grasp point) is within :data:`HAND_REACH_M` of the palm,
and the object moves rigidly with the palm (a seated one stays and turns with the hand); let
go within :data:`SEAT_DISTANCE_M` of one of its seats it is seated there, within
:data:`HOME_DISTANCE_M` of where it started it goes back there, else it drops onto the table.
A scripted gripper (:meth:`OfflineCell.offer`, :meth:`OfflineCell.accept`) stands in for the
robot's side of a handover.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
from msgspec.structs import replace
from scipy.spatial.transform import Rotation

from tandem.messages import ObjectPose, Seat, WorldObjects

from .actor import Actor
from .cellview import HAND, CellView, seat_world_pose

__all__ = ["HAND_REACH_M", "HOME_DISTANCE_M", "SEAT_DISTANCE_M", "OfflineCell"]

HAND_REACH_M = 0.055
SEAT_DISTANCE_M = 0.03
HOME_DISTANCE_M = 0.05
DRIVE_DISTANCE_M = 0.015
HANDOVER_GRIPPER = "left_gripper"


def _quaternion(rotation: Rotation) -> tuple[float, float, float, float]:
    x, y, z, w = rotation.as_quat()
    return (float(w), float(x), float(y), float(z))


def _rotation(pose: ObjectPose) -> Rotation:
    w, x, y, z = pose.orientation
    return Rotation.from_quat([x, y, z, w])


class OfflineCell:
    """Objects on a table, seats, the hand's grasps and a scripted gripper.

    Args:
        objects: The objects as they start.
        seats: Where they go.
        table_height: Height of the table top [m].
        tips: Tool -> its tip in its body frame [m]: a tool held with its tip within
            :data:`DRIVE_DISTANCE_M` of a seated object turns it as the hand turns.
        grasp_points: Object -> points in its body frame [m] the hand takes it by, besides
            its origin (a leg's top). A seated object the hand closes on is held where it is,
            and turns as the hand turns.
    """

    def __init__(
        self,
        objects: Iterable[ObjectPose],
        seats: tuple[Seat, ...],
        table_height: float,
        tips: Mapping[str, tuple[float, float, float]] | None = None,
        grasp_points: Mapping[str, tuple[tuple[float, float, float], ...]] | None = None,
    ) -> None:
        self.objects = {item.name: item for item in objects}
        self.home = dict(self.objects)
        self.seats = seats
        self.table_height = table_height
        self.grip_offset: dict[str, tuple[np.ndarray, Rotation]] = {}
        self.seated: dict[str, Seat] = {}
        self._release_at: dict[str, float] = {}  # gripper lets go of these at times [s]
        self._take_at: dict[str, float] = {}
        self.stamp = 0.0
        self._grip = "open"
        self.tips = dict(tips or {})
        self.grasp_points = dict(grasp_points or {})
        self._frame: Rotation | None = None

    def view(self) -> CellView:
        """A person's view of this cell, as it is now."""
        view = CellView(seats=self.seats)
        view.on_objects(self.message())
        return view

    def message(self) -> WorldObjects:
        """The objects as ``world/objects`` would report them."""
        return WorldObjects(stamp=self.stamp, objects=tuple(self.objects.values()))

    def offer(self, name: str, position: np.ndarray, release_after_s: float) -> None:
        """The gripper holds ``name`` at ``position`` [m] and lets go ``release_after_s`` [s]
        after the hand has closed on it."""
        self.objects[name] = replace(
            self.objects[name],
            **{"position": tuple(float(v) for v in position), "held_by": HANDOVER_GRIPPER},
        )
        self._release_at[name] = release_after_s

    def accept(self, name: str, take_after_s: float) -> None:
        """The gripper takes ``name`` from the hand ``take_after_s`` [s] after it is still."""
        self._take_at[name] = take_after_s

    def replenish(self, name: str) -> None:
        """A fresh ``name`` lies where the first one started (the next screw from the tray, the
        tool put back), whatever became of the last one."""
        self.seated.pop(name, None)
        self.grip_offset.pop(name, None)
        self._release_at.pop(name, None)
        self._take_at.pop(name, None)
        self.objects[name] = self.home[name]

    def update(self, actor: Actor, now: float, dt: float) -> None:
        """Applies the hand at ``now`` [s] to the objects, ``dt`` [s] after the last update."""
        self.stamp = now
        samples = actor.sample(np.array([now]))
        palm = samples.palm[0]
        frame = Rotation.from_matrix(samples.arm.rotation[0])
        grip = samples.grip[0]
        for name in list(self.grip_offset):
            offset, turn = self.grip_offset[name]
            self._set(name, palm + frame.apply(offset), frame * turn)
        holding = next((n for n, o in self.objects.items() if o.held_by == HAND), None)
        if self._frame is not None:
            self._drive(frame * self._frame.inv())
        self._frame = frame
        closing = grip == "closed" and self._grip == "open"
        self._grip = grip
        if closing and holding is None:
            self._grasp(palm, frame, samples.object[0])
        elif grip == "open" and holding is not None:
            self._let_go(holding)
        for name in list(self._release_at):
            pose = self.objects[name]
            if pose.held_by == HAND:  # the hand took it: the gripper lets go after a while
                self._release_at[name] -= dt
                if self._release_at[name] <= 0:
                    del self._release_at[name]
            elif name in self.grip_offset:  # held by both: the hand's hold shows last
                self.objects[name] = replace(pose, **{"held_by": HAND})
        for name in list(self._take_at):
            if self.objects[name].held_by == HAND:
                self._take_at[name] -= dt
                if self._take_at[name] <= 0:
                    del self._take_at[name]
                    self.grip_offset.pop(name, None)
                    self.objects[name] = replace(
                        self.objects[name], **{"held_by": HANDOVER_GRIPPER}
                    )

    def _drive(self, turn: Rotation) -> None:
        """Turns by ``turn`` (the hand's) a seated object the hand holds, or the one the held
        tool's tip is on."""
        tool = next((n for n in self.grip_offset if n in self.tips), None)
        tip = None
        if tool is not None:
            pose = self.objects[tool]
            tip = np.asarray(pose.position) + _rotation(pose).apply(self.tips[tool])
        for name, seat in self.seated.items():
            seated = self.objects[name]
            by_hand = seated.held_by == HAND
            near = tip is not None and (
                np.linalg.norm(np.asarray(seated.position) - tip) <= DRIVE_DISTANCE_M
            )
            if seat.turns <= 0 or not (by_hand or near):
                continue
            on = None if seat.on is None else self.objects[seat.on]
            axis = seat_world_pose(seat, on)[1][:, 2]
            tightening = -float(turn.as_rotvec() @ axis)
            if tightening > 0:
                driven = min(1.0, seated.driven + tightening / (2.0 * np.pi * seat.turns))
                self.objects[name] = replace(seated, driven=driven)

    def _grasp(self, palm: np.ndarray, frame: Rotation, wanted: str | None) -> None:
        near = sorted(
            (self._distance(name, palm), name)
            for name in self.objects
            if wanted is None or name == wanted
        )
        if not near or near[0][0] > HAND_REACH_M:
            return
        name = near[0][1]
        pose = self.objects[name]
        if name in self.seated:  # anchored: held to be turned, not carried
            self.objects[name] = replace(pose, **{"held_by": HAND})
            return
        offset = frame.inv().apply(np.asarray(pose.position) - palm)
        self.grip_offset[name] = (offset, frame.inv() * _rotation(pose))
        self.objects[name] = replace(pose, **{"held_by": HAND})

    def _distance(self, name: str, palm: np.ndarray) -> float:
        """From ``palm`` [m] to the origin or the nearest grasp point of ``name``."""
        pose = self.objects[name]
        points = [np.zeros(3), *(np.asarray(p) for p in self.grasp_points.get(name, ()))]
        place = np.asarray(pose.position) + _rotation(pose).apply(np.array(points))
        return float(np.linalg.norm(place - palm, axis=1).min())

    def _let_go(self, name: str) -> None:
        self.grip_offset.pop(name, None)
        pose = self.objects[name]
        if name in self.seated:
            self.objects[name] = replace(pose, **{"held_by": None})
            return
        position = np.asarray(pose.position)
        if name in self._release_at:  # the gripper still holds it
            self.objects[name] = replace(pose, **{"held_by": HANDOVER_GRIPPER})
            return
        for seat in self.seats:
            if seat.object != name:
                continue
            on = None if seat.on is None else self.objects[seat.on]
            place, rotation = seat_world_pose(seat, on)
            if np.linalg.norm(place - position) <= SEAT_DISTANCE_M:
                self.seated[name] = seat
                self._set(name, place, Rotation.from_matrix(rotation), seat.on)
                return
        home = self.home[name]
        if np.linalg.norm(np.asarray(home.position) - position) <= HOME_DISTANCE_M:
            self.objects[name] = home
            return
        dropped = (float(position[0]), float(position[1]), self.table_height)
        self.objects[name] = replace(pose, **{"position": dropped, "held_by": None})

    def _set(
        self, name: str, position: np.ndarray, rotation: Rotation, attached: str | None = None
    ) -> None:
        pose = self.objects[name]
        held = pose.held_by if attached is None else None
        self.objects[name] = replace(
            pose,
            **{
                "position": (float(position[0]), float(position[1]), float(position[2])),
                "orientation": _quaternion(rotation),
                "held_by": held,
                "attached_to": attached if attached is not None else pose.attached_to,
            },
        )
