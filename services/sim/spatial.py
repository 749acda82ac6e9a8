"""Rigid transforms as (position, rotation matrix) pairs, and conversions to message poses."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from tandem.messages import Pose

__all__ = ["Transform"]


class Transform(NamedTuple):
    """A rigid transform: ``position`` (3,) [m] and ``rotation`` (3, 3)."""

    position: np.ndarray
    rotation: np.ndarray

    @classmethod
    def from_pose(cls, pose: Pose) -> Transform:
        """From (x, y, z, qw, qx, qy, qz)."""
        qw, qx, qy, qz = pose[3:]
        rotation = pin.Quaternion(qw, qx, qy, qz).normalized().toRotationMatrix()
        return cls(np.array(pose[:3], dtype=float), rotation)

    def to_pose(self) -> Pose:
        """As (x, y, z, qw, qx, qy, qz), with qw >= 0."""
        x, y, z, w = pin.Quaternion(self.rotation).coeffs()
        sign = -1.0 if w < 0 else 1.0
        px, py, pz = self.position
        return (
            float(px), float(py), float(pz),
            float(sign * w), float(sign * x), float(sign * y), float(sign * z),
        )  # fmt: skip

    def apply(self, point: np.ndarray) -> np.ndarray:
        """``point`` [m] of this transform's frame, in the outer frame."""
        return self.position + self.rotation @ point

    def compose(self, inner: Transform) -> Transform:
        """``self * inner``."""
        return Transform(self.apply(inner.position), self.rotation @ inner.rotation)

    def inverse(self) -> Transform:
        return Transform(-self.rotation.T @ self.position, self.rotation.T)
