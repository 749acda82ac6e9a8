"""Tasks: Jacobians against finite differences, activations, limits and bad parameters."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tandem.controller import (
    AccelerationLimit,
    ControlTaskError,
    JointLimitTask,
    ManipulabilityTask,
    ModelError,
    PoseTask,
    PostureTask,
    RelativePoseTask,
    RobotModel,
    TableTask,
    smooth_step,
)

MODEL = RobotModel()


def test_a_stopping_joint_is_judged_by_the_stop_limit_only_while_it_slows() -> None:
    limits = AccelerationLimit(4.0, stop_limit=15.0)
    previous = np.array([1.0, 1.0, 1.0])
    velocity = np.array([0.96, 0.85, 1.04])  # 4, 15 and 4 rad/s^2 over 10 ms
    assert np.allclose(limits.ratios(velocity, previous, 0.01), [1.0, 3.75, 1.0])
    limits.stopping = np.array([True, True, True])
    assert np.allclose(limits.ratios(velocity, previous, 0.01), [4 / 15, 1.0, 1.0])
    lower, upper = limits.bounds(np.full(3, -2.0), np.full(3, 2.0), previous, 0.01)
    assert np.allclose(lower, 0.85) and np.allclose(upper, 1.04)  # slows at 15, speeds up at 4


def test_joints_a_task_brakes_slow_at_the_stop_limit_for_that_step_only() -> None:
    limits = AccelerationLimit(4.0, stop_limit=15.0)
    previous = np.array([1.0, 1.0])
    wide = np.full(2, -2.0), np.full(2, 2.0)
    lower, upper = limits.bounds(*wide, previous, 0.01, braking=np.array([True, False]))
    assert np.allclose(lower, [0.85, 0.96]) and np.allclose(upper, 1.04)
    assert np.allclose(limits.ratios(np.array([0.85, 0.96]), previous, 0.01), [1.0, 1.0])
    lower, _ = limits.bounds(*wide, previous, 0.01)  # the next step asks for no braking
    assert np.allclose(lower, 0.96)
    assert np.allclose(limits.ratios(np.array([0.85, 0.96]), previous, 0.01), [3.75, 1.0])


def configuration(seed: int) -> np.ndarray:
    return MODEL.home() + np.random.default_rng(seed).normal(scale=0.3, size=MODEL.size)


def numeric_rate(error_of, q: np.ndarray, velocity: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """d(error)/dt along ``velocity`` by central differences."""
    MODEL.update(q + h * velocity)
    ahead = error_of()
    MODEL.update(q - h * velocity)
    behind = error_of()
    return (ahead - behind) / (2 * h)


@pytest.mark.parametrize("seed", range(3))
def test_manipulability_gradient_matches_finite_differences(seed: int) -> None:
    task = ManipulabilityTask(MODEL, "right", "right_gripper")
    q = configuration(seed)
    MODEL.update(q)
    _, gradient = task.value_and_gradient(MODEL)
    numeric = np.array(
        [
            numeric_rate(lambda: np.array([task.value_and_gradient(MODEL)[0]]), q, e)[0]
            for e in np.eye(MODEL.size)
        ]
    )
    np.testing.assert_allclose(gradient, numeric, atol=1e-7)
    assert np.all(gradient[MODEL.arm_indices("left")] == 0.0)


@pytest.mark.parametrize("seed", range(3))
def test_pose_error_rate_is_minus_the_jacobian_velocity(seed: int) -> None:
    q = configuration(seed)
    MODEL.update(q)
    task = PoseTask("left_gripper", pin.SE3(np.eye(3), np.array([0.6, 0.3, 0.1])))
    jacobian = task.rows(MODEL, 0.01).jacobian
    velocity = np.random.default_rng(seed).normal(size=MODEL.size)
    rate = numeric_rate(lambda: task.error(MODEL), q, velocity)
    np.testing.assert_allclose(rate[:3], -(jacobian @ velocity)[:3], atol=1e-6)


@pytest.mark.parametrize("seed", range(3))
def test_relative_pose_jacobian_predicts_the_error_rate(seed: int) -> None:
    q = configuration(seed)
    MODEL.update(q)
    task = RelativePoseTask("left_gripper", "right_gripper")
    task.capture(MODEL)
    task.relative = task.relative * pin.SE3(np.eye(3), np.array([0.0, 0.05, 0.0]))
    jacobian = task.rows(MODEL, 0.01).jacobian
    velocity = np.random.default_rng(seed + 10).normal(size=MODEL.size)
    rate = numeric_rate(lambda: task.error(MODEL), q, velocity)
    np.testing.assert_allclose(rate[:3], -(jacobian @ velocity)[:3], atol=1e-6)
    # both arms take part
    assert np.abs(jacobian[:, MODEL.arm_indices("left")]).max() > 0.1
    assert np.abs(jacobian[:, MODEL.arm_indices("right")]).max() > 0.1


def test_relative_pose_capture_gives_zero_error() -> None:
    MODEL.update(configuration(4))
    task = RelativePoseTask("left_gripper", "right_gripper")
    task.capture(MODEL)
    np.testing.assert_allclose(task.error(MODEL), 0.0, atol=1e-12)


def test_smooth_step_is_continuous_with_its_slope() -> None:
    t = np.linspace(-0.5, 1.5, 2001)
    s = smooth_step(t)
    assert s[0] == 0.0 and s[-1] == 1.0
    assert np.abs(np.diff(s)).max() < 2e-3
    slope = np.diff(s) / np.diff(t)
    assert np.abs(np.diff(slope)).max() < 1e-2


def test_table_task_is_inactive_far_above_and_pushes_up_below() -> None:
    MODEL.update(MODEL.home())
    z = MODEL.frame_pose("right_gripper").translation[2]
    far = TableTask("right_gripper", table_height=z - 1.0).rows(MODEL, 0.002)
    assert far.activation[0] == 0.0
    inside = TableTask("right_gripper", table_height=z - 0.03, band=0.05).rows(MODEL, 0.002)
    assert 0.0 < inside.activation[0] < 1.0 and inside.lower[0] < 0.0
    below = TableTask("right_gripper", table_height=z + 0.01).rows(MODEL, 0.002)
    assert below.activation[0] == 1.0 and below.lower[0] > 0.0


@settings(max_examples=60, deadline=None)
@given(
    joint=st.integers(0, MODEL.size - 1),
    distance=st.floats(0.0, 0.5),
    side=st.sampled_from(["lower", "upper"]),
    dt=st.sampled_from([0.002, 0.01, 0.05]),
)
def test_joint_limit_bounds_never_let_a_step_cross_a_limit(joint, distance, side, dt) -> None:
    task = JointLimitTask(margin=0.0)
    q = MODEL.home()
    q[joint] = MODEL.lower[joint] + distance if side == "lower" else MODEL.upper[joint] - distance
    MODEL.update(q)
    lower, upper = task.velocity_bounds(MODEL, dt)
    assert np.all(lower <= upper)
    assert np.all(np.abs(lower) <= MODEL.velocity_limit + 1e-12)
    assert np.all(np.abs(upper) <= MODEL.velocity_limit + 1e-12)
    for velocity in (lower, upper):
        after = q + velocity * dt
        assert np.all(after >= MODEL.lower - 1e-12) and np.all(after <= MODEL.upper + 1e-12)


def test_joint_limit_bounds_change_continuously_towards_a_limit() -> None:
    task = JointLimitTask(band=0.2, gain=10.0)
    q = MODEL.home()
    previous = None
    for distance in np.linspace(0.4, 0.0, 401):
        q[0] = MODEL.lower[0] + distance
        MODEL.update(q)
        lower = task.velocity_bounds(MODEL, 0.002)[0][0]
        if previous is not None:
            assert abs(lower - previous) < 0.03
        previous = lower
    assert previous == 0.0


def test_bad_parameters_and_names_are_named() -> None:
    with pytest.raises(ModelError, match="unknown joints"):
        RobotModel(["right_s0", "elbow_of_nobody"])
    with pytest.raises(ModelError, match="unknown frame 'nose'"):
        MODEL.frame_id("nose")
    with pytest.raises(ModelError, match="configuration"):
        MODEL.update(np.full(MODEL.size, np.nan))
    with pytest.raises(ControlTaskError, match="gain"):
        PoseTask("right_gripper", gain=0.0)
    with pytest.raises(ControlTaskError, match="band"):
        TableTask("right_gripper", 0.0, band=-1.0)
    with pytest.raises(ControlTaskError, match="target"):
        PostureTask(MODEL, np.zeros(3))
    with pytest.raises(ControlTaskError, match="not finite"):
        PoseTask("right_gripper").set_target(pin.SE3(np.eye(3), np.array([np.nan, 0, 0])))


@pytest.mark.parametrize("dt", [0.002, 0.01])
def test_joint_limit_bounds_follow_the_activation_formula_on_every_side(dt: float) -> None:
    """The per-side evaluation equals the formula applied to the whole margin vector:
    activation bound, no step across the limit, within the velocity limits."""
    task = JointLimitTask(band=0.2, gain=25.0, margin=0.01)
    rng = np.random.default_rng(3)
    limit = MODEL.velocity_limit
    for k in range(200):
        # ranges slightly beyond the limits (violations), and often near them
        q = rng.uniform(MODEL.lower - 0.05, MODEL.upper + 0.05)
        if k % 4 == 0:
            q = np.clip(q, MODEL.lower + 0.3, MODEL.upper - 0.3)  # every side outside the band
        MODEL.update(q)
        rates = []
        for margin in (q - (MODEL.lower + 0.01), (MODEL.upper - 0.01) - q):
            rate, _ = task.bound(margin, limit)
            rates.append(np.clip(np.maximum(rate, -margin / dt), -limit, limit))
        lower, upper = task.velocity_bounds(MODEL, dt)
        np.testing.assert_allclose(lower, rates[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(upper, np.maximum(-rates[1], rates[0]), rtol=0, atol=1e-12)


def test_frame_pose_follows_the_configuration_and_matches_the_kinematics() -> None:
    q = configuration(5)
    MODEL.update(q)
    before = MODEL.frame_pose("left_gripper")
    assert before.isApprox(MODEL.frame("left_gripper").pose, 1e-12)
    MODEL.update(q + 0.1)
    after = MODEL.frame_pose("left_gripper")
    assert not after.isApprox(before, 1e-6)  # a copy: the earlier pose did not move with it
    MODEL.update(q)
    assert MODEL.frame_pose("left_gripper").isApprox(before, 1e-12)
