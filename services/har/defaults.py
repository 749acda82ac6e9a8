"""The shipped models of the assembly gestures, trained on the synthetic generator."""

from __future__ import annotations

from pathlib import Path

from .model import ModelSet
from .preprocess import FilterSpec
from .synthetic import ASSEMBLY_GESTURES, generate, generate_idle
from .training import TrainingConfig, train

__all__ = [
    "ASSEMBLY_CONFIG",
    "CONTEXT_S",
    "DEFAULT_MODELS",
    "IDLE_S",
    "IDLE_SEEDS",
    "TRAINING_RATE_HZ",
    "TRAINING_SEEDS",
    "train_assembly_models",
]

DEFAULT_MODELS = Path(__file__).parent / "models" / "assembly.npz"
"""Where the shipped models are."""

TRAINING_SEEDS = range(0, 100)
"""Generator seeds (one person each) of the training recordings; evaluation uses others."""

TRAINING_RATE_HZ = 50.0
"""Sample rate of the generated training recordings [Hz]."""

CONTEXT_S = (1.0, 3.0)
"""Idle motion before and after each generated gesture [s]."""

IDLE_SEEDS = range(0, 20)
"""Seeds of the idle recordings that set the rejection thresholds."""

IDLE_S = 20.0
"""Length of each idle recording [s]."""

ASSEMBLY_CONFIG = TrainingConfig(
    rate_hz=32.0,
    # gestures of 2-4 s: a gravity filter of 0.25 Hz would blur the order of their rotations
    filter=FilterSpec(pass_hz=1.0, stop_hz=4.0),
    duration_fraction=1.0,  # the recordings give the gesture's span
    min_duration_s=0.5,
    variance_floor=0.2,
    body_variance_floor=0.2,
    threshold_quantile=1.0,
    threshold_margin=4.0,
)
"""Training settings of the shipped models."""


def train_assembly_models(seeds: range = TRAINING_SEEDS) -> ModelSet:
    """Trains the assembly-gesture models on generated recordings of ``seeds``."""
    recordings = {
        label: [generate(label, TRAINING_RATE_HZ, seed, context_s=CONTEXT_S) for seed in seeds]
        for label in ASSEMBLY_GESTURES
    }
    metadata = {
        "source": "tandem.har.synthetic (generated, not recorded)",
        "seeds": f"{seeds.start}..{seeds.stop - 1}",
        "idle_seeds": f"{IDLE_SEEDS.start}..{IDLE_SEEDS.stop - 1}",
        "rate_hz_generated": f"{TRAINING_RATE_HZ:g}",
    }
    idle = [generate_idle(IDLE_S, TRAINING_RATE_HZ, seed) for seed in IDLE_SEEDS]
    return train(recordings, ASSEMBLY_CONFIG, metadata=metadata, negatives=idle)
