"""The model file: one ``.npz`` archive, no pickle, validated on load.

It holds ``header``, a JSON document (UTF-8 bytes)::

    {"format": "tandem-har-models", "version": 7, "rate_hz": 32.0,
     "filter": {"pass_hz": ..., "stop_hz": ..., "ripple_db": ..., "attenuation_db": ...},
     "calibration": null or {"seconds": ..., "canonical": [x, y, z]},
     "decision": null or {"labels": [...], "cue_names": [...],
                          "cues": {"window_s": ..., "min_period_s": ..., "max_period_s": ...}},
     "turned_decision": null or the same keys as "decision",
     "idle": null or {"margin": ...},
     "models": [{"label": ..., "duration_s": ..., "threshold": ..., "scales": [...],
                 "components": [gravity, body], "repeated": false}, ...],
     "metadata": {...}}

and, for the i-th model, ``mean_i`` (T, 6) and ``covariance_i`` (T, 6, 6), float64; with a
decision layer, ``decision_centre`` (F,), ``decision_scale`` (F,), ``decision_coefficients``
(labels, F) and ``decision_intercepts`` (labels,), float64, and likewise ``turned_decision_*``
for a turned layer; ``filter_a`` (n, n), ``filter_b`` (n,), ``filter_c`` (n,) and ``filter_d``
(1,), float64: the gravity filter as designed for ``filter`` at ``rate_hz``
(:class:`~tandem.har.preprocess.GravityFilter`); with an idle model, ``idle_weights`` (K,),
``idle_means`` (K, 6) and ``idle_covariances`` (K, 6, 6), float64
(:class:`~tandem.har.idle.IdleModel`). Version 2 added ``calibration``, version 3
``decision``, version 4 the layers' ``cue_names`` (the cues changed: none depends on how the
sensor sits) and ``turned_decision``, version 5 ``repeated`` (a version 4 file is read with
``repeated`` false), version 6 the ``filter_*`` arrays (an older file's filter is designed
when it is read), version 7 ``idle`` (an older file has no idle model); older files are
refused with their version. ``cue_names`` must be the cues this Tandem computes
(:data:`~tandem.har.cues.CUES`), in order: a layer trained on other cues (the nine before the
jerk cues) is refused by them.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import asdict
from dataclasses import fields as dataclass_fields
from pathlib import Path
from typing import Any

import numpy as np

from .cues import CUES, CueSpec
from .decision import DecisionLayer
from .errors import HarError, ModelFileError
from .idle import IdleModel
from .model import LAYERS, GestureModel, ModelSet
from .preprocess import Calibration, FilterSpec, GravityFilter

__all__ = [
    "DECISION_ARRAYS",
    "DEFAULT_MODELS",
    "FILTER_ARRAYS",
    "FORMAT",
    "IDLE_ARRAYS",
    "READABLE_VERSIONS",
    "VERSION",
    "load_models",
    "save_models",
]

DEFAULT_MODELS = Path(__file__).parent / "models" / "assembly.npz"
"""Where the shipped models are (:mod:`~tandem.har.defaults` says how they are trained)."""

FORMAT = "tandem-har-models"
VERSION = 7
READABLE_VERSIONS = (4, 5, 6, 7)
"""Versions this Tandem reads (4: before ``repeated``; 4 and 5: before ``filter_*``; 4 to 6:
before ``idle``)."""

FILTER_ARRAYS = ("a", "b", "c", "d")
"""The arrays of the gravity filter's design, each stored as ``filter_<name>``."""

IDLE_ARRAYS = ("weights", "means", "covariances")
"""The arrays of the idle model, each stored as ``idle_<name>``."""

DECISION_ARRAYS = ("centre", "scale", "coefficients", "intercepts")
"""The arrays of a decision layer, each stored as ``<layer>_<name>``, the layer named as its
header key and ``ModelSet`` attribute (:data:`~tandem.har.model.LAYERS`)."""


def save_models(path: str | Path, models: ModelSet) -> None:
    """Writes ``models`` to ``path`` (an ``.npz`` file)."""
    header = {
        "format": FORMAT,
        "version": VERSION,
        "rate_hz": models.rate_hz,
        "filter": models.filter._asdict(),
        "calibration": None
        if models.calibration is None
        else {
            "seconds": models.calibration.seconds,
            "canonical": list(models.calibration.canonical),
        },
        "decision": _layer_entry(models.decision),
        "turned_decision": _layer_entry(models.turned_decision),
        "idle": None if models.idle is None else {"margin": models.idle.margin},
        "models": [
            {
                "label": model.label,
                "duration_s": model.duration_s,
                "threshold": model.threshold,
                "scales": list(model.scales),
                "components": list(model.components),
                "repeated": model.repeated,
            }
            for model in models.models
        ],
        "metadata": dict(models.metadata),
    }
    arrays: dict[str, Any] = {  # Any: numpy's stub takes ** keys for its own options
        "header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    }
    design = models.filter_design
    assert design is not None  # a model set designs its filter
    for name in FILTER_ARRAYS:
        arrays[f"filter_{name}"] = np.atleast_1d(np.asarray(getattr(design, name), dtype=float))
    for index, model in enumerate(models.models):
        arrays[f"mean_{index}"] = model.mean
        arrays[f"covariance_{index}"] = model.covariance
    for key in LAYERS:
        layer = getattr(models, key)
        if layer is not None:
            for name in DECISION_ARRAYS:
                arrays[f"{key}_{name}"] = getattr(layer, name)
    if models.idle is not None:
        for name in IDLE_ARRAYS:
            arrays[f"idle_{name}"] = getattr(models.idle, name)
    with open(path, "wb") as file:
        np.savez_compressed(file, **arrays)


def _layer_entry(layer: DecisionLayer | None) -> dict[str, Any] | None:
    if layer is None:
        return None
    return {"labels": list(layer.labels), "cue_names": list(CUES), "cues": asdict(layer.cues)}


def load_models(path: str | Path) -> ModelSet:
    """Reads a model file; raises :class:`ModelFileError` naming the file and what is wrong."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except FileNotFoundError:
        raise ModelFileError(f"{path}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise ModelFileError(f"{path}: not a model file ({error})") from None
    if "header" not in arrays:
        raise ModelFileError(f"{path}: not a model file (no header)")
    try:
        header = json.loads(arrays["header"].tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ModelFileError(f"{path}: header: not JSON ({error})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ModelFileError(f"{path}: not a Tandem HAR model file")
    if header.get("version") not in READABLE_VERSIONS:
        raise ModelFileError(
            f"{path}: version {header.get('version')!r}; this Tandem reads versions "
            + ", ".join(str(version) for version in READABLE_VERSIONS)
        )
    try:
        return _model_set(header, arrays)
    except (HarError, KeyError, TypeError, ValueError) as error:
        raise ModelFileError(f"{path}: {_describe(error)}") from None


def _model_set(header: dict[str, Any], arrays: dict[str, np.ndarray]) -> ModelSet:
    entries = header["models"]
    if not isinstance(entries, list):
        raise ValueError("models: must be a list")
    models = []
    for index, entry in enumerate(entries):
        for name in (f"mean_{index}", f"covariance_{index}"):
            if name not in arrays:
                raise ValueError(f"models[{index}]: array {name} is missing")
            if arrays[name].dtype != np.float64:
                raise ValueError(f"{name}: expected float64, got {arrays[name].dtype}")
        models.append(
            GestureModel(
                label=_typed(entry, "label", str, index),
                duration_s=float(_typed(entry, "duration_s", (int, float), index)),
                mean=arrays[f"mean_{index}"],
                covariance=arrays[f"covariance_{index}"],
                threshold=float(_typed(entry, "threshold", (int, float), index)),
                scales=tuple(float(s) for s in _typed(entry, "scales", list, index)),
                components=_components(_typed(entry, "components", list, index), index),
                repeated=_repeated(entry, header["version"], index),
            )
        )
    spec = header["filter"]
    if not isinstance(spec, dict) or set(spec) != set(FilterSpec._fields):
        raise ValueError(f"filter: expected the keys {', '.join(FilterSpec._fields)}")
    calibration = header["calibration"]
    if calibration is not None:
        if not isinstance(calibration, dict) or set(calibration) != {"seconds", "canonical"}:
            raise ValueError("calibration: expected null or the keys seconds, canonical")
        canonical = calibration["canonical"]
        if not isinstance(canonical, list) or len(canonical) != 3:
            raise ValueError("calibration.canonical: expected 3 numbers")
        x, y, z = (float(value) for value in canonical)
        calibration = Calibration(float(calibration["seconds"]), (x, y, z))
    metadata = header.get("metadata", {})
    if not isinstance(metadata, dict):
        raise ValueError("metadata: must be a mapping")
    return ModelSet(
        tuple(models),
        float(header["rate_hz"]),
        FilterSpec(**{name: float(value) for name, value in spec.items()}),
        {str(key): str(value) for key, value in metadata.items()},
        calibration,
        idle=_idle(header, arrays),
        filter_design=_filter_design(header["version"], arrays),
        **{key: _decision(key, header[key], arrays) for key in LAYERS},
    )


def _idle(header: dict[str, Any], arrays: dict[str, np.ndarray]) -> IdleModel | None:
    """The stored idle model (None before version 7, or where the header says none)."""
    if header["version"] < 7:
        return None
    entry = header["idle"]
    if entry is None:
        return None
    if not isinstance(entry, dict) or set(entry) != {"margin"}:
        raise ValueError("idle: expected null or the key margin")
    margin = entry["margin"]
    if not isinstance(margin, (int, float)) or isinstance(margin, bool):
        raise ValueError(f"idle.margin: wrong type {type(margin).__name__}")
    return IdleModel(**_float_arrays(arrays, "idle", IDLE_ARRAYS), margin=float(margin))


def _filter_design(version: int, arrays: dict[str, np.ndarray]) -> GravityFilter | None:
    """The stored gravity filter (None before version 6: designed by the model set)."""
    if version < 6:
        return None
    values = _float_arrays(arrays, "filter", FILTER_ARRAYS)
    if values["d"].shape != (1,):
        raise ValueError(f"filter_d: has shape {values['d'].shape}, expected (1,)")
    design = GravityFilter(values["a"], values["b"], values["c"], float(values["d"][0]))
    design.check()
    return design


def _decision(key: str, entry: Any, arrays: dict[str, np.ndarray]) -> DecisionLayer | None:
    if entry is None:
        return None
    if not isinstance(entry, dict) or set(entry) != {"labels", "cue_names", "cues"}:
        raise ValueError(f"{key}: expected null or the keys labels, cue_names, cues")
    labels, cue_spec = entry["labels"], entry["cues"]
    if not isinstance(labels, list) or not all(isinstance(label, str) for label in labels):
        raise ValueError(f"{key}.labels: expected a list of names")
    if entry["cue_names"] != list(CUES):
        raise ValueError(
            f"{key}.cue_names: {entry['cue_names']!r}; this Tandem computes {list(CUES)}"
        )
    fields = {item.name for item in dataclass_fields(CueSpec)}
    if not isinstance(cue_spec, dict) or set(cue_spec) != fields:
        raise ValueError(f"{key}.cues: expected the keys {', '.join(sorted(fields))}")
    values = _float_arrays(arrays, key, DECISION_ARRAYS)
    return DecisionLayer(
        tuple(labels), **values, cues=CueSpec(**{k: float(v) for k, v in cue_spec.items()})
    )


def _float_arrays(
    arrays: dict[str, np.ndarray], prefix: str, names: tuple[str, ...]
) -> dict[str, np.ndarray]:
    """The float64 arrays ``<prefix>_<name>`` of ``names``, by name; a missing one or one of
    another type is a ``ValueError`` naming it."""
    values = {}
    for name in names:
        stored = f"{prefix}_{name}"
        if stored not in arrays:
            raise ValueError(f"{prefix}: array {stored} is missing")
        if arrays[stored].dtype != np.float64:
            raise ValueError(f"{stored}: expected float64, got {arrays[stored].dtype}")
        values[name] = arrays[stored]
    return values


def _typed(entry: Any, key: str, kind: type | tuple[type, ...], index: int) -> Any:
    if not isinstance(entry, dict) or key not in entry:
        raise ValueError(f"models[{index}]: {key} is missing")
    value = entry[key]
    if not isinstance(value, kind) or isinstance(value, bool):
        raise ValueError(f"models[{index}].{key}: wrong type {type(value).__name__}")
    return value


def _repeated(entry: dict[str, Any], version: int, index: int) -> bool:
    """A model entry's ``repeated`` (false in a version 4 file, which has none)."""
    if version == 4:
        return False
    if "repeated" not in entry:
        raise ValueError(f"models[{index}]: repeated is missing")
    value = entry["repeated"]
    if not isinstance(value, bool):
        raise ValueError(f"models[{index}].repeated: wrong type {type(value).__name__}")
    return value


def _components(value: list[Any], index: int) -> tuple[int, int]:
    """The ``[gravity, body]`` mixture component counts of a model entry."""
    if len(value) != 2 or not all(type(count) is int for count in value):
        raise ValueError(f"models[{index}].components: expected two integers, got {value!r}")
    return value[0], value[1]


def _describe(error: Exception) -> str:
    if isinstance(error, KeyError):
        return f"header: {error.args[0]} is missing"
    return str(error)
