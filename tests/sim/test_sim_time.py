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
def test_the_clock_steps_once_per_answer_of_the_controller_and_runs_on_without_it(
    router,
) -> None:
    arguments = ("--backend", "kinematic", "--sim-time", "--step", str(STEP))
    with (
        running_sim(router, *arguments, "--await", "controller"),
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
        for _ in range(3):  # the probe answers three states as a controller would
            last = states[-1]
            commands.put(
                JointCommand(
                    stamp=last.stamp, names=last.names, velocities=(0.0,) * len(last.names)
                )
            )
            assert wait_for(lambda: states[-1].stamp > last.stamp, 5.0)  # noqa: B023
            time.sleep(0.2)  # no more steps come without an answer
            assert states[-1].stamp == pytest.approx(last.stamp + STEP)
        assert ticks[-1] == pytest.approx(3 * STEP)
        held_at = states[-1].stamp
        time.sleep(PARTICIPANT_TIMEOUT_S + 1.0)  # a silent controller stops holding it
        assert states[-1].stamp > held_at + 100 * STEP
