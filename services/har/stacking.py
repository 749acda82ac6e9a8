"""Training of the decision layer on windows of training wearers the models had not seen.

The layer must learn how the distances of an unseen person look, not those of the people the
models were fitted to (their own distances are small). So the training wearers are split into
``folds`` groups; for each group, models are trained on the other groups and every window of
the group's recordings is scored with them (out-of-fold windows). The layer is fitted to those
windows, and the final models are trained on every recording.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from sklearn.linear_model import LogisticRegression

from tandem.recordings import Recording

from .bank import WindowBank
from .cues import CueSpec, cues_at
from .dataset import held_still
from .decision import DecisionLayer
from .errors import TrainingError
from .model import ModelSet
from .preprocess import GravitySplitter
from .resample import resample
from .training import Progress, TrainingConfig, train

__all__ = ["DecisionConfig", "fit_layer", "layer_inputs", "train_with_decision", "wearer_groups"]

CHUNK_ROWS = 256
"""Windows scored per batch of array operations (bounds the memory of long recordings)."""


@dataclass(frozen=True)
class DecisionConfig:
    """How the decision layer is trained (fixed a priori, not tuned on WHARF).

    Attributes:
        folds: Groups of training wearers for the out-of-fold windows.
        stride: Every ``stride``-th window of a recording is a training example.
        regularisation: Inverse L2 penalty of the logistic regression (scikit-learn's C).
        cues: The window of the cues.
        turned: Also train the turned layer (``ModelSet.turned_decision``), on the same
            windows' turned distances (off by default: it recognises gestures from a sensor
            mounted otherwise, but also takes idle motion for gestures there).
    """

    folds: int = 3
    stride: int = 4
    regularisation: float = 1.0
    cues: CueSpec = field(default_factory=CueSpec)
    turned: bool = False

    def __post_init__(self) -> None:
        if self.folds < 2 or self.stride < 1 or not self.regularisation > 0.0:
            raise TrainingError(
                f"decision config: need folds >= 2, stride >= 1, regularisation > 0, got {self}"
            )


def wearer_groups(counts: Mapping[str, int], folds: int) -> list[list[str]]:
    """Wearers split into ``folds`` groups of about equal recordings (``counts``: wearer ->
    recordings), the wearers with most recordings placed first, each in the smallest group."""
    if len(counts) < folds:
        raise TrainingError(
            f"decision layer: {len(counts)} wearer(s) for {folds} folds; need one per fold"
        )
    groups: list[list[str]] = [[] for _ in range(folds)]
    sizes = [0] * folds
    for wearer in sorted(counts, key=lambda name: (-counts[name], name)):
        smallest = sizes.index(min(sizes))
        groups[smallest].append(wearer)
        sizes[smallest] += counts[wearer]
    return groups


def layer_inputs(
    models: ModelSet,
    recording: Recording,
    cue_spec: CueSpec,
    stride: int = 1,
    turned: bool = False,
) -> np.ndarray:
    """Decision-layer inputs (W, F) of every ``stride``-th window of ``recording`` where
    every model's window is inside it (the first such one included), as the recogniser
    computes them when the evaluation streams the whole recording (a span in its metadata is
    not used; a recording shorter than the longest window is held still at both ends to fill
    one); with ``turned``, of the turned distances (the turned layer's inputs)."""
    return _inputs_by_kind(models, recording, cue_spec, stride, (turned,))[turned]


def _inputs_by_kind(
    models: ModelSet,
    recording: Recording,
    cue_spec: CueSpec,
    stride: int,
    kinds: tuple[bool, ...],
) -> dict[bool, np.ndarray]:
    """:func:`layer_inputs` for each of ``kinds`` (False: as read, True: turned), the
    features and cues computed once."""
    padded = held_still(recording, models.history_length / models.rate_hz)
    _, acceleration = resample(padded.stamps, padded.acceleration, models.rate_hz)
    history = GravitySplitter(models.rate_hz, models.filter, models.filter_design).push(
        acceleration
    )
    bank = WindowBank(models.models, models.rate_hz)
    ends = np.arange(models.history_length - 1, len(history), stride)
    chunks: dict[bool, list[np.ndarray]] = {kind: [] for kind in kinds}
    for rows in np.array_split(ends, max(1, len(ends) // CHUNK_ROWS)):
        cue_rows = cues_at(history, rows, models.rate_hz, cue_spec)
        for kind in kinds:
            parts = (
                bank.turned_part_distances_at(history, rows)[0]
                if kind
                else bank.part_distances_at(history, rows)
            )
            chunks[kind].append(DecisionLayer.inputs(parts, cue_rows))
    return {kind: np.vstack(chunks[kind]) for kind in kinds}


def train_with_decision(
    recordings: Mapping[str, Sequence[Recording]],
    wearers: Mapping[str, Sequence[str]],
    config: TrainingConfig | None = None,
    decision: DecisionConfig | None = None,
    progress: Progress | None = None,
    metadata: Mapping[str, str] | None = None,
) -> ModelSet:
    """Models of every label of ``recordings`` (as :func:`~tandem.har.training.train`) and
    a decision layer over them; ``wearers[label][i]`` is who performed
    ``recordings[label][i]``; with ``decision.turned``, the turned layer too.
    ``progress(done, total, what)`` is called after each step."""
    config = config or TrainingConfig()
    decision = decision or DecisionConfig()
    if config.calibration_s != 0.0:
        raise TrainingError("decision layer: orientation calibration is not supported with it")
    for label, of_label in recordings.items():
        if len(wearers.get(label, ())) != len(of_label):
            raise TrainingError(f"{label}: need one wearer per recording")
    counts = Counter(wearer for label in recordings for wearer in wearers[label])
    groups = wearer_groups(counts, decision.folds)
    labels = tuple(recordings)
    kinds = (False, True) if decision.turned else (False,)
    examples: dict[bool, list[np.ndarray]] = {kind: [] for kind in kinds}
    targets: list[np.ndarray] = []
    weights: list[np.ndarray] = []
    steps = decision.folds + 1
    for done, group in enumerate(groups, start=1):
        held_out = set(group)
        inner = {
            label: [
                recording
                for recording, wearer in zip(recordings[label], wearers[label], strict=True)
                if wearer not in held_out
            ]
            for label in labels
        }
        try:
            models = train(inner, config)
        except TrainingError as error:
            raise TrainingError(
                f"decision layer, fold {done} (held out: {', '.join(group)}): {error}"
            ) from error
        for target, label in enumerate(labels):
            for recording, wearer in zip(recordings[label], wearers[label], strict=True):
                if wearer not in held_out:
                    continue
                inputs = _inputs_by_kind(models, recording, decision.cues, decision.stride, kinds)
                count = len(inputs[False])
                if not count:
                    continue
                for kind in kinds:
                    examples[kind].append(inputs[kind])
                targets.append(np.full(count, target))
                weights.append(np.full(count, 1.0 / count))
        if progress is not None:
            progress(done, steps, f"fold {done}")
    layer = fit_layer(labels, examples[False], targets, weights, decision)
    turned = (
        fit_layer(labels, examples[True], targets, weights, decision) if decision.turned else None
    )
    models = train(recordings, config, metadata=metadata)
    if progress is not None:
        progress(steps, steps, "final models")
    return replace(models, decision=layer, turned_decision=turned)


def fit_layer(
    labels: tuple[str, ...],
    examples: list[np.ndarray],
    targets: list[np.ndarray],
    weights: list[np.ndarray],
    decision: DecisionConfig,
) -> DecisionLayer:
    """The layer fitted to windows: ``examples[i]`` (W_i, F) are the inputs of one
    recording, ``targets[i]`` their label index (into ``labels``), ``weights[i]`` their
    weights; weights are normalised so that every label weighs the same."""
    present = {int(target[0]) for target in targets}
    missing = [label for index, label in enumerate(labels) if index not in present]
    if missing:
        raise TrainingError(f"decision layer: no out-of-fold window of {', '.join(missing)}")
    inputs, target, weight = np.vstack(examples), np.concatenate(targets), np.concatenate(weights)
    for index in range(len(labels)):
        weight[target == index] /= weight[target == index].sum()
    centre = inputs.mean(axis=0)
    scale = inputs.std(axis=0)
    scale[scale < 1e-9] = 1.0
    regression = LogisticRegression(
        C=decision.regularisation, solver="newton-cholesky", max_iter=200
    )
    regression.fit((inputs - centre) / scale, target, sample_weight=weight * len(target))
    coefficients, intercepts = regression.coef_, regression.intercept_
    if len(labels) == 2:  # scikit-learn keeps one row, the logit of the second label
        coefficients = np.vstack((-coefficients / 2.0, coefficients / 2.0))
        intercepts = np.concatenate((-intercepts / 2.0, intercepts / 2.0))
    return DecisionLayer(labels, centre, scale, coefficients, intercepts, decision.cues)
