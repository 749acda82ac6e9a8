"""The checks every Gaussian of a model file passes: symmetric, positive definite."""

from __future__ import annotations

import numpy as np

from .errors import HarError

__all__ = ["check_covariances"]


def check_covariances(covariances: np.ndarray, where: str) -> None:
    """Raises :class:`HarError` naming ``where`` unless every (d, d) matrix of
    ``covariances`` (..., d, d) is symmetric and positive definite."""
    if not np.allclose(covariances, np.swapaxes(covariances, -1, -2), atol=1e-9):
        raise HarError(f"{where}: covariances must be symmetric")
    if np.linalg.eigvalsh(covariances).min() <= 0.0:
        raise HarError(f"{where}: covariances must be positive definite")
