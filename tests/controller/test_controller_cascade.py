"""The strict cascade: priorities, limits, convergence, and the dual-arm hierarchy."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tandem.baxter import ARM_JOINTS
from tandem.controller import (
    Cascade,
    DaqpSolver,
    DualArmController,
    Hierarchy,
    JointLimitTask,
    PoseTask,
    PostureTask,
    ProxqpSolver,
    QPSolution,
    RobotModel,
    TableTask,
)
from tandem.controller.bench import DT, FRAME, START, make_targets


def right_arm() -> RobotModel:
    return RobotModel(ARM_JOINTS["right"])


def test_higher_level_is_kept_exactly_when_a_lower_one_conflicts() -> None:
    model = right_arm()
    model.update(START)
    here = model.frame_pose(FRAME)
    position_only = PoseTask(FRAME, here * pin.SE3(np.eye(3), np.array([0.05, 0.0, 0.0])), 5.0)
    far_posture = PostureTask(model, START + 0.8, gain=5.0)  # wants to move everything
    strict = Hierarchy([[position_only], [far_posture]])
    alone = Hierarchy([[position_only]])
    velocity = Cascade(DaqpSolver()).solve(strict, model, 0.002).velocity
    first = Cascade(DaqpSolver()).solve(alone, model, 0.002).velocity
    rows = position_only.rows(model, 0.002)
    # every pose row is no worse than the pose level alone achieved (damping: ~1e-5 short)
    residual = np.abs(rows.jacobian @ velocity - rows.lower)
    assert np.all(residual <= np.abs(rows.jacobian @ first - rows.lower) + 2e-7)
    assert residual.max() < 1e-4 * np.abs(rows.lower).max()
    assert np.linalg.norm(velocity - first) > 1e-2  # the posture did use the null space
    # with equal priority the posture would spoil the pose rows
    together = Hierarchy([[position_only, far_posture]])
    blended = Cascade(DaqpSolver()).solve(together, model, 0.002).velocity
    assert np.linalg.norm(rows.jacobian @ blended - rows.lower) > 1e-2


@pytest.mark.parametrize("scenario", ["nominal", "near_limits"])
def test_converges_within_limits_with_zero_failures(scenario: str) -> None:
    model = right_arm()
    targets = make_targets(model, scenario, count=3)
    pose = PoseTask(FRAME, gain=1.0 / DT)
    hierarchy = Hierarchy(
        [[pose], [PostureTask(model, START, gain=1.0 / DT)]], JointLimitTask(gain=0.5 / DT)
    )
    cascade = Cascade(DaqpSolver())
    q = START.copy()
    reached = 0
    for target in targets:
        pose.set_target(target)
        for _ in range(200):
            model.update(q)
            velocity = cascade.solve(hierarchy, model, DT).velocity
            assert np.all(np.abs(velocity) <= model.velocity_limit + 1e-9)
            q = q + velocity * DT
            assert np.all(q >= model.lower - 1e-9) and np.all(q <= model.upper + 1e-9)
        model.update(q)
        error = pose.error(model)
        reached += np.linalg.norm(error[:3]) < 1e-3 and np.linalg.norm(error[3:]) < 1e-2
    assert cascade.failures == 0
    if scenario == "nominal":
        assert reached == len(targets)


def test_inequality_level_stops_the_hand_at_the_table_without_a_jump() -> None:
    model = right_arm()
    model.update(START)
    start = model.frame_pose("right_gripper")
    table = start.translation[2] - 0.10
    below = pin.SE3(start.rotation, start.translation - np.array([0.0, 0.0, 0.3]))
    pose = PoseTask("right_gripper", below, gain=2.0, max_linear_speed=0.2)
    hierarchy = Hierarchy(
        [
            [TableTask("right_gripper", table, clearance=0.0, band=0.05)],
            [pose],
            [PostureTask(model, START)],
        ]
    )
    cascade = Cascade(DaqpSolver())
    q, dt = START.copy(), 0.002
    previous = None
    for _ in range(1500):
        model.update(q)
        velocity = cascade.solve(hierarchy, model, dt).velocity
        if previous is not None:
            assert np.abs(velocity - previous).max() < 0.05  # no jump when the row turns on
        previous = velocity
        q = q + velocity * dt
    model.update(q)
    assert model.frame_pose("right_gripper").translation[2] == pytest.approx(table, abs=2e-3)
    assert cascade.failures == 0


def test_proxqp_runs_the_same_cascade() -> None:
    model = right_arm()
    model.update(START)
    target = model.frame_pose(FRAME) * pin.SE3(np.eye(3), np.array([0.02, 0.01, 0.0]))
    pose = PoseTask(FRAME, target, gain=5.0)
    hierarchy = Hierarchy([[pose], [PostureTask(model, START)]])
    daqp = Cascade(DaqpSolver()).solve(hierarchy, model, 0.002)
    prox = Cascade(ProxqpSolver()).solve(hierarchy, model, 0.002)
    assert prox.failed_level is None, prox.status
    np.testing.assert_allclose(prox.velocity, daqp.velocity, atol=1e-4)


def test_dual_arm_hierarchy_carries_a_held_object_rigidly() -> None:
    model = RobotModel()
    controller = DualArmController(model, DaqpSolver(), table_height=-0.2)
    q = model.home()
    model.update(q)
    controller.hold_object(True)
    shift = pin.SE3(np.eye(3), np.array([0.05, 0.08, -0.04]))
    targets = {arm: shift * model.frame_pose(f"{arm}_gripper") for arm in ("left", "right")}
    controller.track("left", targets["left"])  # only the left is driven: the right follows
    dt = 0.002
    for _ in range(1500):
        result = controller.step(q, dt)
        assert result.failed_level is None
        q = q + result.velocity * dt
        assert np.linalg.norm(controller.relative.error(model)[:3]) < 2e-3
    model.update(q)
    for arm in ("left", "right"):
        error = model.frame_pose(f"{arm}_gripper").translation - targets[arm].translation
        assert np.linalg.norm(error) < 2e-3
    assert "relative" in controller.hierarchy.describe()


class _FailingHierarchy(DaqpSolver):
    """DAQP whose hierarchical call always fails: the cascade must solve level by level."""

    def solve_hierarchy(self, problem):
        return QPSolution(None, "primal infeasible", 0)


@pytest.mark.parametrize("seed", range(4))
def test_one_call_hierarchy_matches_the_level_by_level_cascade(seed: int) -> None:
    model = right_arm()
    rng = np.random.default_rng(seed)
    q = START + rng.uniform(-0.3, 0.3, model.size)
    model.update(q)
    hand = model.frame_pose("right_gripper")
    target = hand * pin.SE3(pin.exp3(rng.normal(scale=0.1, size=3)), rng.normal(scale=0.03, size=3))
    hierarchy = Hierarchy(
        [
            [TableTask("right_gripper", hand.translation[2] - 0.03, clearance=0.0, band=0.05)],
            [PoseTask("right_gripper", target, gain=5.0)],
            [PostureTask(model, START, gain=2.0)],
        ]
    )
    at_once = Cascade(DaqpSolver())
    result = at_once.solve(hierarchy, model, 0.002)
    by_level = Cascade(DaqpSolver(), native=False).solve(hierarchy, model, 0.002)
    assert result.failed_level is None and at_once.fallbacks == 0
    np.testing.assert_allclose(result.velocity, by_level.velocity, atol=1e-4)


def test_failed_hierarchical_call_falls_back_to_level_by_level() -> None:
    model = right_arm()
    model.update(START)
    target = model.frame_pose(FRAME) * pin.SE3(np.eye(3), np.array([0.02, 0.0, 0.01]))
    hierarchy = Hierarchy([[PoseTask(FRAME, target, gain=5.0)], [PostureTask(model, START)]])
    cascade = Cascade(_FailingHierarchy())
    result = cascade.solve(hierarchy, model, 0.002)
    expected = Cascade(DaqpSolver(), native=False).solve(hierarchy, model, 0.002)
    assert cascade.fallbacks == 1 and cascade.failures == 0
    assert result.failed_level is None
    np.testing.assert_allclose(result.velocity, expected.velocity, atol=1e-12)
