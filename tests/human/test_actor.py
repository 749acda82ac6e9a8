"""The person at work in the offline stand-in cell: reaches its targets, grasps within the
hand's reach, seats the screw, drives it, returns the driver, hands over both ways."""

from __future__ import annotations

import numpy as np
import pytest

from tandem.har import Recogniser, load_models, stream_recording
from tandem.har.modelfile import DEFAULT_MODELS
from tandem.human import DEMO_PERSON, HAND, Actor, Primitive, draw_person
from tandem.human.generation import (
    SCREWING_SEATS,
    TIP,
    record_session,
    screwing_cell,
    wearable_recording,
)
from tandem.human.imu import WristImu
from tandem.human.motionfile import find_motions, load_motions
from tandem.human.offline import OfflineCell
from tandem.messages import ObjectPose
from tandem.planner import find_task, load_task
from tandem.sim.scene import load_scene

PERIOD = 0.02


def run(actor: Actor, cell: OfflineCell, plan, until_s: float = 90.0) -> list[dict]:
    """Performs ``plan`` [(action, primitives)] one after the other; returns, per step, what
    the grip, the palm and the objects were."""
    view = actor.view
    steps, now, log = list(plan), actor.now, []
    until_s += now
    while now < until_s and (steps or actor.busy):
        if not actor.busy and steps:
            actor.perform(*steps.pop(0))
        actor.step(now)
        cell.update(actor, now, PERIOD)
        view.on_objects(cell.message())
        sample = actor.sample(np.array([now]))
        log.append({"t": now, "grip": sample.grip[0], "palm": sample.palm[0].copy()})
        now += PERIOD
    return log


@pytest.fixture
def cell() -> OfflineCell:
    return screwing_cell(np.random.default_rng(4))


def test_the_screw_goes_into_the_hole_and_the_driver_back_where_it_was(cell: OfflineCell) -> None:
    driver_home = np.array(cell.objects["screwdriver"].position)
    actor = Actor(draw_person(1007), cell.view(), seed=2, start=0.0)
    plan = [
        ("PickUp", (Primitive("take", "screw"),)),
        ("PutDown", (Primitive("place", "screw", seat="plate_hole"),)),
        ("PickUp", (Primitive("take", "screwdriver"),)),
        ("Screwing", (Primitive("drive", "plate_hole", tool="screwdriver", tip=TIP, strokes=5),)),
        ("PutDown", (Primitive("return", "screwdriver"),)),
    ]
    log = run(actor, cell, plan)
    screw = cell.objects["screw"]
    hole = actor.view.seat("plate_hole")[0]
    assert screw.attached_to == "plate" and screw.held_by is None
    assert np.linalg.norm(np.asarray(screw.position) - hole) < 0.01
    assert screw.driven > 0.1  # the driver's turns, projected on the hole's axis
    driver = cell.objects["screwdriver"]
    assert driver.held_by is None and np.allclose(driver.position, driver_home)
    assert [p.kind for p in actor.performed] == ["take", "place", "take", "drive", "return"]
    assert [p.gesture for p in actor.performed] == [
        "pick_up",
        "put_down",
        "pick_up",
        "screwing",
        "put_down",
    ]
    # the grip closes only with the palm within the hand's reach of what it takes
    closings = [i for i in range(1, len(log)) if log[i]["grip"] != log[i - 1]["grip"]]
    assert len(closings) == 4  # close on the screw, open, close on the driver, open
    starts = {"screw": None, "screwdriver": driver_home}
    first_close = log[closings[0]]
    assert first_close["grip"] == "closed"
    assert np.linalg.norm(first_close["palm"] - cell.home["screw"].position) < 0.05
    assert np.linalg.norm(log[closings[2]]["palm"] - starts["screwdriver"]) < 0.05


def test_a_person_who_cannot_get_hold_moves_on(cell: OfflineCell) -> None:
    actor = Actor(draw_person(3), cell.view(), seed=0, start=0.0)
    cell.objects["screw"] = cell.objects["screw"].__class__(
        name="screw", position=(2.5, 0.0, -0.2), orientation=(1.0, 0.0, 0.0, 0.0)
    )  # out of anyone's reach: the hand closes on nothing
    run(actor, cell, [("PickUp", (Primitive("take", "screw"),))], until_s=20.0)
    assert not actor.busy and actor.held is None
    assert cell.objects["screw"].held_by is None


def test_a_handover_both_ways(cell: OfflineCell) -> None:
    actor = Actor(draw_person(11), cell.view(), seed=1, start=0.0)
    offered = actor.shoulder + np.array([-0.4, -0.1 * actor.body.side, -0.15])
    cell.offer("screwdriver", offered, release_after_s=0.5)
    run(actor, cell, [("Receive", (Primitive("receive", "screwdriver"),))], until_s=30.0)
    assert cell.objects["screwdriver"].held_by == HAND and actor.held == "screwdriver"
    cell.accept("screwdriver", take_after_s=0.5)
    run(actor, cell, [("Give", (Primitive("give", "screwdriver"),))], until_s=30.0)
    assert cell.objects["screwdriver"].held_by == "left_gripper" and actor.held is None
    assert [p.gesture for p in actor.performed] == [None, None]


def test_an_object_is_handed_to_the_waiting_gripper_as_it_lay(cell: OfflineCell) -> None:
    """Handing an object to the robot, the person brings its grasp point to the middle pose
    (where the gripper waits), turned as it lay on the table, so that a gripper coming from
    above takes it as it would from the table."""
    actor = Actor(draw_person(11), cell.view(), seed=1, start=0.0)
    middle = actor.shoulder + np.array([-0.45, -0.05 * actor.body.side, -0.12])
    actor.view.handover_points = (middle,)
    actor.view.grasp_points = {"screwdriver": ((0.0, 0.0, 0.02),)}
    run(actor, cell, [("PickUp", (Primitive("take", "screwdriver"),))], until_s=30.0)
    assert actor.held == "screwdriver"
    cell.accept("screwdriver", take_after_s=60.0)  # the gripper waits: the pose can be seen
    run(actor, cell, [("Give", (Primitive("give", "screwdriver"),))], until_s=8.0)
    (grasp,) = actor.view.grasp_points_of("screwdriver")
    assert np.linalg.norm(grasp - middle) < 0.02, (grasp, middle)
    first_up = actor.view.first_rotation("screwdriver")[2]  # the world's z, in the object
    up = actor.view.rotation("screwdriver") @ first_up
    assert np.degrees(np.arccos(up[2])) < 8.0, up


def test_idling_fidgets_and_the_same_seed_gives_the_same_session() -> None:
    first = record_session(12, "idle", 3, duration_s=30.0, nontask_per_min=6.0)
    again = record_session(12, "idle", 3, duration_s=30.0, nontask_per_min=6.0)
    other = record_session(12, "idle", 4, duration_s=30.0, nontask_per_min=6.0)
    assert np.array_equal(first.recording.acceleration, again.recording.acceleration)
    assert not np.array_equal(first.recording.acceleration, other.recording.acceleration)
    assert first.spans == []  # idling performs nothing
    spread = np.ptp(first.recording.acceleration, axis=0)
    assert spread.max() > 1.0  # it moves (fidgets, scratches, reaches elsewhere)
    assert len(SCREWING_SEATS) == 1


def test_a_person_connects_a_table_leg_alone_and_har_sees_each_gesture() -> None:
    """The table task's h5_human as its motion file has it, in an offline copy of the table
    cell (the tabletop in its assembly pose): the person takes leg 1, sets it in its slot and
    turns it in by hand from above, fully; the shipped HAR models see a pick-up, a put-down
    (setting the leg in) and one screwing."""
    scene = load_scene("table")
    assembled = next(seat for seat in scene.seats if seat.name == "tabletop_assembly")
    objects = [
        ObjectPose(name=item.name, position=item.pose[:3], orientation=item.pose[3:])
        for item in scene.movable
        if item.name != "tabletop"
    ]
    objects.append(
        ObjectPose(name="tabletop", position=assembled.pose[:3], orientation=assembled.pose[3:])
    )
    cell = OfflineCell(
        objects,
        scene.seats,
        scene.table.height,
        grasp_points={item.name: item.grasp_points for item in scene.movable},
    )
    table = load_task(find_task("table"))
    motions = load_motions(find_motions(table), table)
    person = draw_person(DEMO_PERSON)
    actor = Actor(person, cell.view(), seed=0, start=0.0)
    plan = [(name, motions.motion(name, "h5_human")) for name in ("PickUpLeg1", "ScrewLeg1")]
    for now in np.arange(0.0, 1.5, PERIOD):  # idle first: HAR's windows fill
        actor.step(float(now))
        cell.update(actor, float(now), PERIOD)
        actor.view.on_objects(cell.message())
    run(actor, cell, plan)
    leg = cell.objects["leg1"]
    assert leg.attached_to == "tabletop" and leg.held_by is None
    assert leg.driven == 1.0
    assert [p.kind for p in actor.performed] == ["take", "place", "drive"]
    steps = int(actor.now / PERIOD)
    recording = wearable_recording(actor, WristImu(person.sensor, 0), steps, 0, "test")
    recogniser = Recogniser(load_models(DEFAULT_MODELS), wrist=person.body.handedness)
    events, _ = stream_recording(recogniser, recording)
    assert [event.label for event in events] == ["pick_up", "put_down", "screwing"], events
