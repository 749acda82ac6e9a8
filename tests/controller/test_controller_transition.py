"""Pose tasks switched on and off ramp in and out: the commanded velocity has no jump at a
switch even with the acceleration limits out of the way (10^6 rad/s^2), where switching at
once jumps; a hold switches at once."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tandem.controller import (
    ControlTaskError,
    DaqpSolver,
    DualArmController,
    DualArmGains,
    RobotModel,
)
from tandem.controller.transition import TRANSITION_S, TransitionBlend

DT = 0.002
NO_ACCELERATION_LIMIT = DualArmGains(max_joint_acceleration=1e6, stop_acceleration=1e6)


def controller(transition_s: float) -> DualArmController:
    model = RobotModel()
    model.update(model.home())
    arm = DualArmController(
        model, DaqpSolver(), -0.2, NO_ACCELERATION_LIMIT, transition_s=transition_s
    )
    arm.track("left", model.frame_pose("left_gripper"), smooth=False)
    arm.rest("left", model.home()[model.arm_indices("left")])
    return arm


def run(arm: DualArmController, q: np.ndarray, steps: int) -> tuple[np.ndarray, float]:
    """Steps ``arm`` from ``q``; the configuration reached and the largest change of the
    commanded velocity from one step to the next [rad/s] (from the last command before)."""
    largest = 0.0
    for _ in range(steps):
        last = arm.velocity.copy()
        velocity = arm.step(q, DT).velocity
        largest = max(largest, float(np.abs(velocity - last).max()))
        q = q + velocity * DT
        assert np.all(np.abs(velocity) <= arm.model.velocity_limit + 1e-9)
    return q, largest


def target(arm: DualArmController) -> pin.SE3:
    here = arm.model.frame_pose("right_gripper")
    return pin.SE3(here.rotation, here.translation + np.array([0.10, 0.05, -0.05]))


def switch_jumps(transition_s: float) -> tuple[float, float, float]:
    """The largest velocity change per step: at rest, then over switching the right arm's
    pose task on, then over switching it off halfway there (the posture takes it home)."""
    arm = controller(transition_s)
    q = arm.model.home()
    q, still = run(arm, q, 20)
    arm.track("right", target(arm))
    q, on = run(arm, q, 300)
    arm.release("right")
    q, off = run(arm, q, 300)
    return still, on, off


def test_a_pose_task_ramps_in_and_out_without_a_velocity_jump() -> None:
    _, on_at_once, off_at_once = switch_jumps(0.0)
    still, on, off = switch_jumps(TRANSITION_S)
    assert still < 1e-9
    assert on_at_once > 0.1 and off_at_once > 0.02  # switching at once: a jump in one step
    assert on < on_at_once / 20
    assert off < off_at_once / 10
    # the bound of the blend: the smooth step's steepest slope, 1.5 / T, times the change
    assert on < 1.5 * DT / TRANSITION_S * on_at_once * 1.5


def test_the_blend_starts_at_the_velocity_before_and_ends_on_the_new_hierarchy() -> None:
    arm = controller(TRANSITION_S)
    q = arm.model.home()
    q, _ = run(arm, q, 5)
    before = arm.velocity.copy()
    arm.track("right", target(arm))
    assert arm.transitions.blending == 2
    first = arm.step(q, DT).velocity
    assert np.abs(first - before).max() < 1e-9  # activation 0 at the switch
    steps = round(TRANSITION_S / DT)
    q, _ = run(arm, q + first * DT, steps)
    assert arm.transitions.blending == 1
    assert "pose:right_gripper" in arm.hierarchy.describe()


def test_switches_during_a_transition_pile_up_and_stay_smooth() -> None:
    arm = controller(TRANSITION_S)
    q, _ = run(arm, arm.model.home(), 5)
    arm.track("right", target(arm))
    q, first = run(arm, q, 40)
    arm.release("right")
    assert arm.transitions.blending == 3
    q, second = run(arm, q, 40)
    arm.track("right", target(arm))
    assert arm.transitions.blending == 4
    q, third = run(arm, q, 300)
    assert max(first, second, third) < 0.02
    assert arm.transitions.blending == 1


def test_a_hold_switches_at_once() -> None:
    arm = controller(TRANSITION_S)
    arm.track("right", arm.model.frame_pose("right_gripper"), smooth=False)
    assert arm.transitions.blending == 1
    arm.release("right")
    arm.track("right", arm.model.frame_pose("right_gripper"), smooth=False)
    assert arm.transitions.blending == 1


def test_switches_before_a_step_count_as_one() -> None:
    arm = controller(TRANSITION_S)
    arm.track("right", target(arm))  # before the first step: in at once
    assert arm.transitions.blending == 1
    arm.step(arm.model.home(), DT)
    arm.release("right")
    arm.hold_object(True)
    assert arm.transitions.blending == 2


def test_a_transition_time_must_be_finite_and_not_negative() -> None:
    hierarchy = controller(0.0).hierarchy
    for bad in (-0.1, float("inf"), float("nan")):
        with pytest.raises(ControlTaskError, match="transition time"):
            TransitionBlend(hierarchy, bad)
