"""The simulated person's library, without a bus: the sequence, and when the performer acts
(on its turn, in the hyperarc the planner names, once it has seen the cell)."""

from __future__ import annotations

from typing import Literal

import numpy as np
import pytest
from msgspec.structs import replace

from tandem.errors import TandemError
from tandem.human import (
    ATTEMPTS,
    RECOGNITION_WAIT_S,
    STATE_WAIT_S,
    Actor,
    CellView,
    HumanError,
    Performer,
    SequenceError,
    Wearable,
    WristImu,
    draw_person,
    find_motions,
    human_agents,
    load_motions,
    parse_sequence,
    task_gestures,
    task_hyperarcs,
)
from tandem.messages import NextAction, ObjectPose, PlannerState, WorldObjects
from tandem.planner import find_task, load_task

TASK = load_task(find_task("screwing"))
GESTURES = task_gestures(TASK)
HYPERARCS = task_hyperarcs(TASK)
MOTIONS = load_motions(find_motions(TASK), TASK)

Mode = Literal["normal", "null", "ambiguous", "stuck"]
STREAM = "har/person-1007"


def state(
    seq: int,
    mode: Mode = "normal",
    agent: str = "human",
    hyperarc: str = "h5",
    action: str = "PickUp",
    gestures: dict[str, int] | None = None,
) -> PlannerState:
    return PlannerState(
        task="screwing",
        seq=seq,
        solved=False,
        mode=mode,
        remaining_cost=10.0,
        plan=(hyperarc,),
        next=(NextAction(agent=agent, action=action, hyperarc=hyperarc),),
        hypotheses=1,
        nodes={},
        hyperarcs={},
        gestures=gestures or {},
    )


def performer(text: str) -> tuple[Performer, Actor]:
    person = draw_person(1007)
    actor = Actor(person, CellView(), seed=3, start=0.0)
    wearable = Wearable(actor, WristImu(person.sensor, 3), started=0.0)
    entries = parse_sequence(text, GESTURES, HYPERARCS)
    return Performer(entries, human_agents(TASK), MOTIONS, actor, wearable), actor


def see_the_cell(actor: Actor) -> None:
    objects = tuple(
        ObjectPose(name, position, (1.0, 0.0, 0.0, 0.0))
        for name, position in (("screw", (1.0, 0.2, -0.2)), ("screwdriver", (1.0, 0.35, -0.185)))
    )
    actor.view.on_objects(WorldObjects(stamp=0.0, objects=objects))


def test_a_sequence_names_human_actions_of_the_task() -> None:
    entries = parse_sequence("PickUp, !Screwing", GESTURES, HYPERARCS)
    assert [(e.action, e.gesture, e.at_once) for e in entries] == [
        ("PickUp", "pick_up", False),
        ("Screwing", "screwing", True),
    ]
    with pytest.raises(SequenceError, match="entry 2 'Dance': not a human action") as raised:
        parse_sequence("PickUp,Dance", GESTURES, HYPERARCS)
    assert isinstance(raised.value, HumanError) and isinstance(raised.value, TandemError)
    assert isinstance(raised.value, ValueError)
    assert (
        parse_sequence("", GESTURES, HYPERARCS) == parse_sequence("  ", GESTURES, HYPERARCS) == ()
    )
    with pytest.raises(SequenceError, match="entry 2 '': not a human action"):
        parse_sequence("PickUp,", GESTURES, HYPERARCS)


def test_an_entry_may_name_the_hyperarc_the_person_chooses() -> None:
    entries = parse_sequence("PickUp@h5,PutDown", GESTURES, HYPERARCS)
    assert [(e.action, e.hyperarc) for e in entries] == [("PickUp", "h5"), ("PutDown", None)]
    with pytest.raises(SequenceError, match=r"entry 1 'PickUp@h1': PickUp is not a step of"):
        parse_sequence("PickUp@h1", GESTURES, HYPERARCS)
    with pytest.raises(SequenceError, match=r"entry 2 'Screwing@nowhere'"):
        parse_sequence("PickUp,Screwing@nowhere", GESTURES, HYPERARCS)
    # the planner expects the pick-up in h3 (the driver); the person picks h5's (the screw)
    person, actor = performer("PickUp@h5")
    see_the_cell(actor)
    person.on_state(state(1, hyperarc="h3"))
    person.step(0.1)
    assert actor.action == "PickUp" and actor.changes[-1][2] == "screw"


def test_the_person_acts_on_its_turn_in_the_planners_hyperarc_and_moves_on_once_recognised() -> (
    None
):
    person, actor = performer("PickUp,Screwing")
    person.on_state(state(2))
    person.step(0.1)
    assert not person.acting  # it has not seen the cell yet
    see_the_cell(actor)
    person.on_state(state(3, agent="left_arm"))
    person.step(0.2)
    assert not person.acting  # the robot's turn
    person.on_state(state(1))  # older than the newest seen: ignored
    person.step(0.3)
    assert not person.acting
    person.on_state(state(4, hyperarc="h3"))
    person.step(0.4)
    assert person.acting and actor.busy
    assert actor.action == "PickUp" and actor.changes[-1][2] == "screwdriver"  # h3: the driver
    person.on_gesture("pick_up")
    person.step(0.5)
    assert person.progress() == {
        "performed": 1.0,
        "entries": 2.0,
        "current": "Screwing",
        "acting": False,
        "busy": True,  # the pick-up's motion goes on after HAR recognised it
        "person": "person-1007",
        "misses": 0.0,
        "insertions": 0.0,
    }


def test_null_mode_is_the_persons_turn_and_an_unrecognised_action_is_retried() -> None:
    person, actor = performer("PickUp")
    see_the_cell(actor)
    person.on_state(state(1, mode="null", agent="left_arm"))
    now = 0.0
    for attempt in range(ATTEMPTS):
        person.step(now)
        assert person.acting and person.attempt == attempt
        while actor.busy and now < 60.0:  # it performs, nobody recognises it
            now += 0.05
            person.step(now)
        assert not actor.busy
        person.step(now)  # the performance is over: the wait starts
        now += RECOGNITION_WAIT_S + 0.1
        person.step(now)
    assert person.progress()["performed"] == 1.0  # given up after ATTEMPTS
    assert [p.kind for p in actor.performed] == ["take"] * ATTEMPTS
    released = person.wearable.due(now + 1.0)
    assert released and np.isfinite(released[-1].acceleration).all()


def test_a_retried_pick_up_that_took_hold_puts_the_object_back_first() -> None:
    """The first try took hold (HAR missed it: restarted mid-gesture, say): the person puts the
    screw back where it was and picks it up again, a whole pick-up gesture."""
    person, actor = performer("PickUp@h5")
    see_the_cell(actor)
    person.on_state(state(1, hyperarc="h5"))
    now, held = 0.0, False
    while now < 120.0 and len(actor.performed) < 3:
        grip = actor.changes[-1][1]
        if grip == "closed" and not held:  # the cell sees the hand holding the screw
            held = True
            position = (1.0, 0.2, -0.2)
            pose = ObjectPose("screw", position, (1.0, 0.0, 0.0, 0.0), held_by="human")
            actor.view.on_objects(WorldObjects(stamp=now, objects=(pose,)))
        if grip == "open" and held:  # and it let go
            held = False
            see_the_cell(actor)
        now += 0.05
        person.step(now)
    assert [p.kind for p in actor.performed[:3]] == ["take", "return", "take"]


def test_an_entry_of_a_named_hyperarc_starts_as_soon_as_that_hyperarc_is_active() -> None:
    """``PickUp@h5`` is the person's own choice of branch: taken once h5 is open, even while
    the plan has the robot act (no human action suggested)."""
    person, actor = performer("PickUp@h5")
    see_the_cell(actor)
    robot_turn = state(1, agent="left_arm", hyperarc="h8")
    person.on_state(robot_turn)
    person.step(0.1)
    assert not person.acting  # h5 is not open yet
    person.on_state(replace(robot_turn, seq=2, hyperarcs={"h5": "active"}))
    person.step(0.2)
    assert person.acting and actor.action == "PickUp" and actor.changes[-1][2] == "screw"


def test_after_a_recognised_entry_the_person_waits_for_the_planners_next_state() -> None:
    """The planner's state that still asks for the pick-up HAR has just recognised says
    nothing of the branch: the person waits for a state that has taken the gesture in, and
    screws as that one's hyperarc says (h4: the driver alone, 5 strokes, not the motion file's
    default)."""
    person, actor = performer("PickUp,Screwing")
    see_the_cell(actor)
    performed: list[tuple[str, tuple]] = []
    perform = actor.perform
    actor.perform = lambda action, primitives: (  # type: ignore[method-assign]
        performed.append((action, primitives)),
        perform(action, primitives),
    )
    person.on_state(state(1, hyperarc="h4"))
    person.step(0.1)
    assert [action for action, _ in performed] == ["PickUp"]
    person.on_gesture("pick_up", STREAM, 4)
    person.step(0.2)
    person.on_state(state(2, hyperarc="h4", gestures={STREAM: 3}))  # not yet this gesture
    person.step(0.2 + STATE_WAIT_S / 2)  # the stale state would still make it the person's turn
    assert [action for action, _ in performed] == ["PickUp"] and not person.acting
    person.on_state(state(3, hyperarc="h4", action="Screwing", gestures={STREAM: 4}))
    person.step(0.3 + STATE_WAIT_S / 2)
    assert [action for action, _ in performed] == ["PickUp", "Screwing"]
    assert performed[-1][1] == MOTIONS.motion("Screwing", "h4")
    assert MOTIONS.motion("Screwing", "h4") != MOTIONS.motion("Screwing", None)


def test_a_state_that_took_the_gesture_in_first_needs_no_wait() -> None:
    person, actor = performer("PickUp,Screwing")
    see_the_cell(actor)
    person.on_state(state(1, hyperarc="h4"))
    person.step(0.1)
    person.on_state(state(2, hyperarc="h4", action="Screwing", gestures={STREAM: 0}))
    person.on_gesture("pick_up", STREAM, 0)  # came after the state that follows it
    person.step(0.2)
    person.step(0.21)
    assert person.acting and person.position == 1


def test_without_a_state_that_took_the_gesture_in_the_person_goes_on_after_a_while() -> None:
    person, actor = performer("PickUp,PickUp")
    see_the_cell(actor)
    person.on_state(state(1, hyperarc="h5"))
    person.step(0.1)
    person.on_gesture("pick_up", STREAM, 0)
    person.step(0.2)
    person.step(0.2 + STATE_WAIT_S - 0.01)
    assert not person.acting
    person.step(0.2 + STATE_WAIT_S + 0.01)
    assert person.acting and person.position == 1
