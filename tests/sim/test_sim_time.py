"""The sim as the cell's clock (``--sim-time``), as a real process on a real router."""

from __future__ import annotations

import time

import pytest
from sim_support import running_sim

from support.router import wait_for
from tandem.bus import Bus
from tandem.messages import TOPICS, JointCommand, JointState
from tandem.sim.lockstep import PARTICIPANT_TIMEOUT_S

STEP = 0.01


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0, 1])
def test_the_clock_runs_on_per_answer_of_the_controller_and_without_it(router, delay: int) -> None:
    """Each answer lets the clock run to ``delay + 1`` steps past the state it answers, and
    the command acts ``delay`` steps after that state."""
    arguments = ("--backend", "kinematic", "--sim-time", "--step", str(STEP))
    with (
        running_sim(router, *arguments, "--await", "controller", "--command-delay", str(delay)),
        Bus("probe", router.config) as bus,
    ):
        ticks: list[float] = []
        states: list[JointState] = []
        bus.subscribe(TOPICS.clock, lambda tick, key: ticks.append(tick.time_s))
        bus.subscribe(TOPICS.joint_state, lambda state, key: states.append(state))
        assert wait_for(lambda: bool(ticks) and bool(states), 10.0)
        time.sleep(0.5)
        assert set(ticks) == {0.0}  # held at its start until the controller is heard
        commands = bus.publisher(TOPICS.joint_command)
        answered = -1.0
        for _ in range(3):  # the probe answers every new state, as a controller would
            new = sorted({state.stamp: state for state in states if state.stamp > answered}.items())
            for stamp, state in new:
                speed = 0.5 if stamp == 0.0 else 0.0  # the first joint moves for one step
                velocities = (speed,) + (0.0,) * (len(state.names) - 1)
                commands.put(JointCommand(stamp=stamp, names=state.names, velocities=velocities))
            answered = new[-1][0]
            assert wait_for(lambda: states[-1].stamp > answered, 5.0)  # noqa: B023
            time.sleep(0.2)  # no more steps come without an answer
            assert states[-1].stamp == pytest.approx(answered + (delay + 1) * STEP)
        assert ticks[-1] == pytest.approx(answered + (delay + 1) * STEP)
        moved = [
            state.stamp
            for state in states
            if abs(state.positions[0] - states[0].positions[0]) > 1e-9
        ]
        assert moved[0] == pytest.approx((delay + 1) * STEP)  # it acted from delay * STEP on
        held_at = states[-1].stamp
        time.sleep(PARTICIPANT_TIMEOUT_S + 1.0)  # a silent controller stops holding it
        assert states[-1].stamp > held_at + 100 * STEP
