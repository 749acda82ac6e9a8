"""How far the causal gravity estimate lags the true gravity, on simulated persons.

The person model knows where gravity is in the sensor frame: the wrist sensor measures
``f = R^T (a + g e_z)`` (:mod:`tandem.human.imu`), so at rest it reads ``g R^T e_z``, the
true gravity direction. Sessions of held-out persons are recorded as
:func:`tandem.human.generation.record_session` records them, keeping the actor so that its
wrist frames can be sampled; each recording is resampled to the models' rate and split by
the models' :class:`~.preprocess.GravitySplitter` as the recogniser does, and the angle
between the filter's gravity and the true direction is measured at every sample:

- over all samples, during gestures, outside them, and settled (outside every gesture, the
  true direction within :data:`SETTLED_DEG` of itself over the last :data:`SETTLED_S`);
- the same with the filter fed the true gravity alone (``lag_only``: the lag itself, without
  the motion's acceleration, the sensor's bias and noise), and how long after each gesture's
  end that lag first falls under :data:`CAUGHT_UP_DEG`;
- besides, the filter's group delay at 0.2-1 Hz (:func:`scipy.signal.group_delay`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from scipy import signal

from tandem.human.generation import Session, SessionKind, record_session
from tandem.human.imu import GRAVITY
from tandem.human.population import HELD_OUT_START, Spread

from .modelfile import DEFAULT_MODELS, load_models
from .preprocess import FilterSpec, GravitySplitter, as_right_wrist, gravity_filter
from .resample import StreamResampler

__all__ = [
    "CAUGHT_UP_DEG",
    "DELAY_HZ",
    "SETTLED_DEG",
    "SETTLED_S",
    "GravityAngles",
    "format_report",
    "gravity_angles",
    "group_delays",
    "run_benchmark",
    "true_gravity",
]

SETTLED_S = 2.0
"""How long the true direction must have stayed put for a sample to count as settled [s]."""
SETTLED_DEG = 2.0
"""How far it may have moved meanwhile [deg]."""
CAUGHT_UP_DEG = 5.0
"""The lag under which the estimate has caught up after a gesture [deg]."""
DELAY_HZ = (0.2, 0.4, 0.6, 0.8, 1.0)
"""Frequencies of the reported group delay [Hz]."""


def true_gravity(session: Session, times: np.ndarray) -> np.ndarray:
    """Unit direction (N, 3) of gravity at rest in the sensor frame of ``session``'s wearable
    at ``times`` [s]: ``R^T e_z``, R the sensor's frame in the world."""
    rotation = session.actor.sample(times).arm.rotation @ session.imu.mount
    return np.asarray(rotation[:, 2, :])  # rows of R^T e_z: the third row of R


class GravityAngles(NamedTuple):
    """Per sample at the models' rate: the angle [deg] between the filter's gravity and the
    true one; the same with the filter fed the true gravity alone (the lag without the
    motion's own acceleration, bias and noise); which samples are in a gesture and which
    settled; and per gesture, how long after its end the lag alone first falls under
    :data:`CAUGHT_UP_DEG` [s] (gestures after which it does not before the next one starts
    or the stream ends are left out)."""

    angle_deg: np.ndarray
    lag_only_deg: np.ndarray
    in_gesture: np.ndarray
    settled: np.ndarray
    catch_up_s: list[float]


def gravity_angles(session: Session, rate_hz: float, spec: FilterSpec) -> GravityAngles:
    """The session resampled to ``rate_hz`` [Hz] and split by a :class:`GravitySplitter`
    of ``spec``, mirrored first for a left wrist as the recogniser does (the truth too)."""
    wrist = session.person.body.handedness
    times, samples = StreamResampler(rate_hz).push(
        session.recording.stamps, as_right_wrist(session.recording.acceleration, wrist)
    )
    estimate = GravitySplitter(rate_hz, spec).push(samples)[:, :3]
    truth = as_right_wrist(true_gravity(session, times), wrist)
    lagged = GravitySplitter(rate_hz, spec).push(GRAVITY * truth)[:, :3]
    in_gesture = np.zeros(len(times), dtype=bool)
    anywhere = np.zeros(len(times), dtype=bool)
    for span in session.spans:
        inside = (times >= span.t_start) & (times <= span.t_end)
        anywhere |= inside
        if span.label is not None:
            in_gesture |= inside
    # settled: outside every gesture, true direction within SETTLED_DEG over the last SETTLED_S
    lags = max(1, round(SETTLED_S * rate_hz))
    steady = np.zeros(len(times), dtype=bool)
    steady[lags:] = True
    least = math.cos(math.radians(SETTLED_DEG))
    for lag in range(1, lags + 1):
        steady[lags:] &= np.einsum("ni,ni->n", truth[lags:], truth[lags - lag : -lag]) >= least
    lag_only = _angle_deg(lagged, truth)
    gestures = [span for span in session.spans if span.label is not None]
    catch_up = []
    for index, span in enumerate(gestures):
        until = gestures[index + 1].t_start if index + 1 < len(gestures) else math.inf
        after = np.flatnonzero((times >= span.t_end) & (times < until))
        caught = after[lag_only[after] < CAUGHT_UP_DEG]
        if len(caught):
            catch_up.append(float(times[caught[0]] - span.t_end))
    return GravityAngles(
        _angle_deg(estimate, truth), lag_only, in_gesture, steady & ~in_gesture, catch_up
    )


def _angle_deg(vectors: np.ndarray, units: np.ndarray) -> np.ndarray:
    """Angle [deg] between each row of ``vectors`` and of ``units`` (NaN for a zero row)."""
    norms = np.linalg.norm(vectors, axis=1)
    cosine = np.einsum("ni,ni->n", vectors, units) / np.where(norms > 0.0, norms, np.nan)
    return np.asarray(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))


def group_delays(rate_hz: float, spec: FilterSpec, hz: tuple[float, ...] = DELAY_HZ) -> list[float]:
    """The gravity low-pass's group delay [s] at each of ``hz`` [Hz]."""
    _, delay = signal.group_delay(gravity_filter(rate_hz, spec), w=list(hz), fs=rate_hz)
    return [float(d) / rate_hz for d in delay]


def _summary(angle: np.ndarray) -> dict[str, float | int | None]:
    if not len(angle):
        return {"samples": 0, "median_deg": None, "p95_deg": None, "max_deg": None}
    return {
        "samples": len(angle),
        "median_deg": float(np.median(angle)),
        "p95_deg": float(np.percentile(angle, 95)),
        "max_deg": float(np.max(angle)),
    }


def run_benchmark(
    persons: range = range(HELD_OUT_START, HELD_OUT_START + 6),
    spreads: tuple[Spread, ...] = ("train", "wide"),
    kinds: tuple[SessionKind, ...] = ("screwing", "idle"),
    seed: int = 5,
) -> dict[str, Any]:
    """The gravity estimate's angle to the truth over sessions of ``kinds`` of ``persons``
    of each of ``spreads`` (the shipped models' rate and filter), and the group delay."""
    if not (len(persons) and spreads and kinds):
        raise ValueError(f"need persons, spreads and kinds, got {persons}, {spreads}, {kinds}")
    models = load_models(DEFAULT_MODELS)
    parts = [
        gravity_angles(
            record_session(person, kind, seed, spread=spread), models.rate_hz, models.filter
        )
        for spread in spreads
        for person in persons
        for kind in kinds
    ]
    angle = np.concatenate([p.angle_deg for p in parts])
    gesture = np.concatenate([p.in_gesture for p in parts])
    settled = np.concatenate([p.settled for p in parts])
    lag_only = np.concatenate([p.lag_only_deg for p in parts])
    catch_up = [value for p in parts for value in p.catch_up_s]
    if not np.isfinite(angle).all():
        raise ValueError("gravity estimate of zero length: no angle to the truth")
    return {
        "persons": f"{persons.start}-{persons.stop - 1}",
        "spreads": list(spreads),
        "sessions": [str(kind) for kind in kinds],
        "rate_hz": models.rate_hz,
        "filter": models.filter._asdict(),
        "all": _summary(angle),
        "in_gestures": _summary(angle[gesture]),
        "outside_gestures": _summary(angle[~gesture]),
        "settled": _summary(angle[settled]),
        "lag_only_in_gestures": _summary(lag_only[gesture]),
        "lag_only_settled": _summary(lag_only[settled]),
        "catch_up_s": {
            "gestures": len(catch_up),
            "median": float(np.median(catch_up)) if catch_up else None,
            "max": max(catch_up) if catch_up else None,
        },
        "group_delay_s": dict(
            zip(
                [f"{hz:g}_hz" for hz in DELAY_HZ],
                group_delays(models.rate_hz, models.filter),
                strict=True,
            )
        ),
    }


def format_report(report: dict[str, Any]) -> str:
    """The report for a person."""
    lines = [
        f"gravity estimate vs true gravity, persons {report['persons']} "
        f"({', '.join(report['spreads'])}), sessions {', '.join(report['sessions'])}, "
        f"{report['rate_hz']:g} Hz, pass {report['filter']['pass_hz']:g} Hz / stop "
        f"{report['filter']['stop_hz']:g} Hz:"
    ]
    for name in (
        "all",
        "in_gestures",
        "outside_gestures",
        "settled",
        "lag_only_in_gestures",
        "lag_only_settled",
    ):
        part = report[name]
        if not part["samples"]:
            lines.append(f"  {name.replace('_', ' ')}: no samples")
            continue
        lines.append(
            f"  {name.replace('_', ' ')} ({part['samples']} samples): median "
            f"{part['median_deg']:.1f} deg, p95 {part['p95_deg']:.1f}, max {part['max_deg']:.1f}"
        )
    catch_up = report["catch_up_s"]
    if catch_up["gestures"]:
        lines.append(
            f"  caught up (lag under {CAUGHT_UP_DEG:g} deg) after {catch_up['gestures']} "
            f"gestures' ends: median {catch_up['median']:.2f} s, max {catch_up['max']:.2f} s"
        )
    delays = ", ".join(
        f"{hz.removesuffix('_hz')} Hz {s:.2f} s" for hz, s in report["group_delay_s"].items()
    )
    lines.append(f"  group delay: {delays}")
    return "\n".join(lines)
