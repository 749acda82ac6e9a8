"""What a gripper holds never goes through the table: the held objects' rows, and the control
step on a scripted plant carrying a screwdriver down towards the table."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from plant_support import ScriptedPlant

from tandem.controller import HeldTableTask, RobotModel
from tandem.messages import Geom, RobotCommand
from tandem.shapes import lowest_point

GRASPED_AT = np.array([0.0, 0.0, -0.04])  # the screwdriver's handle grasp point, body frame


def driver_lowest(plant: ScriptedPlant) -> float:
    pose = plant.objects["screwdriver"]
    return min(
        lowest_point(geom, pose.rotation, pose.translation)[2]
        for geom in plant.cell.geoms["screwdriver"]
    )


def holding_the_driver(plant: ScriptedPlant) -> None:
    """The right gripper closed on the screwdriver's handle, whose end hangs 5 cm below."""
    at = plant.gripper("right").translation - GRASPED_AT
    plant.place("screwdriver", tuple(at.tolist()))
    plant.contact["right_gripper"] = True
    plant.closure["right_gripper"] = 0.4
    plant.step()
    assert plant.commander.held["right"] == "screwdriver"
    plant.carry("screwdriver", "right")


def lowered(plant: ScriptedPlant) -> list[float]:
    """Sends the right gripper to 3 cm above the table, where the handle would be 2 cm into
    it; the handle's lowest point at every step."""
    gripper = plant.gripper("right")
    target = gripper.translation.copy()
    target[2] = plant.cell.table_height + 0.03
    quaternion = pin.Quaternion(gripper.rotation).coeffs()  # x, y, z, w
    pose = (*target.tolist(), float(quaternion[3]), *map(float, quaternion[:3]))
    command = RobotCommand(id="down", command="position", arm="right", target=pose)
    lowest: list[float] = []

    def sense(plant: ScriptedPlant) -> None:
        lowest.append(driver_lowest(plant))

    plant.sense = sense
    plant.run(command, limit_s=4.0)
    return lowest


def test_a_held_object_stops_at_the_table_that_its_gripper_would_take_it_through() -> None:
    plant = ScriptedPlant()
    holding_the_driver(plant)
    lowest = lowered(plant)
    table = plant.cell.table_height
    assert min(lowest) >= table - 1e-3
    assert lowest[-1] < table + 0.005  # it came down to the table
    # the same command without the held object's rows takes the handle into the table
    unguarded = ScriptedPlant()
    unguarded.controller.held_table.geoms = {}
    holding_the_driver(unguarded)
    assert min(lowered(unguarded)) < table - 0.01


def test_a_held_rows_rate_is_the_lowest_points_vertical_speed() -> None:
    model = RobotModel()
    q = model.home()
    model.update(q)
    box = Geom(type="box", size=(0.1, 0.03, 0.02), position=(0.05, 0.0, -0.03))
    gripper = model.frame_pose("right_gripper")
    offset = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 0.5), np.array([0.02, 0.01, -0.05]))
    pose = gripper * offset
    below = lowest_point(box, pose.rotation, pose.translation)[2] - 0.01  # inside the band
    task = HeldTableTask({"part": (box,)}, table_height=below)

    def lowest_at(configuration: np.ndarray) -> float:
        model.update(configuration)
        pose = model.frame_pose("right_gripper") * offset
        return float(lowest_point(box, pose.rotation, pose.translation)[2])

    model.update(q)
    task.hold({"right_gripper": ("part", pose)})
    rows = task.rows(model, 0.002)
    assert rows.jacobian.shape == (1, model.size) and rows.activation[0] > 0.0
    velocity = np.random.default_rng(3).normal(size=model.size)
    h = 1e-6
    numeric = (lowest_at(q + h * velocity) - lowest_at(q - h * velocity)) / (2 * h)
    assert float(rows.jacobian[0] @ velocity) == pytest.approx(numeric, rel=1e-5, abs=1e-8)
    task.hold({})
    model.update(q)
    assert task.rows(model, 0.002).activation.max() == 0.0  # nothing held: no row
