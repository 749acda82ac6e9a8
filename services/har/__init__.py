"""Wearable gesture recognition (Bruno et al., ICRA 2013; CASE 2012): per gesture, GMMs over
(t, gravity) and (t, body acceleration) trained offline, GMR expected curves, and an online
recogniser that slides a window per model over the stream; optionally a learned decision layer
over the models' distances and window cues picks the gesture; a gesture source that follows
every wearer of a cell and numbers their gestures. A library; the Zenoh service is an adapter
over the gesture source."""

from .bank import PARTS, WindowBank
from .cues import CUES, CueSpec, cues, cues_at
from .dataset import Example, held_still, load_dataset, wearer_of
from .decision import DecisionLayer
from .defaults import DEFAULT_MODELS, train_assembly_models
from .errors import DatasetError, HarError, ModelFileError, StreamError, TrainingError
from .evaluation import (
    UNKNOWN,
    EvaluationReport,
    FilePrediction,
    evaluate,
    leave_one_wearer_out,
    score,
    stream_recording,
)
from .gmr import ExpectedCurve, Mixture, fit_mixture, regress
from .model import GestureModel, ModelSet
from .modelfile import load_models, save_models
from .mounting import DEFAULT_MOUNTING, MountConfig, MountEstimator
from .preprocess import (
    FEATURES,
    Calibration,
    FilterSpec,
    GravitySplitter,
    OrientationCalibrator,
    rest_rotation,
)
from .recogniser import BatchResult, Detection, Recogniser
from .resample import StreamResampler, resample
from .source import MAX_WEARERS, RECENT_GESTURES, REPLAY_S, GestureSource, Recognition
from .stacking import DecisionConfig, layer_inputs, train_with_decision, wearer_groups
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
from .training import TrainingConfig, features_of, train, train_gesture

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
