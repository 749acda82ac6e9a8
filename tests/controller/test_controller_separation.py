"""Speed and separation monitoring on the scripted plant: the robot slows as the person's
hand comes near, stops approaching at the protective distance, goes on once the hand
leaves; a stale pose stops it; a handing arm's hand may approach, slowly."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest
from plant_support import PERIOD_S, ScriptedPlant, hand_at

from tandem.controller import (
    ACCELERATION_LIMIT,
    DEFAULT_SEPARATION,
    STOP_ACCELERATION_LIMIT,
    ControlTaskError,
    PersonTracker,
    RobotModel,
    SeparationLimits,
    SeparationTask,
    palm_position,
    power_force_limited_speed,
    protective_distance,
    se3_from_pose,
)
from tandem.messages import RobotCommand

TARGET = np.array([0.80, -0.13, 0.005])  # right/plate_centre
IN_THE_WAY = TARGET + np.array([0.13, 0.0, 0.0])  # a palm just beyond the gripper's target
AWAY = np.array([1.45, -0.13, 0.0])
SMOOTH = ACCELERATION_LIMIT
DEFAULT_SEPARATION_STOP = STOP_ACCELERATION_LIMIT


class Watch:
    """Each step, for the robot point nearest its protective distance: the separation beyond
    that distance [m], the distance itself (robot at rest) [m], how fast the point approaches
    the person [m/s]; the right gripper's speed [m/s]; and the steps that broke the rule."""

    def __init__(self, plant: ScriptedPlant) -> None:
        self.q = plant.q.copy()
        self.separations: list[float] = []
        self.approach: list[float] = []
        self.speed: list[float] = []  # the right gripper's [m/s]
        self.at = plant.gripper("right").translation.copy()
        self.minimum: list[float] = []
        self.violations = 0
        plant.sense = self

    def __call__(self, plant: ScriptedPlant) -> None:
        task = plant.controller.separation
        velocity = (plant.q - self.q) / PERIOD_S
        self.q = plant.q.copy()
        if task.distances.size:
            self.violations += task.violations(velocity)
            nearest = int(np.argmin(task.distances - task.minimum))
            self.separations.append(float(task.distances[nearest] - task.minimum[nearest]))
            self.minimum.append(float(task.minimum[nearest]))
            # NaN: the row could not bind (its allowed speed is above any the sphere reaches)
            self.approach.append(float(np.nan_to_num(task.approach_speeds(velocity)[nearest])))
            self.speed.append(float(np.linalg.norm(plant.gripper("right").translation - self.at)))
            self.speed[-1] /= PERIOD_S
        self.at = plant.gripper("right").translation.copy()


def position(id: str) -> RobotCommand:
    return RobotCommand(id=id, command="position", arm="right", pose="plate_centre")


def test_the_protective_distance_is_the_standards_sum() -> None:
    limits = SeparationLimits(
        human_speed=1.6,
        reaction_time=0.1,
        stopping_time=0.2,
        intrusion=0.05,
        sensing_uncertainty=0.02,
        robot_uncertainty=0.01,
    )
    # v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + C + Z_d + Z_r, the pose 0.05 s old
    expected = 1.6 * 0.35 + 0.25 * 0.15 + 0.25 * 0.1 + 0.08
    assert protective_distance(1.6, 0.25, 0.05, limits) == pytest.approx(expected)


@pytest.mark.parametrize("field", ["human_speed", "stopping_time", "intrusion"])
@pytest.mark.parametrize("value", [-0.1, math.nan, math.inf])
def test_unusable_separation_limits_are_named(field: str, value: float) -> None:
    with pytest.raises(ControlTaskError, match=field):
        DEFAULT_SEPARATION._replace(**{field: value}).check()


def test_the_person_speed_comes_from_consecutive_poses() -> None:
    tracker = PersonTracker()
    first = tracker.pose(hand_at(AWAY, stamp=1.0))
    assert first.palm_velocity is None  # one pose: no speed, the standard's 1.6 m/s then
    moved = tracker.pose(hand_at(AWAY - np.array([0.02, 0.0, 0.0]), stamp=1.02))
    assert moved.palm_velocity == pytest.approx([-1.0, 0.0, 0.0])
    late = tracker.pose(hand_at(AWAY, stamp=2.0))  # a gap: not measured
    assert late.palm_velocity is None


def test_the_robot_stops_at_the_distance_and_goes_on_when_the_hand_leaves() -> None:
    plant = ScriptedPlant()
    plant.show_hand(hand_at(IN_THE_WAY))
    watch = Watch(plant)
    plant.run(position("p"), limit_s=4.0)
    assert plant.final("p") is None  # held back: the target is inside the distance
    assert watch.violations == 0
    # never nearer than the distance (5 mm: one step), once the person's speed is measured
    # (on the first pose the standard's 1.6 m/s puts the robot, at rest, inside it)
    assert watch.separations[0] < 0.0 and min(watch.separations[1:]) > -0.005
    assert watch.separations[-1] < 0.01  # it came up to it
    assert max(watch.approach[-200:]) < 0.01  # and stands still towards the hand
    # it slowed on the way: the gripper fast while far, the approach slow near the distance
    far = [v for v, s in zip(watch.speed, watch.separations, strict=True) if s > 0.1]
    near = [a for a, s in zip(watch.approach, watch.separations, strict=True) if 0.002 < s < 0.01]
    assert far and near and max(near) < 0.5 * max(far)
    plant.show_hand(hand_at(AWAY))
    plant.run_for(6.0, until="p")
    report = plant.final("p")
    assert report is not None and report.status == "succeeded", plant.reports
    assert watch.violations == 0


def test_a_hand_coming_fast_raises_the_distance_the_robot_keeps() -> None:
    plant = ScriptedPlant()
    plant.show_hand(hand_at(AWAY))
    watch = Watch(plant)
    speed = 0.5  # [m/s] towards the robot, from AWAY to IN_THE_WAY

    def approach(plant: ScriptedPlant) -> None:
        watch(plant)
        palm = AWAY + (IN_THE_WAY - AWAY) * min(speed * plant.now / 0.52, 1.0)
        plant.show_hand(hand_at(palm, stamp=plant.now))

    plant.sense = approach
    plant.run(position("p"), limit_s=3.0)
    assert watch.violations == 0
    # while the hand came, the distance held for it was that of its measured speed
    limits = DEFAULT_SEPARATION
    coming = (speed + limits.human_speed_margin) * (
        limits.reaction_time + limits.stopping_time
    ) + limits.distance_terms
    assert max(watch.minimum[1:]) == pytest.approx(coming, abs=0.01)
    assert watch.minimum[-1] == pytest.approx(
        limits.human_speed_margin * (limits.reaction_time + limits.stopping_time)
        + limits.distance_terms,
        abs=0.01,
    )


def test_a_stale_pose_is_a_protective_stop_until_a_fresh_one() -> None:
    plant = ScriptedPlant()
    plant.show_hand(hand_at(AWAY))
    plant.run(position("p"), limit_s=0.5)
    moving = np.abs(plant.controller.velocity).max()
    assert moving > 0.1
    plant.show_hand(None)  # the tracker stops: the pose goes stale
    velocities = [plant.controller.velocity.copy()]
    for _ in range(round(0.3 / PERIOD_S)):
        plant.step()
        velocities.append(plant.controller.velocity.copy())
    # braking as a stop: faster than the smooth limit, within the stop deceleration
    deceleration = np.abs(np.diff(velocities, axis=0)).max() / PERIOD_S
    assert SMOOTH < deceleration <= DEFAULT_SEPARATION_STOP * (1 + 1e-9)
    stopped = plant.q.copy()
    plant.run_for(0.5)
    assert np.array_equal(plant.q, stopped)  # it braked to rest
    assert np.all(plant.controller.velocity == 0.0)
    assert plant.controller.halted.startswith("protective stop: the person's pose is")
    assert plant.control.stats.protective_stops > 0
    plant.show_hand(hand_at(AWAY))
    plant.run_for(6.0, until="p")
    report = plant.final("p")
    assert report is not None and report.status == "succeeded", plant.reports
    assert plant.controller.halted == ""


def test_without_any_person_the_cell_is_fenced_unless_a_person_is_required() -> None:
    fenced = ScriptedPlant()
    fenced.run(position("p"), limit_s=6.0)
    report = fenced.final("p")
    assert report is not None and report.status == "succeeded"
    required = ScriptedPlant(require_person=True)
    required.run(position("p"), limit_s=0.5)
    assert np.array_equal(required.q, required.model.home())
    assert required.controller.halted == "protective stop: no pose of the person yet"


def test_the_palm_is_along_the_wrist_frames_x_axis() -> None:
    rng = np.random.default_rng(1)
    for _ in range(100):
        quaternion = rng.normal(size=4)
        quaternion *= rng.uniform(0.6, 1.4) / np.linalg.norm(quaternion)  # not quite unit
        wrist = (*rng.normal(size=3), *quaternion)
        hand = msgspec.structs.replace(hand_at(AWAY), wrist=tuple(float(v) for v in wrist))
        expected = se3_from_pose(wrist).act(np.array([hand.palm_offset, 0.0, 0.0]))
        np.testing.assert_allclose(palm_position(hand), expected, atol=1e-12)


def test_without_measured_speed_the_standards_speed_holds_always() -> None:
    model = RobotModel()
    model.update(model.home())
    tracker = PersonTracker()
    tracker.pose(hand_at(AWAY, stamp=1.0))
    still = tracker.pose(hand_at(AWAY, stamp=1.02))  # measured: at rest
    limits = DEFAULT_SEPARATION
    for measured, speed in ((True, limits.human_speed_margin), (False, limits.human_speed)):
        task = SeparationTask(model, limits=limits._replace(measured_speed=measured))
        task.see(still)
        task.rows(model, PERIOD_S)
        expected = speed * (limits.reaction_time + limits.stopping_time) + limits.distance_terms
        np.testing.assert_allclose(task.minimum, expected)


def test_only_the_arm_the_separation_limits_may_brake_as_a_stop() -> None:
    model = RobotModel()
    model.update(model.home())
    task = SeparationTask(model)
    task.rows(model, PERIOD_S)
    assert task.braking() is None  # no person
    gripper = model.frame_pose("right_gripper").translation
    tracker = PersonTracker()
    tracker.pose(hand_at(gripper + np.array([0.2, 0.0, 0.0]), stamp=1.0))
    task.see(tracker.pose(hand_at(gripper + np.array([0.2, 0.0, 0.0]), stamp=1.02)))
    task.rows(model, PERIOD_S)
    braking = task.braking()
    assert braking is not None
    assert np.flatnonzero(braking).tolist() == model.arm_indices("right").tolist()
    task.see(tracker.pose(hand_at(AWAY + np.array([2.0, 0.0, 0.0]), stamp=1.04)))
    task.rows(model, PERIOD_S)
    assert task.braking() is None  # far from both arms


def sudden_hand(stop_limit: float) -> tuple[int, float]:
    """A hand at rest that, once the right gripper moves fast towards its target, comes at
    it at 1.5 m/s from one pose to the next (up to 15 cm from it); with the controller's
    stop deceleration set to ``stop_limit`` [rad/s^2]: the steps the approach was over the
    protective distance's allowance, and the right arm's largest deceleration [rad/s^2]."""
    plant = ScriptedPlant()
    plant.controller.acceleration.stop_limit = stop_limit
    plant.show_hand(hand_at(AWAY))
    watch = Watch(plant)
    palm = AWAY.copy()
    over: list[int] = []
    velocities: list[np.ndarray] = []
    started: list[float] = []

    def sense(plant: ScriptedPlant) -> None:
        nonlocal palm
        before = watch.violations
        watch(plant)
        over.append(watch.violations > before)
        velocities.append(plant.controller.velocity.copy())
        if not started and watch.speed and watch.speed[-1] > 0.15:
            started.append(plant.now)
        if started:
            offset = plant.gripper("right").translation - palm
            palm = palm + offset / np.linalg.norm(offset) * min(
                1.5 * PERIOD_S, max(np.linalg.norm(offset) - 0.15, 0.0)
            )
        plant.show_hand(hand_at(palm, stamp=plant.now))

    plant.sense = sense
    plant.run(position("p"), limit_s=2.0)
    assert started, "the gripper never moved fast"
    right = plant.model.arm_indices("right")
    steps = np.diff(np.array(velocities)[:, right], axis=0) / PERIOD_S
    slowing = np.abs(np.array(velocities)[1:, right]) < np.abs(np.array(velocities)[:-1, right])
    return sum(over), float(np.max(np.abs(steps) * slowing))


def test_a_hand_that_comes_suddenly_makes_the_arm_brake_as_a_stop() -> None:
    braking, deceleration = sudden_hand(DEFAULT_SEPARATION_STOP)
    smooth, smooth_deceleration = sudden_hand(SMOOTH)
    # braking at the smooth limit, the arm is over the allowance of the person's new speed
    # for some steps; braking as a stop, for none (a pose every step, as this plant sends)
    assert braking == 0 < smooth
    assert SMOOTH * 1.5 < deceleration <= DEFAULT_SEPARATION_STOP * (1 + 1e-6)
    assert smooth_deceleration <= SMOOTH * (1 + 1e-6)


def test_with_power_and_force_limiting_the_robot_meets_the_hand_slowly() -> None:
    plant = ScriptedPlant()
    contact = 0.05  # [m/s]
    plant.controller.separation.limits = DEFAULT_SEPARATION._replace(contact_speed=contact)
    plant.show_hand(hand_at(IN_THE_WAY))
    watch = Watch(plant)
    plant.run(position("p"), limit_s=6.0)
    inside = [a for a, s in zip(watch.approach, watch.separations, strict=True) if s < 0.0]
    assert inside and max(inside) <= contact + 1e-6  # inside the distance: no faster
    assert max(inside) > 0.5 * contact  # but on it goes, towards the hand
    # nearer than separation monitoring alone lets it come (the test above: ~0)
    assert min(watch.separations[1:]) < -0.02
    assert watch.violations == 0  # judged with its own limits: it kept to the contact speed


def test_the_power_and_force_limited_speed_is_the_energy_the_region_takes() -> None:
    # 140 N on a region of 75 N/mm and 0.6 kg, from 2 kg of robot: mu = 0.4615 kg
    speed = power_force_limited_speed(140.0, 75_000.0, 0.6, 2.0)
    reduced = 1 / (1 / 0.6 + 1 / 2.0)
    assert 0.5 * reduced * speed**2 == pytest.approx(140.0**2 / (2 * 75_000.0))
    with pytest.raises(ControlTaskError, match="stiffness"):
        power_force_limited_speed(140.0, 0.0, 0.6, 2.0)
