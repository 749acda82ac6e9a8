"""The paper's commands, closed-loop on the sim's kinematic backend (in process)."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from controller_support import PERIOD_S, Loop

from tandem.baxter import ARMS
from tandem.controller import ACCELERATION_LIMIT, STOP_ACCELERATION_LIMIT, Arrival, Report
from tandem.controller.commander import SETTLE_S
from tandem.messages import JointState, RobotCommand


def command(id: str, name: str, arm: str = "right", **fields) -> RobotCommand:
    return RobotCommand(id=id, command=name, arm=arm, **fields)  # type: ignore[arg-type]


def statuses(reports: list[Report]) -> list[str]:
    return [report.status for report in reports]


def gripper_error(loop: Loop, arm: str, name: str) -> float:
    loop.model.update(loop.q())
    current = loop.model.frame_pose(f"{arm}_gripper").translation
    return float(np.linalg.norm(current - loop.cell.pose(arm, name).translation))


@pytest.fixture
def loop() -> Loop:
    return Loop()


def test_position_reaches_a_named_pose_within_the_limits(loop: Loop) -> None:
    reports = loop.run(command("a", "position", pose="plate_approach"))
    assert statuses(reports) == ["accepted", "running", "succeeded"]
    assert gripper_error(loop, "right", "plate_approach") < 3e-3
    assert loop.max_speed_ratio <= 1.0
    assert loop.max_acceleration_ratio <= 1.0 + 1e-9
    assert loop.controller.cascade.failures == 0


def test_bad_commands_are_rejected_and_never_move_the_robot(loop: Loop) -> None:
    loop.step()
    before = loop.q()
    bad = [
        (command("u", "position", pose="moon"), "unknown pose 'moon'"),
        (command("o", "grasp", object="anvil"), "unknown object 'anvil'"),
        (command("f", "grasp", object="fixture"), "no grasp point"),
        (command("n", "position"), "exactly one of pose and target"),
        (command("r", "position", target=(2.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)), "cannot reach"),
        (command("t", "position", target=(0.7, -0.4, -0.6, 0.0, 0.0, 1.0, 0.0)), "cannot reach"),
        (command("q", "position", target=(0.7, -0.4, 0.0, 0.0, 0.0, 0.0, 0.0)), "quaternion"),
        (command("h", "handover"), "the right gripper holds nothing (no contact)"),
    ]
    for message, reason in bad:
        reports = loop.run(message, limit_s=0.1)
        assert statuses(reports) == ["failed"], reports
        assert reason in reports[0].reason, reports[0].reason
    for _ in range(50):
        loop.step()
    np.testing.assert_allclose(loop.q(), before, atol=1e-6)


def test_resent_id_is_reported_not_started_again(loop: Loop) -> None:
    first = command("same", "position", pose="plate_approach")
    loop.run(first)
    count = len(loop.reports)
    again = loop.step([first])
    assert again == [Report("same", "succeeded", "")]
    assert len(loop.reports) == count + 1 and not loop.commander.running


def test_new_command_preempts_and_stop_holds(loop: Loop) -> None:
    loop.step([command("long", "position", pose="retreat")])
    for _ in range(50):
        loop.step()
    reports = loop.step([command("other", "position", pose="plate_approach")])
    assert Report("long", "cancelled", "pre-empted by other") in reports
    for _ in range(50):
        loop.step()
    reports = loop.step([command("halt", "stop")])
    assert Report("other", "cancelled", "stopped by halt") in reports
    assert Report("halt", "succeeded", "") in reports
    for _ in range(100):  # it brakes at the stop deceleration, and the hold settles
        loop.step()
    held = grippers(loop)
    for _ in range(200):
        loop.step()
    # the grippers hold (the joints may still settle in the posture's null space)
    np.testing.assert_allclose(grippers(loop), held, atol=1e-4)
    # no velocity jumped: not at the start, the pre-emption, the stop or the hold
    assert loop.max_acceleration_ratio <= 1.0 + 1e-9


def test_a_stop_brakes_harder_than_the_smooth_limit_and_only_towards_zero(loop: Loop) -> None:
    loop.step([command("long", "position", pose="retreat")])
    for _ in range(150):
        loop.step()
    fastest = float(np.max(np.abs(loop.velocity)))
    assert fastest > 0.2, fastest  # under way
    loop.step([command("halt", "stop", arm="both")])
    steps = 1
    while np.max(np.abs(loop.velocity)) > 1e-3:
        loop.step()
        steps += 1
        assert steps < 200, loop.velocity
    braking_s = steps * PERIOD_S
    # at the stop deceleration, not the smooth limit's fastest / ACCELERATION_LIMIT
    assert braking_s <= fastest / STOP_ACCELERATION_LIMIT + 5 * PERIOD_S, braking_s
    assert braking_s < 0.5 * fastest / ACCELERATION_LIMIT
    assert loop.max_acceleration_ratio <= 1.0 + 1e-9  # and never faster, nor speeding up
    for _ in range(int(SETTLE_S / PERIOD_S) + 2):  # settled, back under the smooth limit
        loop.step()
    assert not np.any(loop.controller.acceleration.stopping)


def test_a_late_loop_brakes_in_time_not_in_steps() -> None:
    """A loop that steps every two periods (a loaded machine) stops in the same time as one
    on schedule, in half the steps, and still within the acceleration limits per second."""
    late = Loop(interval_s=2 * PERIOD_S)
    late.step([command("long", "position", pose="retreat")])
    for _ in range(75):
        late.step()
    fastest = float(np.max(np.abs(late.velocity)))
    assert fastest > 0.2, fastest
    late.step([command("halt", "stop", arm="both")])
    started = late.now
    while np.max(np.abs(late.velocity)) > 1e-3:
        late.step()
        assert late.now - started < 0.4, late.velocity
    assert late.now - started <= fastest / STOP_ACCELERATION_LIMIT + 5 * late.interval_s
    assert late.max_acceleration_ratio <= 1.0 + 1e-9


def test_a_stopped_arm_is_not_pulled_back_by_late_joint_states(loop: Loop) -> None:
    late: deque[JointState] = deque()  # the states arrive 20 ms after they were measured

    def step(commands: list[RobotCommand] | None = None) -> None:
        late.append(loop.backend.joint_state())
        state = late.popleft() if len(late) > 10 else late[0]
        objects = loop.backend.world_objects()
        loop.apply(loop.control.step(loop.now, Arrival(state, loop.now), objects, commands or []))
        loop.backend.step(PERIOD_S)
        loop.now += PERIOD_S

    step([command("long", "position", pose="retreat")])
    for _ in range(150):
        step()
    assert np.max(np.abs(loop.velocity)) > 0.2
    step([command("halt", "stop", arm="both")])
    while np.max(np.abs(loop.velocity)) > 1e-3:
        step()
    speeds = []
    for _ in range(300):
        step()
        speeds.append(float(np.max(np.abs(loop.velocity))))
    # held where it stopped: no correction back to where a late state last showed it
    assert max(speeds) < 2e-3, max(speeds)


def grippers(loop: Loop) -> np.ndarray:
    """Both gripper frames' positions [m] at the loop's configuration."""
    loop.model.update(loop.q())
    return np.array([loop.model.frame_pose(f"{arm}_gripper").translation for arm in ARMS])


def test_timeout_fails_with_the_remaining_error(loop: Loop) -> None:
    reports = loop.run(command("slow", "position", pose="retreat", timeout_s=0.1))
    assert reports[-1].status == "failed"
    assert "timeout in phase move" in reports[-1].reason and "mm" in reports[-1].reason


def test_grasp_both_arms_carry_then_leave(loop: Loop) -> None:
    sequence = [
        command("1", "position", pose="plate_approach"),
        command("2", "position", pose="plate_pregrasp"),
        command("3", "grasp", object="plate"),
        command("4", "position", pose="plate_lift"),
        command("5", "position", pose="plate_centre"),
        command("6", "position", "left", pose="plate_second_approach"),
        command("7", "position", "left", pose="plate_second_pregrasp"),
        command("8", "grasp", "left", object="plate"),
        command("9", "position", "both", pose="screw_pose"),
        command("10", "hold", "both", object="plate"),
        command("11", "leave", object="plate"),
    ]
    for message in sequence:
        reports = loop.run(message)
        assert reports[-1].status == "succeeded", (message, reports)
        if message.id == "8":
            assert loop.controller.holding_with_both
    plate = {o.name: o for o in loop.backend.world_objects().objects}["plate"]
    assert plate.held_by == "left_gripper"
    assert gripper_error(loop, "left", "screw_pose") < 5e-3
    assert loop.controller.cascade.failures == 0
    assert loop.max_speed_ratio <= 1.0


def test_initialise_returns_to_the_home_posture(loop: Loop) -> None:
    loop.run(command("away", "position", pose="retreat"))
    reports = loop.run(command("home", "initialise", "both"))
    assert reports[-1].status == "succeeded"
    assert np.abs(loop.q() - loop.model.home()).max() < 1e-2


def test_fail_running_reports_the_reason(loop: Loop) -> None:
    loop.step([command("m", "position", pose="retreat")])
    reports = loop.commander.fail_running("joint state stale (80 ms old; limit 50 ms)")
    assert reports == [Report("m", "failed", "joint state stale (80 ms old; limit 50 ms)")]
    assert not loop.commander.running
