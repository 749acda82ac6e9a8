"""Angles between 3-vectors, as the cues and the turned windows measure them."""

from __future__ import annotations

import numpy as np

__all__ = ["angles_between"]


def angles_between(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """The angles [rad] between the 3-vectors of ``first`` and ``second`` (..., 3), shape
    (...), as atan2(|a x b|, a . b): accurate near 0, where arccos is not."""
    cross = (
        first[..., [1, 2, 0]] * second[..., [2, 0, 1]]
        - first[..., [2, 0, 1]] * second[..., [1, 2, 0]]
    )
    return np.arctan2(
        np.sqrt(np.einsum("...i,...i->...", cross, cross)),
        np.einsum("...i,...i->...", first, second),
    )
