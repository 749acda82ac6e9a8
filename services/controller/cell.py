"""What the controller knows of the work cell: named poses, objects, grasp points, table."""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from tandem.messages import BackendDescription, ObjectPose

from .errors import CellError

__all__ = [
    "GRIPPER_DOWN",
    "Cell",
    "Grasp",
    "grasp_rotation",
    "se3_from_pose",
]

# Gripper frame orientation for a grasp of an object at yaw 0: z (the approach axis)
# pointing down, y (the fingers' closing axis) along world y.
GRIPPER_DOWN = pin.Quaternion(0.0, 0.0, 1.0, 0.0).toRotationMatrix()  # (w, x, y, z)
HORIZONTAL = 0.1
"""An object axis whose horizontal part is shorter than this (a unit vector's) is taken as
vertical: the grasp axis is then the object's x axis turned by 90 degrees."""


class Grasp(NamedTuple):
    """Where a gripper grasps an object.

    Attributes:
        target: Gripper frame placement in the world frame.
        point: Index of the grasp point among the object's :attr:`Cell.grasp_points`.
    """

    target: pin.SE3
    point: int


class Cell:
    """Named poses, objects, grasp points and the table of a backend description.

    Args:
        description: The backend's ``describe`` answer.

    Raises:
        CellError: When a named pose is not a valid pose.
    """

    def __init__(self, description: BackendDescription) -> None:
        self.backend = description.backend
        self.table_height = description.table_height
        self.objects = frozenset(description.objects)
        self.grasp_points = {
            name: tuple(np.asarray(point, dtype=float) for point in points)
            for name, points in description.grasp_points.items()
            if points
        }
        self.joints = {limits.name: limits for limits in description.joints}
        self.named_poses: dict[str, pin.SE3] = {}
        for name, pose in description.named_poses.items():
            self.named_poses[name] = se3_from_pose(pose, f"named pose {name!r}")

    def pose(self, arm: str, name: str) -> pin.SE3:
        """The gripper target ``arm/name`` (or ``name``) of the backend; raises CellError."""
        for key in (f"{arm}/{name}", name):
            if key in self.named_poses:
                return self.named_poses[key]
        known = sorted({key.split("/")[-1] for key in self.named_poses})
        raise CellError(f"unknown pose {name!r} for the {arm} arm; known: {', '.join(known)}")

    def has_pose(self, arm: str, name: str) -> bool:
        return f"{arm}/{name}" in self.named_poses or name in self.named_poses

    def check_object(self, name: str) -> None:
        """Raises CellError unless ``name`` is an object of the cell with grasp points."""
        if name not in self.objects:
            raise CellError(f"unknown object {name!r}; the cell has {sorted(self.objects)}")
        if name not in self.grasp_points:
            raise CellError(f"object {name!r} has no grasp point (it cannot be grasped)")

    def grasp(
        self,
        name: str,
        pose: ObjectPose,
        gripper_position: np.ndarray,
        gripper_rotation: np.ndarray | None = None,
    ) -> Grasp:
        """The grasp of object ``name`` at ``pose`` nearest to ``gripper_position`` [m], the
        gripper turned as :meth:`grasp_rotation` says (the turn nearest ``gripper_rotation``
        of the two that close the fingers along the object's grasp axis)."""
        self.check_object(name)
        placement = se3_from_pose((*pose.position, *pose.orientation), f"object {name!r}")
        points = [placement.act(point) for point in self.grasp_points[name]]
        nearest = int(np.argmin([np.linalg.norm(point - gripper_position) for point in points]))
        rotation = grasp_rotation(placement.rotation, gripper_rotation)
        return Grasp(pin.SE3(rotation, points[nearest]), nearest)

    def grasps(
        self, name: str, pose: ObjectPose, grippers: Mapping[str, pin.SE3]
    ) -> dict[str, Grasp]:
        """A grasp of object ``name`` at ``pose`` for each gripper of ``grippers`` (arm ->
        its placement now), at distinct grasp points: the assignment with the least total
        distance from the grippers to their points. Raises CellError when the object has
        fewer grasp points than grippers."""
        self.check_object(name)
        local = self.grasp_points[name]
        arms = list(grippers)
        if len(local) < len(arms):
            raise CellError(
                f"object {name!r} has {len(local)} grasp point(s): {len(arms)} grippers"
                " cannot grasp it at distinct points"
            )
        placement = se3_from_pose((*pose.position, *pose.orientation), f"object {name!r}")
        points = [placement.act(point) for point in local]
        distance = [
            [float(np.linalg.norm(point - grippers[arm].translation)) for point in points]
            for arm in arms
        ]
        best = min(
            itertools.permutations(range(len(points)), len(arms)),
            key=lambda chosen: sum(distance[i][p] for i, p in enumerate(chosen)),
        )
        return {
            arm: Grasp(
                pin.SE3(grasp_rotation(placement.rotation, grippers[arm].rotation), points[p]),
                p,
            )
            for arm, p in zip(arms, best, strict=True)
        }


def grasp_rotation(
    object_rotation: np.ndarray, gripper_rotation: np.ndarray | None = None
) -> np.ndarray:
    """The gripper frame's rotation for a grasp of an object turned by ``object_rotation``
    (world frame): approach axis pointing down, fingers closing along the object's grasp
    axis, its y axis (as :data:`GRIPPER_DOWN` does at yaw 0) projected on the horizontal
    (its x axis turned by 90 degrees when y is nearly vertical). The fingers are symmetric:
    of the two turns that do this, the one nearest ``gripper_rotation`` (the wrist turns
    least), or without it the one within 90 degrees of :data:`GRIPPER_DOWN`."""
    y_axis, x_axis = object_rotation[:, 1], object_rotation[:, 0]
    if math.hypot(y_axis[0], y_axis[1]) >= HORIZONTAL:
        yaw = math.atan2(-y_axis[0], y_axis[1])  # y turned by yaw: (-sin, cos)
    else:
        yaw = math.atan2(x_axis[1], x_axis[0])
    turns = [_about_z(yaw) @ GRIPPER_DOWN, _about_z(yaw + math.pi) @ GRIPPER_DOWN]
    reference = GRIPPER_DOWN if gripper_rotation is None else gripper_rotation
    angles = [float(np.linalg.norm(pin.log3(turn.T @ reference))) for turn in turns]
    return turns[int(np.argmin(angles))]


def _about_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def se3_from_pose(pose: Sequence[float], what: str = "pose") -> pin.SE3:
    """(x, y, z [m], qw, qx, qy, qz) -> SE3; raises CellError on NaN or a zero quaternion."""
    values = np.asarray(pose, dtype=float)
    if values.shape != (7,) or not np.all(np.isfinite(values)):
        raise CellError(f"{what}: need 7 finite numbers (x, y, z, qw, qx, qy, qz), got {pose}")
    norm = np.linalg.norm(values[3:])
    if not 0.5 < norm < 1.5:
        raise CellError(f"{what}: quaternion norm {norm:.3f} is not close to 1")
    qw, qx, qy, qz = values[3:] / norm
    return pin.SE3(pin.Quaternion(qw, qx, qy, qz).toRotationMatrix(), values[:3])
