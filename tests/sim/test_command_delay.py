"""Joint commands act a fixed delay after the state they answer, by stamps alone."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tandem.sim.backend import CheckedCommand
from tandem.sim.command_delay import CommandDelay
from tandem.sim.errors import BackendError

STEP = 0.01


def command(speed: float) -> CheckedCommand:
    return CheckedCommand(np.full(14, speed), {})


def test_a_command_acts_one_delay_after_its_state() -> None:
    delay = CommandDelay(STEP)
    delay.add(0.0, command(1.0))
    first = delay.due(0.0)
    assert first is None  # the state of 0 s is answered, but its command acts from 0.01 s
    due = delay.due(0.01)
    assert due is not None and due.velocities[0] == 1.0
    assert delay.due(0.02) is None and len(delay) == 0  # it acted: the backend keeps it


def test_the_newest_due_command_acts_and_older_ones_leave() -> None:
    delay = CommandDelay(STEP)
    for index, stamp in enumerate((0.0, 0.01, 0.02)):
        delay.add(stamp, command(float(index)))
    due = delay.due(0.02)
    assert due is not None and due.velocities[0] == 1.0
    assert len(delay) == 1  # the answer to 0.02 s waits for 0.03 s
    due = delay.due(0.03 - 1e-9)  # sums of steps fall a hair short of a deadline
    assert due is not None and due.velocities[0] == 2.0 and len(delay) == 0


def test_arrival_order_does_not_matter_and_a_repeated_stamp_replaces() -> None:
    delay = CommandDelay(STEP)
    delay.add(0.01, command(2.0))
    delay.add(0.0, command(1.0))
    delay.add(0.01, command(3.0))
    assert len(delay) == 2
    due = delay.due(0.02)
    assert due is not None and due.velocities[0] == 3.0 and len(delay) == 0


def test_no_delay_acts_at_the_state_s_own_time() -> None:
    delay = CommandDelay(0.0)
    delay.add(0.5, command(1.0))
    assert delay.due(0.49) is None
    assert delay.due(0.5) is not None


@pytest.mark.parametrize("delay_s", [-0.01, math.nan, math.inf])
def test_a_delay_that_is_not_a_duration_is_refused(delay_s: float) -> None:
    with pytest.raises(BackendError, match="command delay"):
        CommandDelay(delay_s)
