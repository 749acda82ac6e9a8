"""Baxter as a MuJoCo spec, compiled by MuJoCo's own URDF importer.

The URDF of example-robot-data gets a ``<mujoco><compiler .../></mujoco>`` block (keep the
visual geoms, fuse static links, balance the gripper base's inertia). MuJoCo cannot read its
COLLADA (``.DAE``) meshes, so they are decoded with the assimp loader that ships with
Pinocchio (``coal.MeshLoader``, vertices already in metres) and handed to the spec as user
vertices and faces. Fused links lose their frames, so the frames the backend reports become
sites placed from Pinocchio's frame placements: they match Pinocchio to machine precision.
"""

from __future__ import annotations

import math
import re
from functools import cache

import coal
import mujoco
import numpy as np
import pinocchio as pin

from tandem.baxter import ARMS, GRIPPER_FRAMES, HAND_FRAMES, package_dir, urdf_path

from .errors import BackendError

__all__ = ["COMPILER_BLOCK", "FINGER_LINKS", "FRAME_SITES", "baxter_spec"]

COMPILER_BLOCK = (
    '<mujoco><compiler discardvisual="false" strippath="false" fusestatic="true" '
    'balanceinertia="true"/></mujoco>'
)
FRAME_SITES: tuple[str, ...] = (*GRIPPER_FRAMES.values(), *HAND_FRAMES.values())
# The URDF gives each 20 g finger and 10 g fingertip 0.01 kg m^2, hundreds of times that of
# a solid bar of their size and mass; these are the bars' inertias (the compiler then fuses
# each tip into its finger). Link name -> (mass [kg], principal inertia [kg m^2]).
FINGER_LINKS: dict[str, tuple[float, tuple[float, float, float]]] = {
    f"{arm[0]}_gripper_{side}_finger{part}": inertial
    for arm in ARMS
    for side in "lr"
    for part, inertial in (
        ("", (0.02, (2.1e-5, 2.1e-5, 5e-7))),
        ("_tip", (0.01, (2e-6, 1.5e-6, 1.5e-6))),
    )
}
_PACKAGE = re.compile(r"^package://")


def baxter_spec() -> mujoco.MjSpec:
    """A fresh spec of Baxter: meshes decoded, finger inertias fixed, frame sites added.

    Raises:
        BackendError: The URDF or a mesh cannot be read.
    """
    text = urdf_path().read_text(encoding="utf-8")
    start = text.find("<robot")
    if start < 0:
        raise BackendError(f"{urdf_path()}: no <robot> element")
    head_end = text.index(">", start) + 1
    try:
        spec = mujoco.MjSpec.from_string(text[:head_end] + COMPILER_BLOCK + text[head_end:])
    except ValueError as error:
        raise BackendError(f"{urdf_path()}: MuJoCo cannot import it: {error}") from error
    for mesh in spec.meshes:
        vertices, faces = _decoded_mesh(mesh.file)
        mesh.file = ""
        mesh.uservert = vertices
        mesh.userface = faces
    for name, (mass, inertia) in FINGER_LINKS.items():
        body = spec.body(name)
        body.explicitinertial = True
        body.mass = mass
        body.inertia = inertia
        body.fullinertia = [math.nan, 0, 0, 0, 0, 0]  # unset: the diagonal above is used
    _add_frame_sites(spec)
    return spec


@cache
def _decoded_mesh(uri: str) -> tuple[list[float], list[int]]:
    path = _PACKAGE.sub(str(package_dir()) + "/", uri)
    try:
        mesh = coal.MeshLoader().load(path)
    except (RuntimeError, ValueError) as error:
        raise BackendError(f"{path}: cannot decode the mesh: {error}") from error
    vertices = np.asarray(mesh.vertices(), dtype=float)
    triangles = (mesh.tri_indices(index) for index in range(mesh.num_tris))
    faces = np.array([(t[0], t[1], t[2]) for t in triangles], dtype=np.int32)
    return vertices.ravel().tolist(), faces.ravel().tolist()


def _add_frame_sites(spec: mujoco.MjSpec) -> None:
    """A site per reported frame, on the body of the frame's parent joint (MuJoCo's body
    frame is the URDF child link frame of that joint, as Pinocchio's joint frame is)."""
    model = pin.buildModelFromUrdf(str(urdf_path()))
    for frame_name in FRAME_SITES:
        frame = model.frames[model.getFrameId(frame_name)]
        joint = spec.joint(model.names[frame.parentJoint])
        if joint is None:
            raise BackendError(f"joint {model.names[frame.parentJoint]} missing after import")
        x, y, z, w = pin.Quaternion(frame.placement.rotation).coeffs()
        joint.parent.add_site(
            name=frame_name,
            pos=frame.placement.translation.tolist(),
            quat=[w, x, y, z],
            size=[0.005, 0.005, 0.005],
            group=4,
        )
