"""Baxter's visual model as one ``foxglove.SceneUpdate``, meshes embedded: the visual
geometries of the URDF (``tandem.baxter.urdf_path``, example-robot-data's Baxter) as
Pinocchio's visual model gives them, one scene entity per link, in the link's frame and
locked to it, so that the links' ``foxglove/transforms`` move them.

A mesh is a ``ModelPrimitive`` holding the mesh file's bytes (COLLADA,
``model/vnd.collada+xml``), a box, a cylinder or a sphere its primitive; each in the colour
the URDF gives it, at its placement relative to the link's frame [m]. The update is about
30 MB before compression (the DAE files); it is logged once per recording, at its first
joint state, and live again whenever a client subscribes.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pinocchio as pin
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from tandem.baxter import package_dir, urdf_path

ROBOT = "foxglove/robot"
COLLADA = "model/vnd.collada+xml"
MEDIA_TYPES = {".dae": COLLADA, ".stl": "model/stl", ".glb": "model/gltf-binary"}
ENTITY_PREFIX = "baxter/"


def _set_pose(pose: object, placement: pin.SE3) -> None:
    rotation = pin.Quaternion(placement.rotation)
    x, y, z = (float(value) for value in placement.translation)
    pose.position.x, pose.position.y, pose.position.z = x, y, z  # type: ignore[attr-defined]
    pose.orientation.x, pose.orientation.y = float(rotation.x), float(rotation.y)  # type: ignore[attr-defined]
    pose.orientation.z, pose.orientation.w = float(rotation.z), float(rotation.w)  # type: ignore[attr-defined]


def _set_colour(colour: object, rgba: object) -> None:
    r, g, b, a = (float(value) for value in rgba)  # type: ignore[attr-defined]
    colour.r, colour.g, colour.b, colour.a = r, g, b, a  # type: ignore[attr-defined]


@cache
def robot_scene() -> bytes:
    """The serialised ``SceneUpdate`` of Baxter's links (timestamp 0: it holds at all times;
    lifetime 0: until replaced)."""
    model = pin.buildModelFromUrdf(str(urdf_path()))
    visual = pin.buildGeomFromUrdf(
        model, str(urdf_path()), pin.GeometryType.VISUAL, package_dirs=[str(package_dir())]
    )
    update = SceneUpdate()
    entities: dict[str, SceneEntity] = {}
    for geometry in visual.geometryObjects:
        frame = model.frames[geometry.parentFrame]
        entity = entities.get(frame.name)
        if entity is None:
            entity = entities[frame.name] = update.entities.add()
            entity.frame_id = frame.name
            entity.id = ENTITY_PREFIX + frame.name
            entity.frame_locked = True
        # the geometry's placement is relative to its joint, as is the frame's
        in_frame = frame.placement.inverse() * geometry.placement
        shape = geometry.geometry
        if geometry.meshPath and Path(geometry.meshPath).is_file():
            mesh = Path(geometry.meshPath)
            primitive = entity.models.add()
            primitive.data = mesh.read_bytes()
            primitive.media_type = MEDIA_TYPES.get(mesh.suffix.lower(), COLLADA)
            sx, sy, sz = (float(value) for value in geometry.meshScale)
            primitive.scale.x, primitive.scale.y, primitive.scale.z = sx, sy, sz
            primitive.override_color = True
            _set_colour(primitive.color, geometry.meshColor)
            _set_pose(primitive.pose, in_frame)
        elif isinstance(shape, pin.hppfcl.Box):
            cube = entity.cubes.add()
            x, y, z = (2.0 * float(value) for value in shape.halfSide)
            cube.size.x, cube.size.y, cube.size.z = x, y, z
            _set_colour(cube.color, geometry.meshColor)
            _set_pose(cube.pose, in_frame)
        elif isinstance(shape, pin.hppfcl.Cylinder):
            cylinder = entity.cylinders.add()
            cylinder.size.x = cylinder.size.y = 2.0 * float(shape.radius)
            cylinder.size.z = 2.0 * float(shape.halfLength)
            cylinder.bottom_scale = cylinder.top_scale = 1.0
            _set_colour(cylinder.color, geometry.meshColor)
            _set_pose(cylinder.pose, in_frame)
        elif isinstance(shape, pin.hppfcl.Sphere):
            sphere = entity.spheres.add()
            sphere.size.x = sphere.size.y = sphere.size.z = 2.0 * float(shape.radius)
            _set_colour(sphere.color, geometry.meshColor)
            _set_pose(sphere.pose, in_frame)
    return update.SerializeToString()
