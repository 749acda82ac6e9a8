"""The Foxglove channels derived from bus messages, without a cell: Baxter's links by
Pinocchio, the objects and the person's wrist as frames, events as log entries."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from tandem.baxter import ARM_JOINTS, package_dir, urdf_path
from tandem.controller.model import RobotModel
from tandem.mcaplog.channels import published_topics
from tandem.mcaplog.foxglove import LOG, SCENE, TRANSFORMS, FoxgloveChannels
from tandem.mcaplog.robotscene import COLLADA, ROBOT
from tandem.messages import (
    Gesture,
    HumanHand,
    JointState,
    ObjectPose,
    PlannerState,
    RobotCommand,
    WorldObjects,
)
from tandem.sim.kinematics import ARM_JOINT_NAMES

JOINTS = ARM_JOINTS["left"] + ARM_JOINTS["right"]
MS = 1_000_000


def state(stamp: float, q: np.ndarray) -> JointState:
    return JointState(
        stamp=stamp, names=JOINTS, positions=tuple(q), velocities=(0.0,) * len(JOINTS)
    )


def planner(mode: str, reason: str = "") -> PlannerState:
    return PlannerState(
        task="screwing", seq=0, solved=False, mode=mode, remaining_cost=1.0, plan=(), next=(),
        hypotheses=1, nodes={}, hyperarcs={}, reason=reason,
    )  # fmt: skip


def frames(data: bytes) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Child frame -> (translation, quaternion x y z w), all in ``world``."""
    message = FrameTransforms.FromString(data)
    assert {t.parent_frame_id for t in message.transforms} == {"world"}
    return {
        t.child_frame_id: (
            np.array([t.translation.x, t.translation.y, t.translation.z]),
            np.array([t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w]),
        )
        for t in message.transforms
    }


def test_baxter_links_are_where_the_controller_model_puts_them() -> None:
    channels = FoxgloveChannels()
    q = np.random.default_rng(3).uniform(-0.8, 0.8, len(JOINTS))
    derived, robot = channels.derive(state(1.0, q), 1000 * MS)
    assert robot == channels.robot and robot.topic == ROBOT  # with the first state only
    assert derived.topic == TRANSFORMS and derived.schema == "foxglove.FrameTransforms"
    links = frames(derived.data)
    assert len(links) == 57 and "left_gripper" in links and "pedestal" in links
    model = RobotModel()
    model.update(q)
    for arm in ("left", "right"):
        pose = model.frame_pose(f"{arm}_gripper")
        translation, quaternion = links[f"{arm}_gripper"]
        assert np.allclose(translation, pose.translation, atol=1e-12)
        assert np.allclose(pin.Quaternion(pose.rotation).coeffs(), quaternion, atol=1e-12)
    # at most 50 a second of log time: the next within 20 ms gives nothing
    assert channels.derive(state(1.004, q), 1004 * MS) == []
    assert len(channels.derive(state(1.02, q), 1020 * MS)) == 1


def test_objects_and_the_wrist_are_frames() -> None:
    channels = FoxgloveChannels()
    plate = ObjectPose(name="plate", position=(0.6, -0.3, 0.8), orientation=(1.0, 0.0, 0.0, 0.0))
    [objects] = channels.derive(WorldObjects(stamp=2.0, objects=(plate,)), 5 * MS)
    translation, quaternion = frames(objects.data)["plate"]
    assert np.allclose(translation, plate.position) and np.allclose(quaternion, [0, 0, 0, 1])
    hand = HumanHand(
        stamp=2.0, person="person-17", wrist=(0.5, 0.1, 1.0, 0.0, 1.0, 0.0, 0.0),
        elbow=(0.3, 0.1, 1.0), palm_offset=0.08, hand_radius=0.05, forearm_radius=0.04,
        grip="open",
    )  # fmt: skip
    wrist, scene = channels.derive(hand, 6 * MS)
    translation, quaternion = frames(wrist.data)["person-17/wrist"]
    assert np.allclose(translation, [0.5, 0.1, 1.0]) and np.allclose(quaternion, [1, 0, 0, 0])
    # the wrist turned half a turn about x: its x axis, towards the fingers, is still world x
    assert scene.topic == SCENE and scene.schema == "foxglove.SceneUpdate"
    [entity] = SceneUpdate.FromString(scene.data).entities
    assert (entity.id, entity.frame_id) == ("person-17/hand", "world")
    palm, wrist_end, elbow = entity.spheres
    assert np.allclose([palm.pose.position.x, palm.pose.position.y], [0.58, 0.1])
    assert np.isclose(palm.size.x, 0.10) and np.isclose(elbow.size.x, 0.08)
    assert np.isclose(elbow.pose.position.x, 0.3) and np.isclose(wrist_end.pose.position.x, 0.5)
    [forearm] = entity.cylinders
    assert np.isclose(forearm.size.z, 0.2) and np.isclose(forearm.pose.position.x, 0.4)
    axis = pin.Quaternion(
        forearm.pose.orientation.w, forearm.pose.orientation.x,
        forearm.pose.orientation.y, forearm.pose.orientation.z,
    ).toRotationMatrix()[:, 2]  # fmt: skip
    assert np.allclose(axis, [1.0, 0.0, 0.0])  # along the forearm, elbow to wrist


def test_gestures_modes_and_commands_are_log_entries() -> None:
    channels = FoxgloveChannels()
    gesture = Gesture(label="pick_up", confidence=0.9, t_start=1.0, t_end=2.0, wearer="p", seq=1)
    command = RobotCommand(id="r-1", command="grasp", arm="left", object="plate")
    derived = [
        *channels.derive(gesture, 10 * MS),
        *channels.derive(planner("normal"), 11 * MS),  # no change: nothing
        *channels.derive(planner("null", "screwing fits nothing"), 12 * MS),
        *channels.derive(planner("null", "screwing fits nothing"), 13 * MS),
        *channels.derive(command, 14 * MS),
    ]  # fmt: skip
    assert {d.topic for d in derived} == {LOG}
    entries = [Log.FromString(d.data) for d in derived]
    assert [(e.name, e.level, e.message) for e in entries] == [
        ("har", Log.INFO, "gesture pick_up (0.90) by p"),
        ("planner", Log.WARNING, "mode null: screwing fits nothing"),
        ("planner", Log.INFO, "grasp left plate"),
    ]
    assert [e.timestamp.ToNanoseconds() for e in entries] == [10 * MS, 12 * MS, 14 * MS]


def test_baxter_meshes_are_embedded_where_pinocchio_puts_them() -> None:
    """Every visual geometry of the URDF, in its link's frame: composed with the link's pose
    of ``foxglove/transforms``, where Pinocchio's visual model puts it; the meshes' bytes are
    their files'."""
    channels = FoxgloveChannels()
    q = np.random.default_rng(5).uniform(-0.8, 0.8, len(JOINTS))
    transforms, robot = channels.derive(state(1.0, q), 1000 * MS)
    assert robot.schema == "foxglove.SceneUpdate"
    links = frames(transforms.data)
    scene = SceneUpdate.FromString(robot.data)
    model = pin.buildModelFromUrdf(str(urdf_path()))
    visual = pin.buildGeomFromUrdf(
        model, str(urdf_path()), pin.GeometryType.VISUAL, package_dirs=[str(package_dir())]
    )
    configuration = pin.neutral(model)
    for name, value in zip(JOINTS, q, strict=True):
        configuration[model.joints[model.getJointId(name)].idx_q] = value
    data, placements = model.createData(), visual.createData()
    pin.updateGeometryPlacements(model, data, visual, placements, configuration)
    entities = {entity.id: entity for entity in scene.entities}
    meshes = 0
    for index, geometry in enumerate(visual.geometryObjects):
        link = model.frames[geometry.parentFrame].name
        entity = entities[f"baxter/{link}"]
        assert entity.frame_id == link and entity.frame_locked
        translation, quaternion = links[link]
        world_link = pin.SE3(pin.Quaternion(quaternion).toRotationMatrix(), translation)
        if Path(geometry.meshPath).is_file():
            mesh = Path(geometry.meshPath).read_bytes()
            candidates = [m for m in entity.models if m.data == mesh]
            assert candidates and {m.media_type for m in candidates} == {COLLADA}, link
            meshes += 1
        else:
            candidates = [*entity.cubes, *entity.cylinders, *entity.spheres]
        expected = placements.oMg[index].homogeneous
        assert any(
            np.allclose((world_link * in_link(c.pose)).homogeneous, expected, atol=1e-9)
            for c in candidates
        ), link
    assert meshes == 28 and len(scene.entities) == 38


def in_link(pose: object) -> pin.SE3:
    """A primitive's pose (a ``foxglove.Pose``) as a placement."""
    o, p = pose.orientation, pose.position  # type: ignore[attr-defined]
    return pin.SE3(pin.Quaternion(o.w, o.x, o.y, o.z).toRotationMatrix(), np.array([p.x, p.y, p.z]))


def test_the_layout_shows_channels_that_exist() -> None:
    """docs/foxglove-layout.json names only channels a recording (and the live bridge) has,
    and its joint plots label each position by the joint the backends put there."""
    layout = json.loads((Path(__file__).parents[2] / "docs" / "foxglove-layout.json").read_text())
    panels = layout["configById"]
    derived = {TRANSFORMS, SCENE, LOG, ROBOT}
    keys = {topic.key for topic in published_topics()}
    named = set(panels["3D!cell"]["topics"])
    named.add(panels["RawMessages!planner"]["topicPath"])
    named.add(panels["RosOut!events"]["topicToRender"])
    for plot in ("Plot!left", "Plot!right"):
        for path in panels[plot]["paths"]:
            topic, _, field = path["value"].partition(".")
            named.add(topic)
            index = int(field.removeprefix("positions[").removesuffix("]"))
            assert ARM_JOINT_NAMES[index] == path["label"]
    assert named <= keys | derived and {ROBOT, SCENE, LOG, "planner/state"} <= named
    # every panel is placed
    placed = json.dumps(layout["layout"])
    assert all(f'"{panel}"' in placed for panel in panels)
