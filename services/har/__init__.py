"""Wearable gesture recognition (Bruno et al., ICRA 2013; CASE 2012): per gesture, GMMs over
(t, gravity) and (t, body acceleration) trained offline, GMR expected curves, and an online
recogniser that slides a window per model over the stream; optionally a learned decision layer
over the models' distances and window cues picks the gesture; a gesture source that follows
every wearer of a cell and numbers their gestures. A library; the Zenoh service is an adapter
over the gesture source.

Names are imported on first use, so that the service loads only what recognition needs
(not training, evaluation or the person model)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from tandem.lazy import lazy_getattr

# two functions named as their modules: bound at once, as importing a module binds its name
from .cues import CUES, CueSpec, cues, cues_at
from .resample import StreamResampler, resample

if TYPE_CHECKING:
    from .bank import (
        PARTS,
        WindowBank,
    )
    from .dataset import (
        Example,
        held_still,
        load_dataset,
        wearer_of,
    )
    from .decision import (
        DecisionLayer,
    )
    from .defaults import (
        train_assembly_models,
    )
    from .errors import (
        DatasetError,
        HarError,
        ModelFileError,
        StreamError,
        TrainingError,
    )
    from .evaluation import (
        UNKNOWN,
        EvaluationReport,
        FilePrediction,
        evaluate,
        leave_one_wearer_out,
        score,
        stream_recording,
    )
    from .gmr import (
        ExpectedCurve,
        Mixture,
        fit_mixture,
        regress,
    )
    from .model import (
        GestureModel,
        ModelSet,
    )
    from .modelfile import (
        DEFAULT_MODELS,
        load_models,
        save_models,
    )
    from .mounting import (
        DEFAULT_MOUNTING,
        MountConfig,
        MountEstimator,
    )
    from .preprocess import (
        FEATURES,
        Calibration,
        FilterSpec,
        GravitySplitter,
        OrientationCalibrator,
        rest_rotation,
    )
    from .recogniser import (
        BatchResult,
        Detection,
        Recogniser,
    )
    from .source import (
        MAX_WEARERS,
        RECENT_GESTURES,
        REPLAY_S,
        GestureSource,
        Recognition,
    )
    from .stacking import (
        DecisionConfig,
        layer_inputs,
        train_with_decision,
        wearer_groups,
    )
    from .synthetic import (
        ASSEMBLY_GESTURES,
        Idle,
        Keyframe,
        Motion,
        Person,
        PickUp,
        PutDown,
        Screwing,
        Span,
        generate,
        generate_idle,
        generate_stream,
        motion,
    )
    from .training import (
        TrainingConfig,
        features_of,
        train,
        train_gesture,
    )

_MODULES = {
    "PARTS": "bank",
    "WindowBank": "bank",
    "Example": "dataset",
    "held_still": "dataset",
    "load_dataset": "dataset",
    "wearer_of": "dataset",
    "DecisionLayer": "decision",
    "train_assembly_models": "defaults",
    "DatasetError": "errors",
    "HarError": "errors",
    "ModelFileError": "errors",
    "StreamError": "errors",
    "TrainingError": "errors",
    "EvaluationReport": "evaluation",
    "FilePrediction": "evaluation",
    "UNKNOWN": "evaluation",
    "evaluate": "evaluation",
    "leave_one_wearer_out": "evaluation",
    "score": "evaluation",
    "stream_recording": "evaluation",
    "ExpectedCurve": "gmr",
    "Mixture": "gmr",
    "fit_mixture": "gmr",
    "regress": "gmr",
    "GestureModel": "model",
    "ModelSet": "model",
    "DEFAULT_MODELS": "modelfile",
    "load_models": "modelfile",
    "save_models": "modelfile",
    "DEFAULT_MOUNTING": "mounting",
    "MountConfig": "mounting",
    "MountEstimator": "mounting",
    "Calibration": "preprocess",
    "FEATURES": "preprocess",
    "FilterSpec": "preprocess",
    "GravitySplitter": "preprocess",
    "OrientationCalibrator": "preprocess",
    "rest_rotation": "preprocess",
    "BatchResult": "recogniser",
    "Detection": "recogniser",
    "Recogniser": "recogniser",
    "GestureSource": "source",
    "MAX_WEARERS": "source",
    "RECENT_GESTURES": "source",
    "REPLAY_S": "source",
    "Recognition": "source",
    "DecisionConfig": "stacking",
    "layer_inputs": "stacking",
    "train_with_decision": "stacking",
    "wearer_groups": "stacking",
    "ASSEMBLY_GESTURES": "synthetic",
    "Idle": "synthetic",
    "Keyframe": "synthetic",
    "Motion": "synthetic",
    "Person": "synthetic",
    "PickUp": "synthetic",
    "PutDown": "synthetic",
    "Screwing": "synthetic",
    "Span": "synthetic",
    "generate": "synthetic",
    "generate_idle": "synthetic",
    "generate_stream": "synthetic",
    "motion": "synthetic",
    "TrainingConfig": "training",
    "features_of": "training",
    "train": "training",
    "train_gesture": "training",
}
"""Public name -> the module that defines it."""


__getattr__ = lazy_getattr(__name__, _MODULES)


__all__ = [
    "ASSEMBLY_GESTURES",
    "CUES",
    "DEFAULT_MODELS",
    "DEFAULT_MOUNTING",
    "FEATURES",
    "MAX_WEARERS",
    "PARTS",
    "RECENT_GESTURES",
    "REPLAY_S",
    "UNKNOWN",
    "BatchResult",
    "Calibration",
    "CueSpec",
    "DatasetError",
    "DecisionConfig",
    "DecisionLayer",
    "Detection",
    "EvaluationReport",
    "Example",
    "ExpectedCurve",
    "FilePrediction",
    "FilterSpec",
    "GestureModel",
    "GestureSource",
    "GravitySplitter",
    "HarError",
    "Idle",
    "Keyframe",
    "Mixture",
    "ModelFileError",
    "ModelSet",
    "Motion",
    "MountConfig",
    "MountEstimator",
    "OrientationCalibrator",
    "Person",
    "PickUp",
    "PutDown",
    "Recogniser",
    "Recognition",
    "Screwing",
    "Span",
    "StreamError",
    "StreamResampler",
    "TrainingConfig",
    "TrainingError",
    "WindowBank",
    "cues",
    "cues_at",
    "evaluate",
    "features_of",
    "fit_mixture",
    "generate",
    "generate_idle",
    "generate_stream",
    "held_still",
    "layer_inputs",
    "leave_one_wearer_out",
    "load_dataset",
    "load_models",
    "motion",
    "regress",
    "resample",
    "rest_rotation",
    "save_models",
    "score",
    "stream_recording",
    "train",
    "train_assembly_models",
    "train_gesture",
    "train_with_decision",
    "wearer_groups",
    "wearer_of",
]
