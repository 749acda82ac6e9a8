"""Where an object's collision shapes reach lowest: for the sim's settling and the controller's
held objects above the table."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cache

import numpy as np

from .messages import Geom

__all__ = ["lowest_point", "reach", "rotation_matrix"]


def rotation_matrix(quaternion: Sequence[float]) -> np.ndarray:
    """The rotation of the unit quaternion (qw, qx, qy, qz) (normalised first)."""
    w, x, y, z = np.asarray(quaternion, dtype=float) / math.sqrt(
        sum(value * value for value in quaternion)
    )
    return np.array(
        (
            (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
        )
    )


def lowest_point(geom: Geom, rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    """The world position [m] of the lowest point (least z) of ``geom`` on a body at
    ``rotation`` (3 x 3) and ``position`` [m]: a box's lowest corner, a capsule's lowest
    point, a cylinder's lowest rim point (its bottom centre when it stands upright)."""
    frame = rotation @ _orientation(geom.orientation)
    centre = position + rotation @ np.asarray(geom.position, dtype=float)
    if geom.type == "box":
        downwards = -np.where(frame[2] > 0.0, 1.0, -1.0) * np.asarray(geom.size)
        return centre + frame @ downwards
    radius, half_length = geom.size
    axis = frame[:, 2]
    end = centre - math.copysign(half_length, axis[2]) * axis
    if geom.type == "capsule":
        return end - np.array((0.0, 0.0, radius))
    down = np.array((0.0, 0.0, -1.0))
    across = down - (down @ axis) * axis  # downwards within the end's plane
    norm = float(np.linalg.norm(across))
    return end if norm < 1e-12 else end + radius * across / norm


def reach(geom: Geom) -> float:
    """How far from its body frame's origin ``geom`` reaches at most [m]."""
    centre = math.sqrt(sum(value * value for value in geom.position))
    if geom.type == "box":
        return centre + math.sqrt(sum(value * value for value in geom.size))
    radius, half_length = geom.size
    return centre + half_length + radius


@cache
def _orientation(quaternion: tuple[float, float, float, float]) -> np.ndarray:
    """:func:`rotation_matrix` of a geom's orientation, computed once (read-only)."""
    matrix = rotation_matrix(quaternion)
    matrix.flags.writeable = False
    return matrix
