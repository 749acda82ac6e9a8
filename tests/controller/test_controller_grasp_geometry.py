"""Grasps follow the object's pose: a yawed object is grasped with the fingers closing along
its grasp axis (on the kinematic backend, whose touch test measures the object along the
fingers), and a grasp with both grippers takes two distinct grasp points."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from controller_support import Loop
from plant_support import ScriptedPlant

from tandem.controller import GRIPPER_DOWN, grasp_rotation
from tandem.messages import RobotCommand
from tandem.sim.scene import DEFAULT_SCENE

PLATE_AT_REST = "    pose: [0.70, -0.30, -0.195, 1, 0, 0, 0]"


def command(id: str, name: str, arm: str = "right", **fields: object) -> RobotCommand:
    return RobotCommand(id=id, command=name, arm=arm, **fields)  # type: ignore[arg-type]


def about_z(angle: float) -> np.ndarray:
    return pin.AngleAxis(angle, np.array([0.0, 0.0, 1.0])).toRotationMatrix()


def yawed_scene(tmp_path: Path, yaw: float) -> str:
    """The shipped work cell with the plate turned by ``yaw`` [rad] about the vertical."""
    text = DEFAULT_SCENE.read_text()
    assert text.count(PLATE_AT_REST) == 1
    turned = f"    pose: [0.70, -0.30, -0.195, {math.cos(yaw / 2)}, 0, 0, {math.sin(yaw / 2)}]"
    path = tmp_path / "workcell.yaml"
    path.write_text(text.replace(PLATE_AT_REST, turned))
    return str(path)


def angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(a.T @ b)))


def test_the_grasp_turn_follows_the_yaw_and_turns_the_wrist_least() -> None:
    for yaw in (0.0, 0.7, -1.2, math.pi - 0.2):
        rotation = grasp_rotation(about_z(yaw))
        assert rotation[:, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-12)  # approach down
        assert abs(rotation[:, 1] @ about_z(yaw)[:, 1]) == pytest.approx(1.0, abs=1e-12)
        assert angle(rotation, GRIPPER_DOWN) <= math.pi / 2 + 1e-9  # the nearer of the two
    # a gripper turned already: the turn nearest it, not the one nearest GRIPPER_DOWN
    turned = about_z(2.5) @ GRIPPER_DOWN
    assert angle(grasp_rotation(about_z(2.4), turned), turned) == pytest.approx(0.1)
    # an object lying on its side (its y axis vertical): its x axis turned by 90 degrees
    side = pin.AngleAxis(math.pi / 2, np.array([1.0, 0.0, 0.0])).toRotationMatrix()
    assert abs(grasp_rotation(about_z(0.5) @ side)[:, 0] @ about_z(0.5)[:, 0]) > 0.999


def test_a_yawed_plate_is_grasped_along_its_tabs_on_the_kinematic_backend(tmp_path) -> None:
    yaw = math.radians(40)
    loop = Loop(scene=yawed_scene(tmp_path, yaw))
    reports = loop.run(command("g", "grasp", object="plate"))
    assert [r.status for r in reports] == ["accepted", "running", "succeeded"], reports
    loop.model.update(loop.q())
    gripper = loop.model.frame_pose("right_gripper").rotation
    assert gripper[:, 2] @ np.array([0.0, 0.0, -1.0]) > 0.999  # approach down
    plate_y = about_z(yaw)[:, 1]
    assert abs(gripper[:, 1] @ plate_y) > 0.999  # fingers closing along the tabs' thin side
    held = {o.name: o.held_by for o in loop.backend.world_objects().objects}
    assert held["plate"] == "right_gripper"
    # lifting it: the plate comes along, as the backend's touch test took it
    up = loop.model.frame_pose("right_gripper")
    target = (*(up.translation + np.array([0.0, 0.0, 0.08])), *_wxyz(up.rotation))
    assert loop.run(command("up", "position", target=target))[-1].status == "succeeded"
    plate = {o.name: o for o in loop.backend.world_objects().objects}["plate"]
    assert plate.position[2] > -0.195 + 0.07


def _wxyz(rotation: np.ndarray) -> tuple[float, float, float, float]:
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return (float(w), float(x), float(y), float(z))


def test_a_grasp_with_both_takes_distinct_grasp_points() -> None:
    """The plate turned by 90 degrees, its tabs along x: both grippers are nearest the same
    tab (the one towards the robot), which each would have taken alone. (Carrying it out
    is another matter: the arms-apart task keeps the arms from lining up along x.)"""
    plant = ScriptedPlant()
    plant.objects["plate"] = pin.SE3(about_z(math.pi / 2), np.array([0.70, 0.0, -0.05]))
    pose = {o.name: o for o in plant.world().objects}["plate"]
    alone = {
        arm: plant.cell.grasp("plate", pose, plant.gripper(arm).translation).point
        for arm in ("left", "right")
    }
    assert alone["left"] == alone["right"]  # the rule of one gripper: the same tab
    plant.step([command("b", "grasp", "both", object="plate")])
    action = plant.commander.running["left"]
    targets = {arm: action.targets[arm].translation for arm in ("left", "right")}
    assert np.linalg.norm(targets["left"] - targets["right"]) == pytest.approx(0.26, abs=1e-9)
    for target in action.targets.values():  # each along the tabs' thin side (the plate's y)
        assert abs(target.rotation[:, 1] @ about_z(math.pi / 2)[:, 1]) == pytest.approx(1.0)
    points = {arm: plant.cell.grasp("plate", pose, targets[arm]).point for arm in targets}
    assert sorted(points.values()) == [0, 1]


def test_a_grasp_with_both_of_an_object_with_one_grasp_point_is_rejected() -> None:
    plant = ScriptedPlant()
    plant.place("screw", (0.75, -0.35, -0.10))
    reports = plant.run(command("b", "grasp", "both", object="screw"), limit_s=0.01)
    assert reports[-1].status == "failed"
    assert reports[-1].reason == (
        "rejected: object 'screw' has 1 grasp point(s): 2 grippers cannot grasp it at"
        " distinct points"
    )
