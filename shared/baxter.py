"""Baxter as shipped by example-robot-data: where its URDF is, and the names that matter.

The controller (Pinocchio) and the simulator (MuJoCo) both build their models from this URDF,
and every joint is addressed by name, never by index: the two libraries order joints
differently.
"""

from __future__ import annotations

from functools import cache
from importlib import metadata
from pathlib import Path

from tandem.errors import TandemError

URDF_SUFFIX = "baxter_description/urdf/baxter.urdf"
ARMS = ("left", "right")
ARM_JOINTS = {
    arm: tuple(f"{arm}_{joint}" for joint in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
    for arm in ARMS
}
FINGER_JOINTS = {
    arm: (f"{arm[0]}_gripper_l_finger_joint", f"{arm[0]}_gripper_r_finger_joint") for arm in ARMS
}
HAND_FRAMES = {arm: f"{arm}_hand_link" for arm in ARMS}
# The URDF frame between the fingers that poses are given for, per arm.
GRIPPER_FRAMES = {arm: f"{arm}_gripper" for arm in ARMS}
# The gripper as a device on the bus (keys of joint commands' and states' `grippers`); the
# same spelling as its frame in this URDF, which another robot's need not share.
GRIPPERS = {arm: f"{arm}_gripper" for arm in ARMS}
HEAD_JOINT = "head_pan"


class RobotModelError(TandemError, FileNotFoundError):
    """The Baxter model files cannot be found in the installed packages."""


@cache
def urdf_path() -> Path:
    """Path of ``baxter.urdf``, found through example-robot-data's list of installed files."""
    try:
        distribution = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as error:
        raise RobotModelError("example-robot-data is not installed") from error
    for file in distribution.files or ():
        if str(file).endswith(URDF_SUFFIX):
            return Path(str(distribution.locate_file(file))).resolve()
    raise RobotModelError(f"no {URDF_SUFFIX} among example-robot-data's installed files")


def package_dir() -> Path:
    """The ``share`` folder that ``package://`` mesh URIs of the URDF are relative to."""
    # .../share/example-robot-data/robots/baxter_description/urdf/baxter.urdf
    return urdf_path().parents[4]
