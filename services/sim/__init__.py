"""The work cell as a robot backend: Baxter in MuJoCo, or plain kinematics, behind one
contract (docs/backends.md), run against the wall clock by a backend loop. A library; the
Zenoh service is an adapter over the backend loop.

Without a display, offscreen rendering defaults to EGL (``MUJOCO_GL=egl``): MuJoCo reads the
variable once, on its import, which the modules of this package all come after.
"""

import os

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")

from .backend import DEADMAN_S, Backend
from .backend_loop import (
    COMMAND_STAMP_WINDOW_S,
    OBJECTS_PERIOD_S,
    BackendLoop,
    BackendTurn,
    PublishedStamps,
)
from .backends import create_backend
from .errors import BackendError, HandActionRejected, JointCommandRejected
from .grasp import (
    GRASP_CLOSURE,
    GRASP_DISTANCE_M,
    HUMAN,
    RELEASE_CLOSURE,
    TAKE_DISTANCE_M,
    GraspEvent,
    GraspRules,
    Holdings,
)
from .hand import HandMotion
from .kinematic import KinematicBackend
from .kinematics import ARM_JOINT_NAMES, BaxterKinematics, JointLimit
from .pacing import Pacer
from .scene import (
    DEFAULT_SCENE,
    Geom,
    HandoverZone,
    Scene,
    SceneError,
    SceneObject,
    Table,
    load_scene,
)
from .spatial import Transform

__all__ = [
    "ARM_JOINT_NAMES",
    "COMMAND_STAMP_WINDOW_S",
    "DEADMAN_S",
    "DEFAULT_SCENE",
    "GRASP_CLOSURE",
    "GRASP_DISTANCE_M",
    "HUMAN",
    "OBJECTS_PERIOD_S",
    "RELEASE_CLOSURE",
    "TAKE_DISTANCE_M",
    "Backend",
    "BackendError",
    "BackendLoop",
    "BackendTurn",
    "BaxterKinematics",
    "Geom",
    "GraspEvent",
    "GraspRules",
    "HandActionRejected",
    "HandMotion",
    "HandoverZone",
    "Holdings",
    "JointCommandRejected",
    "JointLimit",
    "KinematicBackend",
    "Pacer",
    "PublishedStamps",
    "Scene",
    "SceneError",
    "SceneObject",
    "Table",
    "Transform",
    "create_backend",
    "load_scene",
]
