"""The model file: round trip, and every kind of bad file refused by name."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tandem.har import ModelFileError, ModelSet, load_models, save_models
from tandem.har.cues import CUES, CueSpec
from tandem.har.decision import DecisionLayer
from tandem.har.idle import fit_idle_model
from tandem.har.modelfile import DECISION_ARRAYS, FILTER_ARRAYS, IDLE_ARRAYS
from tandem.har.preprocess import design_gravity_filter


def test_round_trip_keeps_everything(small_models: ModelSet, tmp_path: Path) -> None:
    path = tmp_path / "models.npz"
    save_models(path, small_models)
    loaded = load_models(path)
    assert loaded.labels == small_models.labels
    assert loaded.rate_hz == small_models.rate_hz and loaded.filter == small_models.filter
    assert loaded.metadata == small_models.metadata
    assert small_models.calibration is not None
    assert loaded.calibration == small_models.calibration
    for name in FILTER_ARRAYS:  # the filter as designed, read back exactly
        stored, read = (getattr(m.filter_design, name) for m in (small_models, loaded))
        np.testing.assert_array_equal(stored, read)
    for before, after in zip(small_models.models, loaded.models, strict=True):
        np.testing.assert_array_equal(before.mean, after.mean)
        np.testing.assert_array_equal(before.covariance, after.covariance)
        assert (before.threshold, before.scales, before.components, before.duration_s) == (
            after.threshold,
            after.scales,
            after.components,
            after.duration_s,
        )


def rewritten(source: Path, target: Path, header=None, **arrays) -> Path:
    with np.load(source) as archive:
        content = {name: archive[name] for name in archive.files}
    if header is not None:
        content["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    content.update(arrays)
    content = {name: value for name, value in content.items() if value is not None}
    with open(target, "wb") as file:
        np.savez(file, **content)
    return target


def saved_with_header(path: Path, models: ModelSet) -> tuple[Path, dict]:
    """``models`` saved at ``path``, and the file's header as read back."""
    save_models(path, models)
    with np.load(path) as archive:
        header = json.loads(archive["header"].tobytes())
    return path, header


@pytest.fixture
def saved(small_models: ModelSet, tmp_path: Path) -> tuple[Path, dict]:
    return saved_with_header(tmp_path / "good.npz", small_models)


def test_missing_and_non_model_files(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match="no such file"):
        load_models(tmp_path / "absent.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip archive at all")
    with pytest.raises(ModelFileError, match=f"{garbage}: not a model file"):
        load_models(garbage)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(ModelFileError, match="no header"):
        load_models(other)


def test_pickled_arrays_are_never_loaded(saved, tmp_path: Path) -> None:
    path, _ = saved
    evil = np.array([{"a": 1}], dtype=object)
    target = tmp_path / "pickled.npz"
    with np.load(path) as archive:
        content = {name: archive[name] for name in archive.files}
    content["mean_0"] = evil
    with open(target, "wb") as file:
        np.savez(file, **content)
    with pytest.raises(ModelFileError, match="not a model file"):
        load_models(target)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda h: h.update(format="other"), "not a Tandem HAR model file"),
        (lambda h: h.update(version=99), "version 99; this Tandem reads versions 4, 5, 6, 7"),
        (lambda h: h.update(version=3), "version 3; this Tandem reads versions 4, 5, 6, 7"),
        (lambda h: h["models"][0].pop("repeated"), r"models\[0\]: repeated is missing"),
        (lambda h: h["models"][0].update(repeated=1), r"models\[0\].repeated: wrong type int"),
        (lambda h: h.pop("calibration"), "header: calibration is missing"),
        (lambda h: h.update(calibration={"seconds": 1.0}), "calibration: expected null or"),
        (
            lambda h: h.update(calibration={"seconds": 1.0, "canonical": [0.0, 0.0, 2.0]}),
            "canonical must be a unit 3-vector",
        ),
        (lambda h: h.pop("rate_hz"), "header: rate_hz is missing"),
        (lambda h: h["models"][0].pop("threshold"), r"models\[0\]: threshold is missing"),
        (lambda h: h["models"][1].update(label=7), r"models\[1\].label: wrong type int"),
        (lambda h: h["models"][0].update(threshold=-1.0), "threshold must be positive"),
        (lambda h: h["models"].append(dict(h["models"][0])), r"models\[3\]: array mean_3"),
        (lambda h: h.update(filter={"pass_hz": 1.0}), "filter: expected the keys"),
    ],
)
def test_bad_headers_are_refused_naming_the_field(saved, tmp_path: Path, edit, message) -> None:
    path, header = saved
    edit(header)
    target = rewritten(path, tmp_path / "bad.npz", header)
    before = target.read_bytes()
    with pytest.raises(ModelFileError, match=message):
        load_models(target)
    assert target.read_bytes() == before


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        ({"mean_0": np.zeros((5, 6), dtype=np.float32)}, "mean_0: expected float64"),
        ({"covariance_1": np.zeros((3, 6, 6))}, "covariance must have shape"),
        ({"mean_2": np.full((32, 6), np.inf)}, "must be finite"),
    ],
)
def test_bad_arrays_are_refused(saved, tmp_path: Path, arrays, message) -> None:
    path, _ = saved
    with pytest.raises(ModelFileError, match=message):
        load_models(rewritten(path, tmp_path / "bad.npz", **arrays))


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        ({"filter_a": None}, "filter: array filter_a is missing"),
        ({"filter_b": np.zeros(1, dtype=np.float32)}, "filter_b: expected float64"),
        ({"filter_c": np.zeros(1)}, r"filter design: c has shape \(1,\), expected"),
        ({"filter_d": np.zeros(2)}, r"filter_d: has shape \(2,\), expected \(1,\)"),
        ({"filter_a": np.full((3, 3), np.nan)}, "filter design: need a state of order 1"),
        ({"filter_a": 2.0 * np.eye(3)}, "filter design: unstable"),
    ],
)
def test_a_bad_filter_design_is_refused(saved, tmp_path: Path, arrays, message) -> None:
    path, _ = saved
    with pytest.raises(ModelFileError, match=message):
        load_models(rewritten(path, tmp_path / "bad.npz", **arrays))


def test_a_version_5_file_has_its_filter_designed_when_read(saved, tmp_path: Path) -> None:
    """Before version 6 a file held only the filter's specification: it is designed on reading,
    as the models were trained with it."""
    path, header = saved
    header["version"] = 5
    older = rewritten(
        path, tmp_path / "v5.npz", header, **{f"filter_{name}": None for name in FILTER_ARRAYS}
    )
    loaded = load_models(older)
    designed = design_gravity_filter(loaded.rate_hz, loaded.filter)
    assert loaded.filter_design is not None
    for name in FILTER_ARRAYS:
        np.testing.assert_array_equal(getattr(loaded.filter_design, name), getattr(designed, name))


def test_header_that_is_not_json(saved, tmp_path: Path) -> None:
    path, _ = saved
    target = rewritten(path, tmp_path / "bad.npz", header=None)
    with np.load(target) as archive:
        content = {name: archive[name] for name in archive.files}
    content["header"] = np.frombuffer(b"{not json", dtype=np.uint8)
    with open(target, "wb") as file:
        np.savez(file, **content)
    with pytest.raises(ModelFileError, match="header: not JSON"):
        load_models(target)


def random_layer(labels: tuple[str, ...], inputs: int, seed: int) -> DecisionLayer:
    rng = np.random.default_rng(seed)
    return DecisionLayer(
        labels,
        rng.normal(size=inputs),
        rng.uniform(0.5, 2.0, size=inputs),
        rng.normal(size=(len(labels), inputs)),
        rng.normal(size=len(labels)),
        CueSpec(window_s=3.0, max_period_s=1.5),
    )


@pytest.fixture
def decided(small_models: ModelSet, tmp_path: Path) -> tuple[ModelSet, Path, dict]:
    """The small models with a decision layer and a turned layer (random weights), saved."""
    inputs = len(small_models.models) * 3 * 2 + len(CUES)
    models = replace(
        small_models,
        calibration=None,
        decision=random_layer(small_models.labels, inputs, 0),
        turned_decision=random_layer(small_models.labels, inputs, 1),
    )
    return models, *saved_with_header(tmp_path / "decided.npz", models)


def test_round_trip_keeps_the_decision_layers(decided) -> None:
    models, path, _ = decided
    loaded = load_models(path)
    for key in ("decision", "turned_decision"):
        layer, original = getattr(loaded, key), getattr(models, key)
        assert layer is not None and original is not None
        assert layer.labels == original.labels and layer.cues == original.cues
        for name in DECISION_ARRAYS:
            np.testing.assert_array_equal(getattr(layer, name), getattr(original, name))
    # without a turned layer: null in the header, no arrays
    save_models(path, replace(models, turned_decision=None))
    with np.load(path) as archive:
        assert not [name for name in archive.files if name.startswith("turned_")]
    assert load_models(path).turned_decision is None


@pytest.mark.parametrize(
    ("edit", "arrays", "message"),
    [
        (lambda h: h.pop("decision"), {}, "header: decision is missing"),
        (lambda h: h.update(decision=[]), {}, "decision: expected null or the keys"),
        (lambda h: h["decision"].update(labels=[1, 2, 3]), {}, "decision.labels: expected"),
        (lambda h: h["decision"]["labels"].reverse(), {}, "decision: labels"),
        (lambda h: h["decision"]["cues"].pop("window_s"), {}, "decision.cues: expected the keys"),
        (lambda h: h["decision"].pop("cue_names"), {}, "decision: expected null or the keys"),
        (
            lambda h: h["decision"]["cue_names"].insert(0, "gravity_x"),
            {},
            r"decision.cue_names: \['gravity_x', 'log_energy',.*this Tandem computes",
        ),
        (  # a layer trained on the nine cues before the jerk cues
            lambda h: h["decision"].update(cue_names=h["decision"]["cue_names"][:9]),
            {},
            r"decision.cue_names: \['log_energy'.*'tilt_change_rad'\]; this Tandem computes",
        ),
        (lambda h: h["decision"]["cues"].update(window_s=1.0), {}, "cues: need"),
        (None, {"decision_scale": None}, "array decision_scale is missing"),
        (lambda h: h.pop("turned_decision"), {}, "header: turned_decision is missing"),
        (
            lambda h: h["turned_decision"].update(labels="abc"),
            {},
            "turned_decision.labels: expected",
        ),
        (None, {"turned_decision_coefficients": None}, "array turned_decision_coefficients"),
        (
            lambda h: h["turned_decision"]["cues"].update(window_s=4.0),
            {},
            "turned_decision: its cues must be the decision layer's",
        ),
        (lambda h: h.update(decision=None), {}, "turned_decision: needs a decision layer"),
        (None, {"decision_centre": np.zeros(24, np.float32)}, "decision_centre: expected float64"),
        (None, {"decision_intercepts": np.zeros(2)}, r"intercepts must have shape \(3,\)"),
        (
            None,
            {
                "decision_centre": np.zeros(19 + len(CUES)),
                "decision_scale": np.ones(19 + len(CUES)),
                "decision_coefficients": np.zeros((3, 19 + len(CUES))),
            },
            "19 distance inputs; the models give 18",
        ),
    ],
)
def test_bad_decision_layers_are_refused(decided, tmp_path: Path, edit, arrays, message) -> None:
    _, path, header = decided
    assert_refused_edited(path, header, edit, arrays, message, tmp_path)


def assert_refused_edited(path: Path, header: dict, edit, arrays, message, folder: Path) -> None:
    """The file at ``path`` with its header edited by ``edit`` (if any) and ``arrays``
    replaced is refused with ``message``."""
    if edit is not None:
        edit(header)
    with pytest.raises(ModelFileError, match=message):
        load_models(rewritten(path, folder / "bad.npz", header, **arrays))


@pytest.fixture
def idled(small_models: ModelSet, tmp_path: Path) -> tuple[ModelSet, Path, dict]:
    rng = np.random.default_rng(3)
    idle = fit_idle_model([rng.normal(size=(400, 6)), rng.normal(2.0, 0.5, (300, 6))], 2, 1.5)
    models = replace(small_models, idle=idle)
    return models, *saved_with_header(tmp_path / "idled.npz", models)


def test_round_trip_keeps_the_idle_model(idled) -> None:
    models, path, _ = idled
    loaded = load_models(path)
    assert loaded.idle is not None and models.idle is not None
    assert loaded.idle.margin == 1.5
    for name in IDLE_ARRAYS:
        np.testing.assert_array_equal(getattr(loaded.idle, name), getattr(models.idle, name))


def test_a_version_6_file_has_no_idle_model(idled, tmp_path: Path) -> None:
    _, path, header = idled
    header["version"] = 6
    header.pop("idle")
    older = rewritten(path, tmp_path / "v6.npz", header)
    assert load_models(older).idle is None


@pytest.mark.parametrize(
    ("edit", "arrays", "message"),
    [
        (lambda h: h.pop("idle"), {}, "header: idle is missing"),
        (lambda h: h.update(idle={"margin": "x"}), {}, "idle.margin: wrong type str"),
        (lambda h: h.update(idle={"margin": -1.0}), {}, "idle model: margin must be >= 0"),
        (lambda h: h.update(idle={}), {}, "idle: expected null or the key margin"),
        (None, {"idle_weights": None}, "idle: array idle_weights is missing"),
        (None, {"idle_weights": np.array([0.5, 0.6])}, "weights must be positive and sum to 1"),
        (None, {"idle_means": np.full((2, 6), np.nan)}, "must be finite"),
        (None, {"idle_covariances": np.zeros((2, 6, 6))}, "must be positive definite"),
        (None, {"idle_means": np.zeros((3, 6))}, r"means \(3, 6\) and covariances"),
    ],
)
def test_a_bad_idle_model_is_refused(idled, tmp_path: Path, edit, arrays, message) -> None:
    _, path, header = idled
    assert_refused_edited(path, header, edit, arrays, message, tmp_path)
