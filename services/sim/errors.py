"""Exceptions of the sim: each names what was rejected and why."""

from __future__ import annotations

from tandem.errors import TandemError

__all__ = ["BackendError", "HandActionRejected", "JointCommandRejected"]


class BackendError(TandemError, ValueError):
    """A backend cannot be built or cannot do what it was asked."""


class JointCommandRejected(BackendError):
    """A joint command was rejected (unknown joint or gripper, velocity over the limit)."""


class HandActionRejected(BackendError):
    """A human hand action cannot be done (nothing to take, nothing held, unknown object)."""
