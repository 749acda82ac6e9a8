"""Fixtures of the HAR tests: the shipped models, the synthetic generator's models, a small
synthetic model set, WHARF's place."""

from __future__ import annotations

from pathlib import Path

import pytest

from tandem.har import (
    ASSEMBLY_GESTURES,
    FilterSpec,
    ModelSet,
    TrainingConfig,
    generate,
    generate_idle,
    load_models,
    save_models,
    train,
)
from tandem.har.modelfile import DEFAULT_MODELS

WHARF = Path(__file__).resolve().parents[3] / "shared" / "data" / "wharf"


@pytest.fixture(scope="session")
def shipped() -> ModelSet:
    """The shipped assembly-gesture models."""
    return load_models(DEFAULT_MODELS)


SYNTHETIC_CONFIG = TrainingConfig(
    rate_hz=32.0,
    filter=FilterSpec(pass_hz=1.0, stop_hz=4.0),
    duration_fraction=1.0,
    min_duration_s=0.5,
    variance_floor=0.2,
    body_variance_floor=0.2,
    threshold_quantile=1.0,
    threshold_margin=4.0,
)
"""The settings the shipped models had when they were trained on the synthetic generator."""


@pytest.fixture(scope="session")
def synthetic_models() -> ModelSet:
    """Models of the synthetic generator's gestures (the recogniser's tests stream its
    recordings; the shipped models are trained on simulated persons): 100 generated people,
    one repetition each with 1-3 s of idle motion, thresholds under 20 idle recordings."""
    recordings = {
        label: [generate(label, 50.0, seed, context_s=(1.0, 3.0)) for seed in range(100)]
        for label in ASSEMBLY_GESTURES
    }
    idle = [generate_idle(20.0, 50.0, seed) for seed in range(20)]
    return train(recordings, SYNTHETIC_CONFIG, negatives=idle)


@pytest.fixture(scope="session")
def synthetic_model_file(
    synthetic_models: ModelSet, tmp_path_factory: pytest.TempPathFactory
) -> Path:
    """:func:`synthetic_models` in a model file, for the HAR service's ``--models``."""
    path = tmp_path_factory.mktemp("models") / "synthetic.npz"
    save_models(path, synthetic_models)
    return path


@pytest.fixture(scope="session")
def small_models() -> ModelSet:
    """Models trained in a second on a few generated recordings (with 1-2 s of idle motion
    first, so with orientation calibration)."""
    recordings = {
        label: [generate(label, 50.0, seed, context_s=(1.0, 2.0)) for seed in range(8)]
        for label in ASSEMBLY_GESTURES
    }
    config = TrainingConfig(duration_fraction=1.0, min_duration_s=0.5, calibration_s=1.0)
    return train(recordings, config)


@pytest.fixture
def wharf() -> Path:
    """The WHARF data set (research-only licence: read in place, never copied)."""
    if not (WHARF / "Walk").is_dir():
        pytest.skip(f"the WHARF data set is not at {WHARF}")
    return WHARF
