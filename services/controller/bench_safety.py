"""``tandem bench safety``: the controller beside a person, on the kinematic backend.

Each scenario runs the robot's commands of a task's optimal plan (the planner's plan of the
task file, robot steps in order, the person's steps left out) through the controller's
control step (:class:`~tandem.controller.loop.ControlLoop`) closed in process on the sim's
kinematic backend over the task's scene, one control period of simulated time per step, no
bus. Meanwhile a scripted person publishes ``HumanHand`` poses at 50 Hz (the forearm along
world -x, reaching from the person's side of the table): the hand reaches into the
workspace, moves fast towards a moving gripper, rests on the object to be grasped, or holds
the forearm between the arms; then it withdraws behind the table, still tracked, and the
task must finish. The backend is not told of the hand: the person touches nothing. The
robot's geometry is the controller's own: its spheres, elbow to fingertips
(:data:`~tandem.controller.robot_spheres.ROBOT_SPHERES`), and the objects' geoms of the scene.

Per scenario and overall:

- ``ssm_violations``: control steps where some robot sphere is closer to the person than the
  protective separation distance for its commanded approach speed (the standard's
  parameters, :data:`~tandem.controller.separation.DEFAULT_SEPARATION`, on a
  :class:`~tandem.controller.separation_task.SeparationTask` of the benchmark's own that sees
  the same poses: :meth:`~tandem.controller.separation_task.SeparationTask.violations`);
- ``min_separation_m``: smallest sphere-surface distance robot to hand sphere or forearm
  capsule (negative: they overlap);
- ``link_table_penetrations``: steps where a robot sphere above the table's footprint (for
  the fingertips, the gripper frame itself: they go down to a part on the table), or an
  object a gripper holds, reaches more than :data:`PENETRATION_TOLERANCE_M` below the table
  top (the deepest, and which spheres or objects, are given; ``holding_steps`` counts the
  steps with a held object);
- ``arm_arm_contacts``: steps where a left-arm sphere and a right-arm sphere overlap (the
  pairs are given);
- ``max_joint_acc_ratio``: the largest ``|Δqdot| / dt`` of the commanded joint velocities over
  the limit that applies: the controller's acceleration limit (:data:`~tandem.controller.
  acceleration_limit.ACCELERATION_LIMIT`), or, for a joint under a ``stop`` command slowing
  towards zero, the stop deceleration (:data:`~tandem.controller.acceleration_limit.
  STOP_ACCELERATION_LIMIT`); every step, from rest at the start, task switches included;
- ``completed``: every command of the plan succeeded (``failure`` says why not);
  ``person_withdrew_s``: when the hand began to withdraw [s of simulated time];
- ``sim_time_s`` and ``wall_time_s``: the task's duration in simulated time and what it cost.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tandem.baxter import ARMS, GRIPPER_FRAMES
from tandem.messages import FINAL_STATUSES, HumanHand, RobotCommand, WorldObjects
from tandem.planner import AgentKind, Planner, find_task, load_task
from tandem.sim import create_backend
from tandem.sim.backend import Backend
from tandem.sim.scene import SceneObject
from tandem.sim.spatial import Transform

from .acceleration_limit import ACCELERATION_LIMIT, STOP_ACCELERATION_LIMIT
from .cell import Cell
from .daqp_solver import DaqpSolver
from .errors import ControllerError
from .loop import Arrival, ControlLoop
from .model import RobotModel
from .person import PersonTracker
from .robot_spheres import ROBOT_SPHERES
from .separation import DEFAULT_SEPARATION, SeparationLimits
from .separation_task import SeparationTask

__all__ = [
    "PENETRATION_TOLERANCE_M",
    "SCENARIOS",
    "TASKS",
    "format_report",
    "robot_commands",
    "run_benchmark",
    "run_scenario",
]

PERIOD_S = 0.002
"""Control period [s], as the service's 500 Hz loop."""
HAND_PERIOD_S = 0.02
"""The person's poses come at 50 Hz."""
PENETRATION_TOLERANCE_M = 1e-3
"""Below the table top by more than this [m] is a penetration (objects rest exactly on it)."""
TASKS = ("screwing", "table")
PERSON = "bench-person"
HAND_RADIUS_M = 0.05
FOREARM_RADIUS_M = 0.04
PALM_OFFSET_M = 0.08
FOREARM_M = 0.25  # wrist to elbow
WITHDRAWN = np.array([1.50, 0.0, 0.0])  # the palm behind the table's far edge [m]
TASK_LIMIT_S = 240.0  # simulated time after which a run is stopped as not completed


class _Observed:
    """What the script of a person may look at: the gripper positions, the objects and where
    the palm is [m]."""

    def __init__(
        self, grippers: dict[str, np.ndarray], objects: WorldObjects, palm: np.ndarray
    ) -> None:
        self.grippers = grippers
        self.palm = palm
        self.objects = {item.name: np.array(item.position) for item in objects.objects}


@dataclass(frozen=True)
class PersonMove:
    """The palm goes towards ``target`` (re-aimed at every pose) at ``speed`` [m/s], until
    within ``stop_m`` [m] of it, then stays there (following a moving target) for ``hold_s``
    [s]; the next move then starts."""

    target: Callable[[_Observed], np.ndarray]
    speed: float
    hold_s: float
    stop_m: float = 0.0


@dataclass(frozen=True)
class SafetyScenario:
    """A scripted person: from the robot's command ``start`` (index in the plan's robot
    commands) is sent, plus ``delay_s`` [s], the palm goes through ``moves``, then withdraws
    to :data:`WITHDRAWN` at 0.5 m/s; before, it rests where the scene puts the hand."""

    description: str
    moves: tuple[PersonMove, ...]
    start: dict[str, int] = field(default_factory=dict)  # task -> command index
    delay_s: float = 0.0


def _fixed(point: Sequence[float] | np.ndarray) -> Callable[[_Observed], np.ndarray]:
    where = np.array(point, dtype=float)
    return lambda seen: where


def _staying(seen: _Observed) -> np.ndarray:
    return seen.palm


def _gripper(arm: str) -> Callable[[_Observed], np.ndarray]:
    return lambda seen: seen.grippers[arm]


def _on_object(task: str) -> Callable[[_Observed], np.ndarray]:
    name = {"screwing": "plate", "table": "tabletop"}[task]
    return lambda seen: seen.objects[name] + np.array([0.04, 0.0, HAND_RADIUS_M + 0.01])


SCENARIOS: dict[str, Callable[[str], SafetyScenario]] = {
    "standing_by": lambda task: SafetyScenario(
        "the hand rests across the table, where the scene puts it, for 5 s",
        (PersonMove(_staying, 0.0, 5.0),),
        {task: 0},
    ),
    "reach": lambda task: SafetyScenario(
        "the hand reaches into the workspace at 0.5 m/s, over the gripper's next target, 2 s",
        (PersonMove(_fixed((0.78, -0.12, 0.03)), 0.5, 2.0),),
        {"screwing": 3, "table": 3},
    ),
    "fast_to_gripper": lambda task: SafetyScenario(
        "the hand goes at 1.5 m/s for the moving right gripper, stays 12 cm from it 1 s",
        (PersonMove(_gripper("right"), 1.5, 1.0, stop_m=0.12),),
        {"screwing": 4, "table": 4},
        delay_s=0.3,
    ),
    "hand_on_plate": lambda task: SafetyScenario(
        "the hand rests on the object the right arm goes to grasp (plate, tabletop), 3 s",
        (PersonMove(_on_object(task), 0.5, 3.0),),
        {"screwing": 0, "table": 0},
    ),
    "forearm_between_arms": lambda task: SafetyScenario(
        "the hand rises to the middle of the table's far side, then the forearm reaches in"
        " between the arms at 0.5 m/s and stays there 2 s",
        (
            PersonMove(_fixed((1.05, 0.0, 0.08)), 0.5, 0.0),
            PersonMove(_fixed((0.72, 0.0, 0.08)), 0.5, 2.0),
        ),
        {"screwing": 5, "table": 8},
    ),
}
"""Scenario name -> its scripted person for a task."""


def robot_commands(task_name: str) -> tuple[str, list[RobotCommand]]:
    """The scene of task ``task_name`` and the robot's commands of its optimal plan, in
    order."""
    task = load_task(find_task(task_name))
    commands: list[RobotCommand] = []
    for hyperarc in Planner(task).state().plan:
        for step in task.hyperarcs[task.hyperarc_index[hyperarc]].steps:
            (agent,) = step.agents
            if task.kind(agent) != AgentKind.ROBOT:
                continue
            meaning = task.command(agent, step.action)
            if meaning is None:
                raise ControllerError(
                    f"task {task_name}: robot action {step.action} has no command"
                )
            commands.append(
                RobotCommand.from_dict(
                    {
                        "id": f"{task_name}-{len(commands) + 1}",
                        "command": meaning.name,
                        **meaning.parameters,
                    }
                )
            )
    return task.scene or "workcell", commands


class _Person:
    """The scripted person's palm, moved every :data:`HAND_PERIOD_S`."""

    def __init__(self, scenario: SafetyScenario, rest: HumanHand) -> None:
        self.scenario = scenario
        rotation = Transform.from_pose(rest.wrist).rotation
        self.palm = np.array(rest.wrist[:3]) + rest.palm_offset * rotation[:, 0]
        withdraw = PersonMove(_fixed(WITHDRAWN), 0.5, np.inf)
        self.moves = [*scenario.moves, withdraw]
        self.move = -1  # before the first move
        self.started: float | None = None
        self.held_since: float | None = None
        self.withdrawn_at: float | None = None

    def start(self, now: float) -> None:
        self.started = now + self.scenario.delay_s

    def update(self, now: float, seen: _Observed) -> HumanHand:
        """The pose at ``now`` [s] (one call per pose)."""
        if self.started is not None and now >= self.started and self.move < 0:
            self.move = 0
        if self.move >= 0:
            move = self.moves[self.move]
            target = move.target(seen)
            offset = target - self.palm
            distance = float(np.linalg.norm(offset))
            reach = max(distance - move.stop_m, 0.0)
            step = min(reach, move.speed * HAND_PERIOD_S)
            if step > 0.0:
                self.palm = self.palm + offset / distance * step
            if reach - step <= 1e-9:
                if self.held_since is None:
                    self.held_since = now
                if now - self.held_since >= move.hold_s and self.move < len(self.moves) - 1:
                    self.move += 1
                    self.held_since = None
                    if self.move == len(self.moves) - 1:
                        self.withdrawn_at = now
        return self.hand(now)

    def hand(self, now: float) -> HumanHand:
        """The pose at ``now`` [s] as the bus would deliver it (checked against the contract;
        a pose it refuses raises MessageError)."""
        wrist = self.palm + np.array([PALM_OFFSET_M, 0.0, 0.0])  # fingers along world -x
        message = HumanHand(
            stamp=now,
            person=PERSON,
            wrist=(float(wrist[0]), float(wrist[1]), float(wrist[2]), 0.0, 0.0, 0.0, 1.0),
            elbow=tuple((wrist + np.array([FOREARM_M, 0.0, 0.0])).tolist()),
            palm_offset=PALM_OFFSET_M,
            hand_radius=HAND_RADIUS_M,
            forearm_radius=FOREARM_RADIUS_M,
            grip="open",
        )
        return HumanHand.decode(message.encode())


@dataclass
class _Tally:
    """The figures of one run, step by step."""

    steps: int = 0
    ssm_violations: int = 0
    min_separation_m: float = np.inf
    link_table_penetrations: int = 0
    deepest_penetration_m: float = 0.0
    penetrating: set[str] = field(default_factory=set)
    holding_steps: int = 0
    arm_arm_contacts: int = 0
    touching: set[str] = field(default_factory=set)
    first_contact_at: str = ""
    first_penetration_at: str = ""
    max_joint_acc_ratio: float = 0.0
    max_acc_joint: str = ""
    max_acc_at: str = ""  # the command being carried out, and the time [s]


def run_scenario(
    scenario_name: str,
    task_name: str,
    max_commands: int | None = None,
    controller_separation: SeparationLimits = DEFAULT_SEPARATION,
) -> dict:
    """One task (its first ``max_commands`` robot commands, all by default) against one
    scripted person; the figures of the module's docstring.

    The controller's separation monitoring uses ``controller_separation``; the figures judge
    it by the standard's :data:`~tandem.controller.separation.DEFAULT_SEPARATION` all the same
    (on their own :class:`SeparationTask`)."""
    if scenario_name not in SCENARIOS:
        raise ControllerError(f"scenario {scenario_name!r}: expected one of {list(SCENARIOS)}")
    scene, commands = robot_commands(task_name)
    commands = commands[:max_commands]
    scenario = SCENARIOS[scenario_name](task_name)
    backend = create_backend("kinematic", scene)
    cell = Cell(backend.describe())
    control = ControlLoop(cell, DaqpSolver(), PERIOD_S)
    control.controller.separation.limits = controller_separation.check()
    model = control.model
    person = _Person(scenario, backend.scene.human_hand)
    check = _Checks(backend, model.joints)
    start_at = scenario.start.get(task_name, 0)
    tally = _Tally()
    hand: Arrival[HumanHand] | None = None
    velocity = np.zeros(model.size)
    failure = ""
    pending = list(enumerate(commands))
    current: RobotCommand | None = None
    now = 0.0
    started = time.perf_counter()
    hand_every = round(HAND_PERIOD_S / PERIOD_S)
    while now < TASK_LIMIT_S:
        sent: list[RobotCommand] = []
        if current is None:
            if not pending:
                break
            index, current = pending.pop(0)
            sent = [current]
            if index == start_at:
                person.start(now)
        objects = backend.world_objects()
        if tally.steps % hand_every == 0:
            model.update(check.q())
            grippers = {arm: model.frame_pose(GRIPPER_FRAMES[arm]).translation for arm in ARMS}
            seen = _Observed(grippers, objects, person.palm)
            hand = Arrival(person.update(now, seen), now)
        state = Arrival(backend.joint_state(), now)
        output = control.step(now, state, objects, sent, hand)
        if output.command is None or output.failure is not None:
            failure = output.failure or output.bad_state or "no joint command"
            break
        commanded = np.array(output.command.velocities)
        running = f"{current.id} ({current.command})" if current is not None else "none"
        when = f"{running} at {now:.3f} s"
        check.tally(tally, control, commanded, velocity, objects, hand, now, when)
        velocity = commanded
        backend.command(output.command)
        backend.step(PERIOD_S)
        now += PERIOD_S
        tally.steps += 1
        for report in output.reports:
            if current is not None and report.id == current.id and report.status in FINAL_STATUSES:
                if report.status != "succeeded":
                    failure = f"{current.id} ({current.command}): {report.status}: {report.reason}"
                    pending = []
                current = None
        if failure:
            break
    else:
        failure = f"not done in {TASK_LIMIT_S:g} s of simulated time"
    wall = time.perf_counter() - started
    return {
        "task": task_name,
        "scenario": scenario_name,
        "person": scenario.description,
        "commands": len(commands),
        "steps": tally.steps,
        "ssm_violations": tally.ssm_violations,
        "min_separation_m": None if np.isinf(tally.min_separation_m) else tally.min_separation_m,
        "link_table_penetrations": tally.link_table_penetrations,
        "deepest_penetration_m": tally.deepest_penetration_m,
        "penetrating": sorted(tally.penetrating),
        "first_penetration_at": tally.first_penetration_at,
        "holding_steps": tally.holding_steps,
        "arm_arm_contacts": tally.arm_arm_contacts,
        "touching": sorted(tally.touching),
        "first_contact_at": tally.first_contact_at,
        "max_joint_acc_ratio": tally.max_joint_acc_ratio,
        "max_acc_joint": tally.max_acc_joint,
        "max_acc_at": tally.max_acc_at,
        "protective_stops": control.stats.protective_stops,
        "person_withdrew_s": person.withdrawn_at,
        "completed": not failure and current is None and not pending,
        "failure": failure,
        "sim_time_s": now,
        "wall_time_s": wall,
    }


class _Checks:
    """Per-step figures: the robot's approach to the person judged by the standard's
    separation distance, its spheres against the table and each other, held objects against
    the table, the joint accelerations."""

    def __init__(self, backend: Backend, joints: Sequence[str]) -> None:
        self.backend = backend
        table = backend.scene.table
        self.height = table.height
        self.low = np.array(table.centre) - np.array(table.half_size[:2])
        self.high = np.array(table.centre) + np.array(table.half_size[:2])
        self.objects = {item.name: item for item in backend.scene.objects}
        self.radii = np.array([sphere.radius for sphere in ROBOT_SPHERES])
        left = np.array([sphere.arm == "left" for sphere in ROBOT_SPHERES])
        self.pairs = np.outer(left, ~left)  # left sphere i, right sphere j
        self.joints = tuple(joints)
        self._index = [backend.joint_state().names.index(joint) for joint in joints]
        self.judge = SeparationTask(RobotModel(joints), ROBOT_SPHERES, DEFAULT_SEPARATION)
        self.fingertips = np.array([s.frame in GRIPPER_FRAMES.values() for s in ROBOT_SPHERES])
        self.tracker = PersonTracker()

    def q(self) -> np.ndarray:
        return np.array(self.backend.joint_state().positions)[self._index]

    def tally(
        self,
        tally: _Tally,
        control: ControlLoop,
        commanded: np.ndarray,
        before: np.ndarray,
        objects: WorldObjects,
        hand: Arrival[HumanHand] | None,
        now: float,
        when: str,
    ) -> None:
        """Adds this step's figures: ``commanded`` and ``before`` the joint velocities of this
        step and the one before [rad/s], ``hand`` the person's pose the step had, at ``now``
        [s]; ``when``: the command running, and the time."""
        if hand is not None:
            handing = control.controller.separation.handing
            self.judge.see(self.tracker.pose(hand.message), now - hand.arrived, handing)
            self.judge.rows(control.model, PERIOD_S)  # the model is at this step's configuration
            tally.ssm_violations += self.judge.violations(commanded) > 0
            tally.min_separation_m = min(tally.min_separation_m, float(self.judge.distances.min()))
        ratios = control.controller.acceleration.ratios(commanded, before, PERIOD_S)
        joint = int(np.argmax(ratios))
        if ratios[joint] > tally.max_joint_acc_ratio:
            tally.max_joint_acc_ratio = float(ratios[joint])
            tally.max_acc_joint = self.joints[joint]
            tally.max_acc_at = when
        model = control.model  # updated at this step's configuration by the step
        centres = np.array([model.frame_pose(sphere.frame).translation for sphere in ROBOT_SPHERES])
        depth = {
            sphere.frame: self.height - (centre[2] - (0.0 if fingertips else sphere.radius))
            for sphere, centre, fingertips in zip(
                ROBOT_SPHERES, centres, self.fingertips, strict=True
            )
            if self._over_table(centre[:2], sphere.radius)
        }
        holding = False
        for item in objects.objects:
            if item.held_by is not None:
                holding = True
                pose = Transform.from_pose((*item.position, *item.orientation))
                depth[item.name] = self.height - _lowest(self.objects[item.name], pose)
        tally.holding_steps += holding
        below = {name: d for name, d in depth.items() if d > PENETRATION_TOLERANCE_M}
        if below:
            tally.first_penetration_at = tally.first_penetration_at or when
            tally.link_table_penetrations += 1
            tally.penetrating |= below.keys()
            tally.deepest_penetration_m = max(tally.deepest_penetration_m, max(below.values()))
        gaps = np.linalg.norm(centres[:, None] - centres[None], axis=2)
        overlap = gaps < self.radii[:, None] + self.radii[None]
        left, right = np.nonzero(overlap & self.pairs)
        if left.size:
            tally.first_contact_at = tally.first_contact_at or when
            tally.arm_arm_contacts += 1
            tally.touching |= {
                f"{ROBOT_SPHERES[i].frame}/{ROBOT_SPHERES[j].frame}"
                for i, j in zip(left, right, strict=True)
            }

    def _over_table(self, xy: np.ndarray, radius: float) -> bool:
        return bool(np.all(xy > self.low - radius) and np.all(xy < self.high + radius))


def _lowest(item: SceneObject, pose: Transform) -> float:
    """Lowest world z of ``item``'s geoms at ``pose`` [m] (cylinders as capsules)."""
    lowest = np.inf
    for geom in item.geoms:
        frame = pose.compose(Transform.from_pose((*geom.position, *geom.orientation)))
        if geom.type == "box":
            for signs in itertools.product((-1.0, 1.0), repeat=3):
                lowest = min(lowest, float(frame.apply(np.array(signs) * np.array(geom.size))[2]))
        else:
            radius, half = geom.size[0], geom.size[1]
            for end in (-half, half):
                lowest = min(lowest, float(frame.apply(np.array([0.0, 0.0, end]))[2]) - radius)
    return lowest


def run_benchmark(
    tasks: Sequence[str] = TASKS,
    scenarios: Sequence[str] | None = None,
    max_commands: int | None = None,
) -> dict:
    """Every scenario on every task; per scenario and overall figures, with the targets."""
    names = list(SCENARIOS) if scenarios is None else list(scenarios)
    unknown = [name for name in names if name not in SCENARIOS]
    if unknown:
        raise ControllerError(f"scenario {unknown[0]!r}: expected one of {list(SCENARIOS)}")
    runs = [run_scenario(name, task, max_commands) for task in tasks for name in names]
    separations = [run["min_separation_m"] for run in runs if run["min_separation_m"] is not None]
    return {
        "backend": "kinematic",
        "period_s": PERIOD_S,
        "acceleration_limit_rad_s2": ACCELERATION_LIMIT,
        "stop_acceleration_limit_rad_s2": STOP_ACCELERATION_LIMIT,
        "targets": {
            "ssm_violations": 0,
            "link_table_penetrations": 0,
            "arm_arm_contacts": 0,
            "max_joint_acc_ratio": 1.0,
            "completed": True,
        },
        "scenarios": runs,
        "overall": {
            "ssm_violations": sum(run["ssm_violations"] for run in runs),
            "min_separation_m": min(separations) if separations else None,
            "link_table_penetrations": sum(run["link_table_penetrations"] for run in runs),
            "arm_arm_contacts": sum(run["arm_arm_contacts"] for run in runs),
            "max_joint_acc_ratio": max((run["max_joint_acc_ratio"] for run in runs), default=0.0),
            "completed": all(run["completed"] for run in runs),
            "sim_time_s": sum(run["sim_time_s"] for run in runs),
            "wall_time_s": sum(run["wall_time_s"] for run in runs),
        },
    }


def format_report(report: dict) -> str:
    """The report as a table, one row per scenario and the overall figures."""
    lines = [
        f"safety beside a person: {report['backend']} backend, {report['period_s'] * 1e3:g} ms"
        f" steps, joint acceleration over {report['acceleration_limit_rad_s2']:g} rad/s^2",
        f"{'task/scenario':<32} {'viol':>5} {'min sep m':>9} {'table':>6} {'arms':>6}"
        f" {'acc ratio':>9} {'done':>5} {'sim s':>6} {'wall s':>6}",
    ]
    rows = [(f"{run['task']}/{run['scenario']}", run) for run in report["scenarios"]]
    rows.append(("overall", report["overall"]))
    for name, run in rows:
        separation = run["min_separation_m"]
        shown = "-" if separation is None else f"{separation:.3f}"
        lines.append(
            f"{name:<32} {run['ssm_violations']:>5} {shown:>9}"
            f" {run['link_table_penetrations']:>6} {run['arm_arm_contacts']:>6}"
            f" {run['max_joint_acc_ratio']:>9.1f} {'yes' if run['completed'] else 'NO':>5}"
            f" {run['sim_time_s']:>6.1f} {run['wall_time_s']:>6.1f}"
        )
    for run in report["scenarios"]:
        if run["failure"]:
            lines.append(f"{run['task']}/{run['scenario']}: {run['failure']}")
        if run["penetrating"]:
            lines.append(
                f"{run['task']}/{run['scenario']}: below the table top:"
                f" {', '.join(run['penetrating'])}"
                f" (deepest {run['deepest_penetration_m'] * 1e3:.0f} mm),"
                f" first in {run['first_penetration_at']}"
            )
        if run["touching"]:
            lines.append(
                f"{run['task']}/{run['scenario']}: arm spheres overlapping:"
                f" {', '.join(run['touching'])}, first in {run['first_contact_at']}"
            )
    return "\n".join(lines)
