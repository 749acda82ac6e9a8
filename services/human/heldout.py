"""HAR on persons it never saw: sessions of held-out persons streamed through a model file.

``python -m tandem.human.heldout [MODEL] [FIRST LAST]`` prints the figures of
``docs/human.md`` as JSON (default: the shipped models, persons 1000-1019).
"""

from __future__ import annotations

import json
import sys
from typing import Any

from tandem.har import Recogniser, load_models, stream_recording
from tandem.har.bench import match_events
from tandem.har.modelfile import DEFAULT_MODELS
from tandem.har.synthetic import Span

from .generation import gesture_spans, record_session
from .population import HELD_OUT_START, is_held_out

__all__ = ["measure_held_out"]

SEED = 5
"""Seed of the measured sessions."""


def measure_held_out(model: str, persons: range, seed: int = SEED) -> dict[str, Any]:
    """Per person: a screwing session, a handover session and 60 s of idling, streamed
    through ``model`` online. Returns recognised/performed per gesture, the false events in
    each kind of session, and the idle events per minute."""
    if not all(is_held_out(person) for person in persons):
        raise ValueError(f"persons: held-out ids start at {HELD_OUT_START}")
    models = load_models(model)
    found: dict[str, list[int]] = {}
    false = {"screwing": 0, "handover": 0, "idle": 0}
    idle_minutes = 0.0
    missed: list[str] = []
    for person in persons:
        for kind in ("screwing", "handover", "idle"):
            session = record_session(person, kind, seed, duration_s=60.0)
            spans = [Span(s.label or "", s.t_start, s.t_end) for s in gesture_spans(session.spans)]
            recogniser = Recogniser(models, wrist=session.person.body.handedness)
            events, _ = stream_recording(recogniser, session.recording)
            matched, extra = match_events(spans, [(e.label, e.t_start, e.t_end) for e in events])
            for span, match in zip(spans, matched, strict=True):
                counts = found.setdefault(span.label, [0, 0])
                counts[0] += match is not None
                counts[1] += 1
                if match is None:
                    missed.append(f"person-{person} {span.label}")
            false[kind] += extra
            if kind == "idle":
                stamps = session.recording.stamps
                idle_minutes += float(stamps[-1] - stamps[0]) / 60.0
    return {
        "model": str(model),
        "persons": f"{persons.start}-{persons.stop - 1}",
        "recognised": {label: f"{c[0]}/{c[1]}" for label, c in found.items()},
        "false_events": false,
        "idle_events_per_min": false["idle"] / idle_minutes if idle_minutes else None,
        "missed": missed,
    }


def main(argv: list[str]) -> int:
    model = argv[0] if argv else str(DEFAULT_MODELS)
    first, last = (int(argv[1]), int(argv[2])) if len(argv) >= 3 else (1000, 1019)
    print(json.dumps(measure_held_out(model, range(first, last + 1)), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
