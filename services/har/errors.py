"""The errors of the recogniser, each naming what is wrong and where."""

from __future__ import annotations

from tandem.errors import TandemError

__all__ = ["DatasetError", "HarError", "ModelFileError", "StreamError", "TrainingError"]


class HarError(TandemError, ValueError):
    """Base of every HAR error."""


class StreamError(HarError):
    """An accelerometer batch cannot be used (shape, NaN, time going back); nothing changed."""


class ModelFileError(HarError):
    """A model file cannot be read: missing, not a Tandem HAR model, wrong version, bad arrays."""


class DatasetError(HarError):
    """A data folder cannot be used: missing, empty, unreadable recordings, unknown classes."""


class TrainingError(HarError):
    """Training cannot proceed: too few examples, bad parameters."""
