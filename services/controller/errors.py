"""Exceptions of the controller: each names what was rejected and why."""

from __future__ import annotations

from tandem.errors import TandemError

__all__ = [
    "CellError",
    "ControlTaskError",
    "ControllerError",
    "ModelError",
    "QPSolverError",
    "RobotCommandRejected",
]


class ControllerError(TandemError, ValueError):
    """The controller cannot use what it was given (a model, task, QP, cell or command)."""


class ModelError(ControllerError):
    """A joint or frame name, or a configuration, does not fit the model."""


class QPSolverError(ControllerError):
    """A QP is malformed (shapes, NaN) or a solver name is unknown."""


class CellError(ControllerError):
    """A command names a pose or object the cell does not have, or a pose is unusable."""


class ControlTaskError(ControllerError):
    """A task of the hierarchy was built with unusable parameters (names, gains, targets)."""


class RobotCommandRejected(ControllerError):
    """A robot command cannot be carried out; it never moves the robot."""
