"""The shipped HAR model on simulated persons it never saw: the demo's person's gestures in a
continuous stream are each recognised once, and its idling gives no event."""

from __future__ import annotations

import pytest

from tandem.har import Recogniser, load_models, stream_recording
from tandem.har.bench import match_events
from tandem.har.defaults import TRAINING_PERSONS
from tandem.har.modelfile import DEFAULT_MODELS
from tandem.har.synthetic import Span
from tandem.human import DEMO_PERSON, is_held_out
from tandem.human.generation import gesture_spans, record_session

pytestmark = pytest.mark.slow


def events_of(person: int, kind: str, seed: int) -> tuple[list[str | None], int, list[str]]:
    """(matched label per gesture, None if missed; false events; the gestures)."""
    session = record_session(person, kind, seed)
    spans = [Span(s.label or "", s.t_start, s.t_end) for s in gesture_spans(session.spans)]
    recogniser = Recogniser(load_models(DEFAULT_MODELS), wrist=session.person.body.handedness)
    events, _ = stream_recording(recogniser, session.recording)
    matched, extra = match_events(spans, [(e.label, e.t_start, e.t_end) for e in events])
    return matched, extra, [span.label for span in spans]


def test_the_demo_persons_gestures_are_each_recognised_once() -> None:
    assert is_held_out(DEMO_PERSON) and DEMO_PERSON not in TRAINING_PERSONS
    matched, extra, labels = events_of(DEMO_PERSON, "screwing", seed=0)
    assert labels == ["pick_up", "put_down", "pick_up", "screwing", "put_down"]
    assert None not in matched and extra == 0, (matched, extra)


def test_idling_and_handovers_of_held_out_persons_give_no_event() -> None:
    for person in (DEMO_PERSON, 1011):
        _, extra, labels = events_of(person, "handover", seed=0)
        assert labels == [] and extra == 0, (person, extra)
        _, extra, _ = events_of(person, "idle", seed=0)
        assert extra == 0, (person, extra)
