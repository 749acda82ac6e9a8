"""Fixtures of the HAR tests: the shipped models, a small synthetic model set, WHARF's place."""

from __future__ import annotations

from pathlib import Path

import pytest

from tandem.har import ASSEMBLY_GESTURES, ModelSet, TrainingConfig, generate, load_models, train
from tandem.har.defaults import DEFAULT_MODELS

WHARF = Path(__file__).resolve().parents[3] / "shared" / "data" / "wharf"


@pytest.fixture(scope="session")
def shipped() -> ModelSet:
    """The shipped assembly-gesture models."""
    return load_models(DEFAULT_MODELS)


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
