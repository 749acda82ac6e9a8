"""The kinematic backend: commanded velocities integrated within the URDF limits, no physics.

Joints move exactly as commanded (clamped to their position limits). Grippers move towards
their set-points at :data:`GRIPPER_RATE_PER_S` and stop where their fingers touch an object
between them (:mod:`.fingers`; a seated object is not touched, as in MuJoCo where it collides
with nothing). An object follows the first gripper (or the hand's palm) that
holds it rigidly, or its seat's object; an object let go free drops straight down onto the
table's top or a static object's box under it, keeping its orientation. The person's hand
and forearm do not collide with anything.
"""

from __future__ import annotations

import math

import numpy as np

from tandem.baxter import GRIPPERS

from .backend import Backend
from .fingers import FingerTouch, between_fingers
from .grasp import CLOSING_SETPOINT, HUMAN
from .kinematics import ARM_JOINT_NAMES, BaxterKinematics
from .scene import Geom, Scene, SceneObject
from .spatial import Transform

__all__ = ["GRIPPER_RATE_PER_S", "KinematicBackend"]

GRIPPER_RATE_PER_S = 2.0
MAX_STEP_S = 0.005
TOUCH_TOLERANCE = 1e-6
"""Closure within this of an object's touch closure touches it (rounding of carried poses)."""


class KinematicBackend(Backend):
    """Baxter and the cell as pure kinematics (integration step at most 5 ms)."""

    name = "kinematic"

    def __init__(self, scene: Scene, kinematics: BaxterKinematics | None = None) -> None:
        super().__init__(scene, kinematics)
        self._time_s = 0.0
        self._positions = np.array([scene.home[name] for name in ARM_JOINT_NAMES])
        self._velocities = np.zeros(len(ARM_JOINT_NAMES))
        self._closures = dict.fromkeys(GRIPPERS.values(), 0.0)
        self._objects = {item.name: Transform.from_pose(item.pose) for item in scene.objects}
        self._offsets: dict[str, Transform] = {}  # object -> pose in its carrier's frame
        self._items = {item.name: item for item in scene.objects}

    @property
    def time_s(self) -> float:
        return self._time_s

    def joint_positions(self) -> np.ndarray:
        return self._positions.copy()

    def joint_velocities(self) -> np.ndarray:
        return self._velocities.copy()

    def gripper_closures(self) -> dict[str, float]:
        return dict(self._closures)

    def object_poses(self) -> dict[str, Transform]:
        return dict(self._objects)

    def _hold(self) -> None:
        self._velocities = np.zeros(len(ARM_JOINT_NAMES))

    def _advance(self, duration_s: float) -> None:
        remaining = duration_s
        while remaining > 1e-12:
            step = min(MAX_STEP_S, remaining)
            previous = self._positions
            self._positions = np.clip(
                previous + self.velocity_command * step, self.lower, self.upper
            )
            self._velocities = (self._positions - previous) / step
            self._time_s += step
            remaining -= step
            self._carry()
            touches = self._touches()
            touching: dict[str, str | None] = {}
            for gripper, setpoint in self.closure_setpoints.items():
                closure = self._closures[gripper]
                reach = GRIPPER_RATE_PER_S * step
                target = closure + float(np.clip(setpoint - closure, -reach, reach))
                touch = touches.get(gripper)
                if touch is not None and (
                    closure <= touch.closure + TOUCH_TOLERANCE
                    or self.holdings.held(gripper) == touch.object
                ):
                    target = min(target, touch.closure)  # the fingers stop on the object
                self._closures[gripper] = target
                # touching: the fingers are at the object's width (not closed past it before)
                touched = touch is not None and abs(target - touch.closure) <= TOUCH_TOLERANCE
                touching[gripper] = touch.object if touch is not None and touched else None
            self._update_grasps(touching)

    def _touches(self) -> dict[str, FingerTouch]:
        """What is between each closing (or holding) gripper's fingers."""
        closing = [
            gripper
            for gripper, setpoint in self.closure_setpoints.items()
            if setpoint >= CLOSING_SETPOINT
        ]
        if not closing:
            return {}
        frames = self.gripper_poses()
        seated = self.fastenings.seated()
        movable = [item for item in self.scene.movable if item.name not in seated]
        touches = {}
        for gripper in closing:
            touch = between_fingers(gripper, frames[gripper], movable, self._objects)
            if touch is not None:
                touches[gripper] = touch
        return touches

    def _carry(self) -> None:
        if self._offsets:
            frames = self._holder_frames()
            for name, offset in self._offsets.items():
                carrier = self.holdings.carrier(name)
                if carrier is not None:
                    self._objects[name] = frames[carrier].compose(offset)
        for name in self.fastenings.seated():
            self._objects[name] = self.fastenings.world_pose(name, self._objects)

    def _move_hand(self) -> None:
        self._carry()

    def _refresh(self, name: str) -> None:
        self._offsets.pop(name, None)
        if self.fastenings.seat_of(name) is not None:
            self._objects[name] = self.fastenings.world_pose(name, self._objects)
            return
        carrier = self.holdings.carrier(name)
        if carrier is not None:
            frame = self._holder_frames()[carrier]
            self._offsets[name] = frame.inverse().compose(self._objects[name])
            return
        self._drop(name)

    def _place(self, name: str, pose: Transform) -> None:
        self._objects[name] = pose

    def _drop(self, name: str) -> None:
        """Lowers ``name`` onto what is under its origin: the table top or a static box."""
        pose = self._objects[name]
        item = self._items[name]
        bottom = min(_lowest(geom, pose) for geom in item.geoms)
        support = self._support(float(pose.position[0]), float(pose.position[1]))
        if bottom > support:
            self._objects[name] = Transform(
                pose.position - np.array([0.0, 0.0, bottom - support]), pose.rotation
            )

    def _support(self, x: float, y: float) -> float:
        heights = [self.scene.table.height]
        for item in self._items.values():
            if item.static:
                heights.extend(_box_top(geom, item, x, y) for geom in item.geoms)
        return max(heights)

    def _holder_frames(self) -> dict[str, Transform]:
        return {**self.gripper_poses(), HUMAN: self.hand.palm}


def _lowest(geom: Geom, pose: Transform) -> float:
    """World z of the lowest point of ``geom`` on an object at ``pose`` [m]."""
    frame = pose.compose(Transform.from_pose((*geom.position, *geom.orientation)))
    row = frame.rotation[2]
    if geom.type == "box":
        return float(frame.position[2] - np.abs(row) @ np.asarray(geom.size))
    radius, half_length = geom.size
    vertical = abs(float(row[2]))
    if geom.type == "capsule":
        return float(frame.position[2]) - half_length * vertical - radius
    side = radius * math.sqrt(max(0.0, 1.0 - vertical * vertical))
    return float(frame.position[2]) - half_length * vertical - side


def _box_top(geom: Geom, item: SceneObject, x: float, y: float) -> float:
    """World z of the top of a static object's box geom over (x, y) [m] (its axis-aligned
    footprint), or -inf when (x, y) is not over it or it is not a box."""
    if geom.type != "box":
        return -math.inf
    pose = Transform.from_pose(item.pose)
    centre = pose.apply(np.asarray(geom.position))
    half = np.abs(pose.rotation @ Transform.from_pose((0, 0, 0, *geom.orientation)).rotation)
    extent = half @ np.asarray(geom.size)
    if abs(x - centre[0]) > extent[0] or abs(y - centre[1]) > extent[1]:
        return -math.inf
    return float(centre[2] + extent[2])
