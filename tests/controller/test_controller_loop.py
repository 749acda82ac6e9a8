"""The control step's own rules, on the sim's kinematic backend with a simulated clock:
staleness, waiting commands, stamps that go back, unusable states and failed steps."""

from __future__ import annotations

import numpy as np
import pytest
from controller_support import PERIOD_S, Loop

from tandem.controller import (
    OBJECTS_STALE_AFTER_S,
    STALE_AFTER_S,
    STALE_WAIT_S,
    Arrival,
    Report,
    StampedStream,
)
from tandem.messages import JointState, RobotCommand, WorldObjects


@pytest.fixture
def loop() -> Loop:
    return Loop()


def approach(id: str = "a", timeout_s: float | None = None) -> RobotCommand:
    return RobotCommand(
        id=id, command="position", arm="right", pose="plate_approach", timeout_s=timeout_s
    )


def test_no_joint_state_yet_commands_nothing_and_keeps_commands_waiting(loop: Loop) -> None:
    output = loop.control.step(0.0, None, None, [approach()])
    assert output.reports == [] and output.command is None and output.stamp == 0.0
    assert loop.control.stale and loop.control.stale_reason == "no joint state yet"
    assert loop.control.waiting == 1 and loop.control.stats.stale_steps == 1
    reports = loop.step()  # a fresh state: the waiting command goes ahead
    assert [report.status for report in reports] == ["accepted", "running"]
    assert not loop.control.stale and loop.control.waiting == 0


def test_a_stale_state_zeroes_the_command_and_fails_the_running_action(loop: Loop) -> None:
    loop.step([RobotCommand(id="long", command="position", arm="right", pose="retreat")])
    for _ in range(20):
        loop.step()
    state = Arrival(loop.backend.joint_state(), loop.now)
    fresh = loop.control.step(loop.now + STALE_AFTER_S, state, loop.backend.world_objects())
    assert fresh.command is not None and any(fresh.command.velocities)  # 50 ms: still fresh
    late = loop.now + STALE_AFTER_S + 0.03
    output = loop.control.step(late, state, loop.backend.world_objects())
    reason = "joint state stale (80 ms old; limit 50 ms)"
    assert output.reports == [Report("long", "failed", reason)]
    assert output.command is not None and output.command.velocities == (0.0,) * 14
    assert output.stamp == state.message.stamp == output.command.stamp
    assert loop.control.stale and loop.control.stale_reason == reason
    assert not loop.commander.running and loop.control.stats.stale_steps == 1


def test_commands_wait_for_a_fresh_state_then_are_rejected(loop: Loop) -> None:
    loop.step()
    state = Arrival(loop.backend.joint_state(), loop.now)
    stale = loop.now + 0.1
    quick = approach("quick", timeout_s=0.5)
    assert loop.control.step(stale, state, None, [approach("slow"), quick]).reports == []
    assert loop.control.waiting == 2
    output = loop.control.step(stale + 0.5 + PERIOD_S, state, None)
    assert [(r.id, r.status) for r in output.reports] == [("quick", "failed")]
    assert output.reports[0].reason.startswith("rejected: joint state stale (")
    assert output.reports[0].reason.endswith("waited 0.5 s")
    output = loop.control.step(stale + STALE_WAIT_S + PERIOD_S, state, None)
    assert [(r.id, r.status) for r in output.reports] == [("slow", "failed")]
    assert output.reports[0].reason.endswith("waited 1.0 s")
    assert loop.control.waiting == 0


def test_a_fresh_state_after_a_stale_one_holds_where_the_arms_are(loop: Loop) -> None:
    loop.step([RobotCommand(id="long", command="position", arm="right", pose="retreat")])
    for _ in range(50):
        loop.step()
    state = Arrival(loop.backend.joint_state(), loop.now)
    loop.apply(loop.control.step(loop.now + 0.2, state, loop.backend.world_objects()))
    loop.now += 0.2
    stopped = loop.q()
    # the hold is the pose of the last fresh step: the backend moved one period since
    for _ in range(1000):
        assert loop.step() == []
    held = loop.q()
    np.testing.assert_allclose(held, stopped, atol=3e-3)
    for _ in range(200):
        assert loop.step() == []
    np.testing.assert_allclose(loop.q(), held, atol=1e-4)
    assert not loop.control.stale and loop.control.stats.stale_steps == 1


def test_stamps_that_go_back_are_dropped_while_the_stream_is_fresh() -> None:
    def objects(stamp: float) -> WorldObjects:
        return WorldObjects(stamp=stamp, objects=())

    stream = StampedStream[WorldObjects](OBJECTS_STALE_AFTER_S)
    assert stream.offer(objects(5.0), now=100.0) is None
    dropped = stream.offer(objects(4.0), now=100.0 + OBJECTS_STALE_AFTER_S)
    assert dropped == "stamp: 4.0 s is older than the newest one, 5.0 s; dropped"
    assert stream.newest == Arrival(objects(5.0), 100.0)
    assert stream.offer(objects(5.0), now=100.1) is None  # the same stamp again is kept
    restarted = 100.1 + OBJECTS_STALE_AFTER_S + 0.01  # the stream went stale: a new one
    assert stream.offer(objects(0.0), now=restarted) is None
    assert stream.newest == Arrival(objects(0.0), restarted)


def test_a_state_without_a_joint_commands_nothing_and_rejects_what_came(loop: Loop) -> None:
    loop.step()
    full = loop.backend.joint_state()
    lacking = JointState(
        stamp=full.stamp,
        names=full.names[1:],
        positions=full.positions[1:],
        velocities=full.velocities[1:],
    )
    output = loop.control.step(loop.now, Arrival(lacking, loop.now), None, [approach()])
    missing = f"joint state lacks joint {full.names[0]}"
    assert output.command is None and output.bad_state == missing
    assert output.reports == [Report("a", "failed", f"rejected: {missing}")]
    assert not loop.commander.running


def test_a_step_that_raises_fails_the_running_actions(
    loop: Loop, monkeypatch: pytest.MonkeyPatch
) -> None:
    loop.step([approach()])

    def broken(q: np.ndarray, dt: float) -> None:
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(loop.controller, "step", broken)
    state = Arrival(loop.backend.joint_state(), loop.now)
    output = loop.control.step(loop.now, state, loop.backend.world_objects())
    reason = "control step failed: RuntimeError: solver exploded"
    assert output.failure == reason and output.command is None
    assert output.reports == [Report("a", "failed", reason)]
    assert output.stamp == state.message.stamp
    monkeypatch.undo()
    assert loop.step() == [] and not loop.commander.running  # the next step goes on
