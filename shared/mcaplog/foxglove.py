"""Channels for Foxglove, derived from bus messages as they are recorded, in Foxglove's
well-known schemas (protobuf, from ``foxglove-schemas-protobuf``):

- ``foxglove/transforms`` (``foxglove.FrameTransforms``): the pose in ``world`` of every link
  of Baxter, by Pinocchio's forward kinematics of the joint states (at most
  :data:`TRANSFORM_RATE_HZ`), of every object of ``world/objects`` (a frame named after it)
  and of the person's wrist of ``world/human_hand`` (``<person>/wrist``);
- ``foxglove/scene`` (``foxglove.SceneUpdate``): the person's hand, a sphere, and forearm, a
  capsule (a cylinder and two spheres), from ``world/human_hand``;
- ``foxglove/robot`` (``foxglove.SceneUpdate``): Baxter's links with their meshes embedded
  (:mod:`tandem.mcaplog.robotscene`), once, with the first joint state;
- ``foxglove/log`` (``foxglove.Log``): each gesture, each mode change of the planner and each
  robot command, as a log entry.

A library: the times are the recorder's log times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf.descriptor import Descriptor, FileDescriptor
from google.protobuf.descriptor_pb2 import FileDescriptorSet

from tandem.kinematics import BaxterLinks
from tandem.mcaplog.robotscene import ROBOT, robot_scene
from tandem.messages import (
    Gesture,
    HumanHand,
    JointState,
    PlannerState,
    RobotCommand,
    WorldObjects,
)
from tandem.schema import Message

TRANSFORMS = "foxglove/transforms"
SCENE = "foxglove/scene"
HAND_COLOUR = (0.95, 0.65, 0.45, 0.8)
"""Red, green, blue, alpha of the person's hand and forearm in the 3D panel."""
Z_AXIS = np.array((0.0, 0.0, 1.0))
LOG = "foxglove/log"
WORLD = "world"
ENCODING = "protobuf"
TRANSFORM_RATE_HZ = 50.0
"""Joint states are 250 a second; Foxglove's 3D panel needs no more than this."""
UNSTABLE_MODES = ("null", "stuck")


@dataclass(frozen=True)
class DerivedMessage:
    """A message of a Foxglove channel: its topic, schema name and protobuf payload."""

    topic: str
    schema: str
    data: bytes


def descriptor_set(descriptor: Descriptor) -> bytes:
    """The ``FileDescriptorSet`` of a protobuf message type and what it imports: the schema
    data Foxglove expects for protobuf channels."""
    files = FileDescriptorSet()
    seen: set[str] = set()

    def add(file: FileDescriptor) -> None:
        if file.name in seen:
            return
        seen.add(file.name)
        for dependency in file.dependencies:
            add(dependency)
        file.CopyToProto(files.file.add())

    add(descriptor.file)
    return files.SerializeToString()


SCHEMAS = {
    descriptor.full_name: descriptor_set(descriptor)
    for descriptor in (FrameTransforms.DESCRIPTOR, SceneUpdate.DESCRIPTOR, Log.DESCRIPTOR)
}
"""Schema name -> schema data."""


class FoxgloveChannels:
    """Turns recorded bus messages into Foxglove messages."""

    def __init__(self) -> None:
        self.baxter = BaxterLinks()
        self.robot = DerivedMessage(ROBOT, SceneUpdate.DESCRIPTOR.full_name, robot_scene())
        """Baxter's links with their meshes (``foxglove/robot``), built now: 2 s."""
        self._last_transforms_ns: int | None = None
        self._robot_sent = False
        self._mode = "normal"

    def derive(self, message: Message, log_time_ns: int) -> list[DerivedMessage]:
        """The Foxglove messages one bus message gives (often none); the first joint state
        gives Baxter's links with their meshes too."""
        if isinstance(message, JointState):
            period_ns = 1e9 / TRANSFORM_RATE_HZ
            last = self._last_transforms_ns
            if last is not None and log_time_ns - last < period_ns:
                return []
            self._last_transforms_ns = log_time_ns
            poses = [
                (name, pose.translation, pin.Quaternion(pose.rotation))
                for name, pose in self.baxter.poses(message)
            ]
            transforms = self._transforms(poses, log_time_ns)
            if self._robot_sent:
                return [transforms]
            self._robot_sent = True
            return [transforms, self.robot]
        if isinstance(message, WorldObjects):
            objects = [
                (o.name, np.array(o.position), pin.Quaternion(*o.orientation))
                for o in message.objects
            ]
            return [self._transforms(objects, log_time_ns)]
        if isinstance(message, HumanHand):
            x, y, z, qw, qx, qy, qz = message.wrist
            wrist = (f"{message.person}/wrist", np.array((x, y, z)), pin.Quaternion(qw, qx, qy, qz))
            return [self._transforms([wrist], log_time_ns), _hand_scene(message, log_time_ns)]
        if isinstance(message, Gesture):
            text = f"gesture {message.label} ({message.confidence:.2f}) by {message.wearer}"
            return [_log(log_time_ns, Log.INFO, "har", text)]
        if isinstance(message, PlannerState) and message.mode != self._mode:
            self._mode = message.mode
            level = Log.WARNING if message.mode in UNSTABLE_MODES else Log.INFO
            text = f"mode {message.mode}" + (f": {message.reason}" if message.reason else "")
            return [_log(log_time_ns, level, "planner", text)]
        if isinstance(message, RobotCommand):
            what = message.object or message.pose or ""
            text = f"{message.command} {message.arm} {what}".rstrip()
            return [_log(log_time_ns, Log.INFO, "planner", text)]
        return []

    @staticmethod
    def _transforms(
        poses: list[tuple[str, np.ndarray, pin.Quaternion]], log_time_ns: int
    ) -> DerivedMessage:
        transforms = FrameTransforms()
        for name, translation, rotation in poses:
            transform: FrameTransform = transforms.transforms.add()
            transform.timestamp.FromNanoseconds(log_time_ns)
            transform.parent_frame_id = WORLD
            transform.child_frame_id = name
            x, y, z = (float(value) for value in translation)
            transform.translation.x, transform.translation.y, transform.translation.z = x, y, z
            transform.rotation.x, transform.rotation.y = float(rotation.x), float(rotation.y)
            transform.rotation.z, transform.rotation.w = float(rotation.z), float(rotation.w)
        return DerivedMessage(
            TRANSFORMS, FrameTransforms.DESCRIPTOR.full_name, transforms.SerializeToString()
        )


def _log(log_time_ns: int, level: int, name: str, text: str) -> DerivedMessage:
    entry = Log(level=level, message=text, name=name)  # type: ignore[arg-type]
    entry.timestamp.FromNanoseconds(log_time_ns)
    return DerivedMessage(LOG, Log.DESCRIPTOR.full_name, entry.SerializeToString())


def _hand_scene(hand: HumanHand, log_time_ns: int) -> DerivedMessage:
    """The person's hand (a sphere at the palm) and forearm (a capsule from the elbow to the
    wrist), in the world frame, as one scene entity named after the person."""
    x, y, z, qw, qx, qy, qz = hand.wrist
    wrist = np.array((x, y, z))
    along = pin.Quaternion(qw, qx, qy, qz).toRotationMatrix()[:, 0]
    palm = wrist + hand.palm_offset * along
    elbow = np.array(hand.elbow)
    update = SceneUpdate()
    entity = update.entities.add()
    entity.timestamp.FromNanoseconds(log_time_ns)
    entity.frame_id = WORLD
    entity.id = f"{hand.person}/hand"
    entity.lifetime.FromNanoseconds(500_000_000)  # gone half a second after the last pose
    for centre, radius in ((palm, hand.hand_radius), (wrist, hand.forearm_radius),
                           (elbow, hand.forearm_radius)):  # fmt: skip
        sphere = entity.spheres.add()
        _set_pose(sphere.pose, centre, pin.Quaternion(1.0, 0.0, 0.0, 0.0))
        sphere.size.x = sphere.size.y = sphere.size.z = 2.0 * radius
        sphere.color.r, sphere.color.g, sphere.color.b, sphere.color.a = HAND_COLOUR
    forearm = wrist - elbow
    length = float(np.linalg.norm(forearm))
    if length > 0.0:
        cylinder = entity.cylinders.add()
        rotation = pin.Quaternion.FromTwoVectors(Z_AXIS, forearm / length)
        _set_pose(cylinder.pose, (wrist + elbow) / 2.0, rotation)
        cylinder.size.x = cylinder.size.y = 2.0 * hand.forearm_radius
        cylinder.size.z = length
        cylinder.bottom_scale = cylinder.top_scale = 1.0
        cylinder.color.r, cylinder.color.g, cylinder.color.b, cylinder.color.a = HAND_COLOUR
    return DerivedMessage(SCENE, SceneUpdate.DESCRIPTOR.full_name, update.SerializeToString())


def _set_pose(pose: Pose, position: np.ndarray, rotation: pin.Quaternion) -> None:
    pose.position.x, pose.position.y, pose.position.z = (float(value) for value in position)
    pose.orientation.x, pose.orientation.y = float(rotation.x), float(rotation.y)
    pose.orientation.z, pose.orientation.w = float(rotation.z), float(rotation.w)
