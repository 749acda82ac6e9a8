"""When a simulated cell's clock may move on: the controller and the person hold it."""

from __future__ import annotations

import pytest

from tandem.sim.errors import BackendError
from tandem.sim.lockstep import (
    CONTROLLER,
    PARTICIPANT_TIMEOUT_S,
    PERSON,
    PERSON_LAG_S,
    Lockstep,
)

STEP = 0.01


def test_the_clock_waits_for_the_controller_to_answer_each_state() -> None:
    lockstep = Lockstep(STEP)
    assert lockstep.waiting_for(0.0, 0.0) is None  # nobody heard yet: nobody holds it
    lockstep.heard(CONTROLLER, 0.0, 0.0)
    assert lockstep.waiting_for(0.0, 0.0) is None  # the state of 0 is answered
    assert lockstep.waiting_for(0.01, 0.0) == CONTROLLER  # the state of 0.01 is not
    lockstep.heard(CONTROLLER, 0.01, 0.0)
    assert lockstep.waiting_for(0.01, 0.0) is None


def test_with_a_command_delay_the_clock_steps_while_the_controller_answers() -> None:
    lockstep = Lockstep(STEP, command_delay_s=STEP)
    lockstep.heard(CONTROLLER, 0.0, 0.0)
    assert lockstep.waiting_for(0.01, 0.0) is None  # the state of 0.01 is being answered
    assert lockstep.waiting_for(0.02, 0.0) == CONTROLLER  # its command acts from 0.02
    lockstep.heard(CONTROLLER, 0.01, 0.0)
    assert lockstep.waiting_for(0.02, 0.0) is None
    assert lockstep.health()["lockstep_command_delay_s"] == STEP


def test_a_slower_controller_holds_the_clock_once_per_its_own_period() -> None:
    lockstep = Lockstep(STEP)
    lockstep.heard(CONTROLLER, 0.0, 0.0)
    lockstep.heard(CONTROLLER, 0.05, 0.0)  # its period is 5 steps
    for time_s in (0.05, 0.06, 0.07, 0.08, 0.09):
        assert lockstep.waiting_for(time_s, 0.0) is None
    assert lockstep.waiting_for(0.1, 0.0) == CONTROLLER


def test_the_person_may_trail_the_clock_by_its_lag() -> None:
    lockstep = Lockstep(STEP)
    lockstep.heard(PERSON, 1.0, 0.0)
    assert lockstep.waiting_for(1.0 + PERSON_LAG_S - STEP, 0.0) is None
    assert lockstep.waiting_for(1.0 + PERSON_LAG_S, 0.0) == PERSON


def test_a_silent_participant_stops_holding_the_clock_and_joins_again() -> None:
    lockstep = Lockstep(STEP)
    lockstep.heard(CONTROLLER, 0.0, 10.0)
    assert lockstep.waiting_for(0.01, 10.0 + PARTICIPANT_TIMEOUT_S / 2) == CONTROLLER
    assert lockstep.waiting_for(0.01, 10.0 + PARTICIPANT_TIMEOUT_S + 0.1) is None
    assert lockstep.dropped == [CONTROLLER]
    assert lockstep.health()["lockstep_controller_holding"] is False
    lockstep.heard(CONTROLLER, 0.5, 20.0)  # a restarted controller
    assert lockstep.waiting_for(0.51, 20.0) == CONTROLLER


def test_awaited_participants_hold_the_start() -> None:
    lockstep = Lockstep(STEP, awaited=(CONTROLLER, PERSON))
    assert lockstep.waiting_for(0.0, 0.0) == CONTROLLER
    lockstep.heard(CONTROLLER, 0.0, 0.0)
    assert lockstep.waiting_for(0.0, 0.0) == PERSON
    lockstep.heard(PERSON, 0.0, 0.0)
    assert lockstep.waiting_for(0.0, 0.0) is None
    assert lockstep.health()["lockstep_awaiting"] == ""


def test_bad_arguments_are_refused_by_name() -> None:
    with pytest.raises(BackendError, match="--await planner: expected some of controller, human"):
        Lockstep(STEP, awaited=("planner",))
    with pytest.raises(BackendError, match="step must be positive"):
        Lockstep(0.0)
    with pytest.raises(BackendError, match="command delay must be >= 0 s"):
        Lockstep(STEP, command_delay_s=-STEP)
