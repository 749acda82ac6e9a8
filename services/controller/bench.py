"""``tandem bench controller``: the cascade on the peers' right-arm workload, side by side
with pink when it is installed, and the full dual-arm hierarchy.

The workload is that of the peer scripts (``shared/peers``): Baxter's right arm
(``right_s0..right_w2``, every other joint locked at 0), start configuration
:data:`START`, 10 targets made by forward kinematics of seeded random configurations (seed 7,
within 0.6 rad of the start and 85 % of each joint range; in the ``near_limits`` scenario two
joints of each goal sit 0.03 rad from a limit), 200 steps of 10 ms per target, joint position
and velocity limits, the hand pose task and a posture task. A target is reached when the hand
is within 1 mm and 10 mrad of it at some step.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from functools import partial

import numpy as np
import pinocchio as pin

from tandem.baxter import ARM_JOINTS

from .cascade import Cascade
from .daqp_solver import DaqpSolver
from .dual_arm import DualArmController
from .errors import ControllerError
from .hierarchy import Hierarchy
from .joint_limit_task import JointLimitTask
from .model import RobotModel
from .pose_task import PoseTask, pose_error
from .posture_task import PostureTask
from .proxqp_solver import ProxqpSolver
from .solver import QPSolver

__all__ = ["SCENARIOS", "START", "format_report", "make_targets", "run_benchmark"]

START = np.array([0.08, -1.0, 1.19, 1.94, -0.67, 1.03, 0.50])
FRAME = "right_hand_link"
DT = 0.01
STEPS_PER_TARGET = 200
TARGETS = 10
SEED = 7
SCENARIOS = ("nominal", "near_limits")
REACHED_POSITION = 1e-3  # [m]
REACHED_ROTATION = 1e-2  # [rad]
SOLVERS: dict[str, Callable[[], QPSolver]] = {"daqp": DaqpSolver, "proxqp": ProxqpSolver}


def make_targets(model: RobotModel, scenario: str, count: int = TARGETS) -> list[pin.SE3]:
    """The peers' reachable targets: hand poses of seeded random configurations."""
    if scenario not in SCENARIOS:
        raise ControllerError(f"scenario {scenario!r}: expected one of {SCENARIOS}")
    rng = np.random.default_rng(SEED)
    middle, half = (model.lower + model.upper) / 2, (model.upper - model.lower) / 2
    targets = []
    for _ in range(count):
        q = np.clip(
            START + rng.uniform(-0.6, 0.6, model.size), middle - 0.85 * half, middle + 0.85 * half
        )
        if scenario == "near_limits":
            for joint in rng.choice(model.size, 2, replace=False):
                high = q[joint] > middle[joint]
                q[joint] = model.upper[joint] - 0.03 if high else model.lower[joint] + 0.03
        model.update(q)
        targets.append(model.frame_pose(FRAME).copy())
    return targets


def _reached(errors: np.ndarray) -> bool:
    return bool(((errors[:, 0] < REACHED_POSITION) & (errors[:, 1] < REACHED_ROTATION)).any())


def _run_cascade(solver: QPSolver, scenario: str) -> dict:
    model = RobotModel(ARM_JOINTS["right"])
    targets = make_targets(model, scenario)
    pose = PoseTask(FRAME, gain=1.0 / DT)
    posture = PostureTask(model, START, gain=1.0 / DT)
    hierarchy = Hierarchy([[pose], [posture]], JointLimitTask(gain=0.5 / DT))
    cascade = Cascade(solver)

    def step(q: np.ndarray) -> np.ndarray:
        model.update(q)
        return cascade.solve(hierarchy, model, DT).velocity

    def pose_of(q: np.ndarray) -> pin.SE3:
        model.update(q)
        return model.frame_pose(FRAME)

    result = _drive(
        model.lower,
        model.upper,
        model.velocity_limit,
        targets,
        pose.set_target,
        step,
        pose_of,
        lambda: cascade.failures,
    )
    return {**result, "fallbacks": cascade.fallbacks}


def _run_solver(name: str, scenario: str) -> dict:
    return _run_cascade(SOLVERS[name](), scenario)


def _run_pink(scenario: str) -> dict:
    import pink
    import qpsolvers
    from pink.tasks import FrameTask
    from pink.tasks import PostureTask as PinkPostureTask

    model = RobotModel(ARM_JOINTS["right"])
    targets = make_targets(model, scenario)
    configuration = pink.Configuration(model.model, model.model.createData(), START.copy())
    frame_task = FrameTask(FRAME, position_cost=1.0, orientation_cost=1.0)
    posture = PinkPostureTask(cost=1e-3)
    posture.set_target(START.copy())
    tasks = [frame_task, posture]
    failures = 0

    def step(q: np.ndarray) -> np.ndarray:
        nonlocal failures
        configuration.update(q)
        problem = pink.build_ik(configuration, tasks, DT)
        result = qpsolvers.solve_problem(problem, solver="daqp")
        if not result.found or result.x is None:
            failures += 1
            return np.zeros(model.size)
        return result.x / DT

    def pose_of(q: np.ndarray) -> pin.SE3:
        configuration.update(q)
        return configuration.get_transform_frame_to_world(FRAME)

    return _drive(
        model.lower,
        model.upper,
        model.velocity_limit,
        targets,
        frame_task.set_target,
        step,
        pose_of,
        lambda: failures,
    )


def _drive(
    lower: np.ndarray,
    upper: np.ndarray,
    velocity_limit: np.ndarray,
    targets: Sequence[pin.SE3],
    set_target: Callable[[pin.SE3], None],
    step: Callable[[np.ndarray], np.ndarray],
    pose_of: Callable[[np.ndarray], pin.SE3],
    failures: Callable[[], int],
) -> dict:
    """Integrates ``step`` (q -> joint velocity) over the workload; times only ``step``."""
    q = START.copy()
    set_target(targets[0])
    for _ in range(50):  # warm-up: first-call allocations
        step(q)
    times_ns: list[int] = []
    reached = 0
    final = np.zeros(2)
    worst_speed = 0.0
    worst_margin = np.inf
    for target in targets:
        set_target(target)
        errors = np.empty((STEPS_PER_TARGET, 2))
        for k in range(STEPS_PER_TARGET):
            start = time.perf_counter_ns()
            velocity = step(q)
            q = q + velocity * DT
            times_ns.append(time.perf_counter_ns() - start)
            error = pose_error(pose_of(q), target)
            errors[k] = np.linalg.norm(error[:3]), np.linalg.norm(error[3:])
            worst_speed = max(worst_speed, float(np.max(np.abs(velocity) / velocity_limit)))
            worst_margin = min(worst_margin, float(np.min(np.minimum(q - lower, upper - q))))
        reached += _reached(errors)
        final = np.maximum(final, errors[-1])
    times_us = np.asarray(times_ns) / 1e3
    return {
        "step_us_median": round(float(np.median(times_us)), 1),
        "step_us_p99": round(float(np.percentile(times_us, 99)), 1),
        "reached": reached,
        "targets": len(targets),
        "failures": failures(),
        "max_final_position_error_m": float(final[0]),
        "max_final_rotation_error_rad": float(final[1]),
        "max_speed_over_limit": round(worst_speed, 4),
        "min_joint_limit_margin_rad": round(worst_margin, 4),
    }


def _run_full_stack(solver: QPSolver, steps: int = 400) -> dict:
    """Both arms, every task active: the hands carry a held object 10 cm to the side and
    down, under the safety level, the relative pose and the posture."""
    model = RobotModel()
    controller = DualArmController(model, solver, table_height=-0.2)
    q = model.home()
    model.update(q)
    controller.hold_object(True)
    shift = pin.SE3(np.eye(3), np.array([0.05, 0.10, -0.05]))
    for arm in ("left", "right"):
        controller.track(arm, shift * model.frame_pose(f"{arm}_gripper"))
    dt = 0.002
    times_ns = []
    for _ in range(steps):
        start = time.perf_counter_ns()
        result = controller.step(q, dt)
        q = q + result.velocity * dt
        times_ns.append(time.perf_counter_ns() - start)
    relative = np.linalg.norm(controller.relative.error(model))
    return {
        "full_stack_step_us_median": round(float(np.median(times_ns)) / 1e3, 1),
        "full_stack_step_us_p99": round(float(np.percentile(times_ns, 99)) / 1e3, 1),
        "full_stack_failures": controller.cascade.failures,
        "full_stack_fallbacks": controller.cascade.fallbacks,
        "full_stack_levels": len(controller.hierarchy.levels) + 1,
        "full_stack_relative_error": float(relative),
    }


def run_benchmark(
    solvers: Sequence[str] = ("daqp", "proxqp"),
    scenarios: Sequence[str] = SCENARIOS,
    rounds: int = 3,
) -> dict:
    """Every solver and scenario, pink (DAQP backend) in the same run when importable, and the
    full dual-arm hierarchy with the default solver (DAQP).

    The runs are interleaved ``rounds`` times (solver by solver, then again), and each
    figure is the run whose median step time is the median of its rounds, so that a load
    change on the machine hits every contender alike.
    """
    if rounds < 1:
        raise ControllerError(f"rounds {rounds}: need at least 1")
    unknown = [name for name in solvers if name not in SOLVERS]
    if unknown:
        raise ControllerError(f"unknown solvers {unknown}; known: {sorted(SOLVERS)}")
    try:
        import pink  # noqa: F401
        import qpsolvers  # noqa: F401

        pink_available = True
    except ImportError:
        pink_available = False
    report: dict = {"dt_s": DT, "steps_per_target": STEPS_PER_TARGET, "scenarios": {}}
    contenders: dict[str, Callable[[str], dict]] = {
        name: partial(_run_solver, name) for name in solvers
    }
    if pink_available:
        contenders["pink_daqp"] = _run_pink
    for scenario in scenarios:
        runs: dict[str, list[dict]] = {name: [] for name in contenders}
        for _ in range(rounds):
            for name, run in contenders.items():
                runs[name].append(run(scenario))
        results = {name: _median_run(done) for name, done in runs.items()}
        if pink_available:
            for name in solvers:
                results[name]["ratio_to_pink"] = round(
                    results[name]["step_us_median"] / results["pink_daqp"]["step_us_median"], 3
                )
        report["scenarios"][scenario] = results
    report["pink"] = (
        "measured in this run" if pink_available else "not installed (pin-pink, qpsolvers)"
    )
    report.update(_run_full_stack(DaqpSolver()))
    nominal = report["scenarios"].get("nominal", {}).get("daqp")
    if nominal:
        for key in ("step_us_median", "step_us_p99", "reached", "targets", "failures"):
            report[key] = nominal[key]
    return report


def _median_run(runs: list[dict]) -> dict:
    ordered = sorted(runs, key=lambda run: run["step_us_median"])
    return {**ordered[len(ordered) // 2], "rounds": len(runs)}


def format_report(report: dict) -> str:
    """The report as a table for people."""
    lines = [
        f"controller cascade, right arm, {report['steps_per_target']} steps per target,"
        f" dt {report['dt_s']} s"
    ]
    for scenario, results in report["scenarios"].items():
        lines.append(f"[{scenario}]")
        lines.append(
            f"  {'solver':10s} {'median us':>10s} {'p99 us':>9s} {'reached':>8s} {'failures':>9s}"
            f" {'final pos m':>12s} {'final rot rad':>14s} {'x pink':>7s}"
        )
        for name, result in results.items():
            ratio = result.get("ratio_to_pink")
            lines.append(
                f"  {name:10s} {result['step_us_median']:10.1f} {result['step_us_p99']:9.1f}"
                f" {result['reached']:>4d}/{result['targets']:<3d} {result['failures']:9d}"
                f" {result['max_final_position_error_m']:12.1e}"
                f" {result['max_final_rotation_error_rad']:14.1e}"
                f" {'' if ratio is None else f'{ratio:7.2f}'}"
            )
    lines.append(f"pink: {report['pink']}")
    lines.append(
        f"full dual-arm hierarchy ({report['full_stack_levels']} levels, DAQP): median"
        f" {report['full_stack_step_us_median']:.1f} us,"
        f" p99 {report['full_stack_step_us_p99']:.1f} us,"
        f" failures {report['full_stack_failures']},"
        f" fallbacks {report['full_stack_fallbacks']}"
    )
    return "\n".join(lines)
