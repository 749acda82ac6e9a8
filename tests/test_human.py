"""The simulated person's library, without a bus: the sequence, the wearable and when the
performer acts."""

from __future__ import annotations

from typing import Literal

import numpy as np
import pytest

from tandem.errors import TandemError
from tandem.human import (
    ATTEMPTS,
    RATE_HZ,
    RECOGNITION_WAIT_S,
    HumanError,
    Performer,
    SequenceError,
    Wearable,
    human_agents,
    parse_sequence,
    task_gestures,
)
from tandem.messages import NextAction, PlannerState
from tandem.planner import find_task, load_task

TASK = load_task(find_task("screwing"))
GESTURES = task_gestures(TASK)


Mode = Literal["normal", "null", "ambiguous", "stuck"]


def state(seq: int, mode: Mode = "normal", agent: str = "human") -> PlannerState:
    return PlannerState(
        task="screwing",
        seq=seq,
        solved=False,
        mode=mode,
        remaining_cost=10.0,
        plan=("h4",),
        next=(NextAction(agent=agent, action="PickUp", hyperarc="h4"),),
        hypotheses=1,
        nodes={},
        hyperarcs={},
    )


def performer(text: str) -> tuple[Performer, Wearable]:
    wearable = Wearable(seed=3, started=0.0)
    return Performer(parse_sequence(text, GESTURES), human_agents(TASK), wearable, 3, 0.1), wearable


def test_a_sequence_names_human_actions_of_the_task() -> None:
    entries = parse_sequence("PickUp, !Screwing", GESTURES)
    assert [(e.action, e.gesture, e.at_once) for e in entries] == [
        ("PickUp", "pick_up", False),
        ("Screwing", "screwing", True),
    ]
    with pytest.raises(SequenceError, match="entry 2 'Dance': not a human action") as raised:
        parse_sequence("PickUp,Dance", GESTURES)
    assert isinstance(raised.value, HumanError) and isinstance(raised.value, TandemError)
    assert isinstance(raised.value, ValueError)


def test_the_wearable_releases_samples_in_real_time() -> None:
    wearable = Wearable(seed=1, started=100.0)
    wearable.queue_idle(1.0, seed=2)
    assert wearable.queued_s == pytest.approx(1.0, abs=2 / RATE_HZ)
    assert list(wearable.due(99.0)) == []
    batches = list(wearable.due(100.5))
    stamps = np.concatenate([batch[0] for batch in batches])
    assert stamps[-1] <= 0.5 and stamps[-1] > 0.5 - 5 / RATE_HZ
    assert np.allclose(np.diff(stamps), 1 / RATE_HZ)


def test_the_person_acts_on_its_turn_and_moves_on_once_recognised() -> None:
    person, wearable = performer("PickUp,Screwing")
    person.step(0.0)
    assert not person.acting  # no planner state yet
    person.on_state(state(1, agent="left_arm"))
    person.step(0.1)
    assert not person.acting  # the robot's turn
    person.on_state(state(0))  # older than the newest seen: ignored
    person.step(0.2)
    assert not person.acting
    person.on_state(state(2))
    person.step(0.3)
    assert person.acting and wearable.performing
    person.on_gesture("pick_up")
    person.step(0.4)
    assert person.progress() == {
        "performed": 1.0,
        "entries": 2.0,
        "current": "Screwing",
        "acting": False,
    }


def test_null_mode_is_the_persons_turn_and_an_unrecognised_gesture_is_retried() -> None:
    person, wearable = performer("PickUp")
    person.on_state(state(1, mode="null", agent="left_arm"))
    now = 0.0
    for attempt in range(ATTEMPTS):
        person.step(now)
        assert person.acting and person.attempt == attempt
        now = wearable.started + wearable.gesture_until  # its last sample is sent
        list(wearable.due(now))
        person.step(now)  # the performance is over: the wait starts
        now += RECOGNITION_WAIT_S + 0.1
        person.step(now)
    assert person.progress()["performed"] == 1.0  # given up after ATTEMPTS
