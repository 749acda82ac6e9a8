"""The decision layer: which gesture a window is, from every model's distances and its cues.

The models' distances are per-step negative log-likelihoods of one moment-matched Gaussian per
step; how well they separate two gestures differs from pair to pair and between the gravity and
body parts (a posture model is sharp, a periodic one broad). A multinomial logistic regression,
trained on windows of wearers the models had not seen, weighs them: its inputs are, for every
(model, time scale), the gravity and body parts of the distance (through ``asinh``, which
keeps small distances and compresses large ones logarithmically), and the window cues
(:mod:`tandem.har.cues`), all standardised.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .cues import CUES, CueSpec
from .errors import HarError

__all__ = ["DecisionLayer"]


@dataclass(frozen=True, eq=False)
class DecisionLayer:
    """A multinomial logistic regression from layer inputs to gesture probabilities.

    Attributes:
        labels: The gestures, in the order of the probabilities.
        centre: Subtracted from each input before scaling, shape (F,).
        scale: Each centred input is divided by it, shape (F,), positive.
        coefficients: Weights of the standardised inputs, shape (len(labels), F).
        intercepts: Shape (len(labels),).
        cues: The window the cues are computed over.
    """

    labels: tuple[str, ...]
    centre: np.ndarray
    scale: np.ndarray
    coefficients: np.ndarray
    intercepts: np.ndarray
    cues: CueSpec = field(default_factory=CueSpec)

    def __post_init__(self) -> None:
        labels = tuple(self.labels)
        if len(labels) < 2 or len(set(labels)) != len(labels):
            raise HarError(f"decision: labels must be at least two unique names, got {labels}")
        arrays = {
            name: np.asarray(getattr(self, name), dtype=float)
            for name in ("centre", "scale", "coefficients", "intercepts")
        }
        inputs = arrays["centre"].shape[0] if arrays["centre"].ndim == 1 else -1
        shapes = {
            "centre": (inputs,),
            "scale": (inputs,),
            "coefficients": (len(labels), inputs),
            "intercepts": (len(labels),),
        }
        for name, shape in shapes.items():
            if inputs <= len(CUES) or arrays[name].shape != shape:
                raise HarError(
                    f"decision: {name} must have shape {shape} (F > {len(CUES)} inputs), "
                    f"got {arrays[name].shape}"
                )
            if not np.all(np.isfinite(arrays[name])):
                raise HarError(f"decision: {name} must be finite")
        if np.any(arrays["scale"] <= 0.0):
            raise HarError("decision: scale must be positive")
        object.__setattr__(self, "labels", labels)
        for name, value in arrays.items():
            object.__setattr__(self, name, value)

    @property
    def distance_inputs(self) -> int:
        """Inputs taken from the distances: models x scales x 2 parts."""
        return len(self.centre) - len(CUES)

    @staticmethod
    def inputs(parts: np.ndarray, cues: np.ndarray) -> np.ndarray:
        """Layer inputs (E, F) from part distances (E, models, scales, 2) (finite) and cues
        (E, len(CUES))."""
        return np.hstack(
            (np.arcsinh(parts.reshape(len(parts), int(np.prod(parts.shape[1:])))), cues)
        )

    def log_probabilities(self, inputs: np.ndarray) -> np.ndarray:
        """Log-probabilities of the labels, shape (E, len(labels)), for inputs (E, F)."""
        logits = ((inputs - self.centre) / self.scale) @ self.coefficients.T + self.intercepts
        return logits - np.logaddexp.reduce(logits, axis=1, keepdims=True)
