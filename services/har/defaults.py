"""The shipped models of the assembly gestures, trained on simulated persons at work.

The training recordings are sessions of the persons :data:`TRAINING_PERSONS` of the person
model (:mod:`tandem.human.population`, ``docs/human.md``), performing the screwing task's
primitives in the offline stand-in cell (:mod:`tandem.human.generation`); persons from
:data:`~tandem.human.population.HELD_OUT_START` on are never used, so that they measure it.
"""

from __future__ import annotations

from tandem.human.generation import cut_gestures, record_session
from tandem.human.population import TRAINING_IDS
from tandem.recordings import Recording

from .model import ModelSet
from .preprocess import FilterSpec
from .training import TrainingConfig, train

__all__ = [
    "ASSEMBLY_CONFIG",
    "CONTEXT_S",
    "IDLE_S",
    "NEGATIVE_PERSONS",
    "TRAINING_PERSONS",
    "TRAINING_RATE_HZ",
    "TRAINING_SEEDS",
    "train_assembly_models",
    "training_recordings",
]

TRAINING_PERSONS = range(0, 60)
"""Persons of the training recordings (within the person model's training ids)."""
TRAINING_SEEDS = TRAINING_PERSONS
"""The same: the generator's seeds are the persons."""
assert TRAINING_PERSONS.stop <= TRAINING_IDS.stop

NEGATIVE_PERSONS = range(0, 30)
"""Persons whose idling and handovers (no gesture) set the rejection thresholds."""

TRAINING_RATE_HZ = 50.0
"""Sample rate of the generated training recordings [Hz]."""

CONTEXT_S = (0.05, 4.0)
"""Idling before, between and after the actions of a session [s]: from almost none (in the
live cell the person acts as soon as it is their turn, one action straight after another) to
a few seconds."""

IDLE_S = 30.0
"""Length of each idle session [s]."""

ASSEMBLY_CONFIG = TrainingConfig(
    rate_hz=32.0,
    # gestures of 2-10 s: a gravity filter of 0.25 Hz would blur the order of their rotations
    filter=FilterSpec(pass_hz=1.0, stop_hz=4.0),
    duration_fraction=1.0,  # the recordings give the gesture's span
    min_duration_s=0.5,
    max_duration_s=12.0,
    # about one stroke (chosen on validation persons 100-119, docs/human.md): a model of the
    # whole gesture averages strokes out of phase
    repeated_s={"screwing": 0.8},
    scales=(0.8, 0.9, 1.0, 1.12, 1.25),
    alignment_rounds=3,
    steps=48,
    variance_floor=0.2,
    body_variance_floor=0.2,
    threshold_quantile=1.0,
    threshold_margin=4.0,
    # chosen on validation persons 100-119, both spreads (docs/har.md)
    idle_components=16,
    idle_margin=10.0,
)
"""Training settings of the shipped models."""


def training_recordings(
    persons: range = TRAINING_PERSONS, negative_persons: range = NEGATIVE_PERSONS
) -> tuple[dict[str, list[Recording]], list[Recording]]:
    """(gesture label -> recordings, negative recordings) of simulated persons: two
    ``screwing`` sessions of each person (seeds 0 and 1) cut per gesture; the idle, handover
    and ``pick_place`` (the screwing session without the screwing: a negative for the
    screwing model only) sessions of ``negative_persons`` whole."""
    recordings: dict[str, list[Recording]] = {}
    for person in persons:
        for seed in (0, 1):
            session = record_session(person, "screwing", seed, idle_s=CONTEXT_S)
            for cut in cut_gestures(session):
                recordings.setdefault(cut.metadata["label"], []).append(cut)
    negatives = [
        record_session(person, kind, 0, idle_s=CONTEXT_S, duration_s=IDLE_S).recording
        for person in negative_persons
        for kind in ("idle", "handover", "pick_place")
    ]
    return recordings, negatives


def train_assembly_models(
    persons: range = TRAINING_PERSONS, negative_persons: range = NEGATIVE_PERSONS
) -> ModelSet:
    """Trains the assembly-gesture models on simulated training persons."""
    if persons.stop > TRAINING_IDS.stop or negative_persons.stop > TRAINING_IDS.stop:
        raise ValueError(f"persons: training uses only ids in {TRAINING_IDS}")
    recordings, negatives = training_recordings(persons, negative_persons)
    metadata = {
        "source": "tandem.human simulated persons (generated, not recorded)",
        "persons": f"{persons.start}..{persons.stop - 1}",
        "negative_persons": f"{negative_persons.start}..{negative_persons.stop - 1}",
        "rate_hz_generated": f"{TRAINING_RATE_HZ:g}",
    }
    return train(recordings, ASSEMBLY_CONFIG, metadata=metadata, negatives=negatives)
