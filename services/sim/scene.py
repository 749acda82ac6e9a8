"""The work cell as data: table, objects, human hand, handover zone, named poses, home.

One YAML file (``workcell.yaml`` next to this module by default) describes the cell for every
backend: the MuJoCo backend builds its bodies from it and the kinematic backend integrates over
it, so both offer the same objects, poses and table. Lengths are in metres, angles in radians,
poses are (x, y, z, qw, qx, qy, qz) in the world frame (Baxter's ``base`` link, z up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from tandem.baxter import ARM_JOINTS, ARMS
from tandem.messages import Pose
from tandem.yamlerrors import yaml_error_line

from .errors import BackendError

__all__ = [
    "DEFAULT_SCENE",
    "Geom",
    "HandoverZone",
    "Scene",
    "SceneError",
    "SceneObject",
    "Table",
    "load_scene",
]

DEFAULT_SCENE = Path(__file__).with_name("workcell.yaml")
Vector3 = tuple[float, float, float]
GeomType = Literal["box", "capsule", "cylinder"]
_GEOM_SIZES = {"box": 3, "capsule": 2, "cylinder": 2}


class SceneError(BackendError):
    """A scene file is unusable; the message names the file and the key."""


@dataclass(frozen=True, slots=True)
class Geom:
    """A collision and visual shape of an object, in the object's body frame.

    Attributes:
        type: ``box``, ``capsule`` or ``cylinder``.
        size: Box half extents (3), or capsule and cylinder (radius, half length of the
            cylindrical part along the geom's z) [m].
        position: Centre in the body frame [m].
        orientation: (qw, qx, qy, qz) in the body frame.
    """

    type: GeomType
    size: tuple[float, ...]
    position: Vector3
    orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class SceneObject:
    """An object of the cell.

    Attributes:
        name: Object name, as in the backend's description.
        pose: Initial pose of the body frame in the world frame.
        geoms: Its shapes.
        grasp_points: Points a gripper frame must come within the grasp distance of [m, body
            frame].
        mass: Mass [kg] (ignored for static objects).
        static: Fixed to the world (a fixture) rather than movable.
        rgba: Colour.
    """

    name: str
    pose: Pose
    geoms: tuple[Geom, ...]
    grasp_points: tuple[Vector3, ...]
    mass: float
    static: bool
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class Table:
    """The table: top at world z ``height`` [m], centred at ``centre`` (x, y) [m]."""

    height: float
    centre: tuple[float, float]
    half_size: Vector3


@dataclass(frozen=True, slots=True)
class HandoverZone:
    """A ball where the human hand gives objects to a closed gripper: centre [m], radius [m]."""

    centre: Vector3
    radius: float

    def contains(self, point: Vector3) -> bool:
        """Whether ``point`` [m] is inside the zone."""
        return math.dist(point, self.centre) <= self.radius


@dataclass(frozen=True, slots=True)
class Scene:
    """Everything a backend needs to know about the cell.

    Attributes:
        source: File the scene was read from.
        table: The table.
        home: Initial joint positions of the 14 arm joints [rad].
        objects: Every object, movable and static.
        human_hand: Initial pose of the human hand.
        handover_zone: Where the hand gives objects to the robot.
        named_poses: Gripper frame poses by name (``NAME`` or ``left/NAME``, ``right/NAME``).
    """

    source: Path
    table: Table
    home: dict[str, float]
    objects: tuple[SceneObject, ...]
    human_hand: Pose
    handover_zone: HandoverZone
    named_poses: dict[str, Pose]

    @property
    def movable(self) -> tuple[SceneObject, ...]:
        """The objects that can be grasped and moved."""
        return tuple(item for item in self.objects if not item.static)

    def object(self, name: str) -> SceneObject:
        """The object ``name``; raises KeyError naming the known ones."""
        for item in self.objects:
            if item.name == name:
                return item
        known = ", ".join(item.name for item in self.objects)
        raise KeyError(f"unknown object {name!r}; known: {known}")


def load_scene(path: str | Path = DEFAULT_SCENE) -> Scene:
    """Reads and validates a scene file; raises :class:`SceneError` naming file and key."""
    source = Path(path)
    try:
        document = yaml.safe_load(source.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise SceneError(f"{source}: cannot read the scene: {error}") from error
    except yaml.YAMLError as error:
        raise SceneError(yaml_error_line(str(source), error)) from error
    reader = _SceneReader(source)
    root = reader.mapping(
        document, "", ("table", "home", "objects", "human_hand", "handover_zone", "named_poses")
    )
    table = reader.mapping(root["table"], "table", ("height", "centre", "half_size"))
    zone = reader.mapping(root["handover_zone"], "handover_zone", ("centre", "radius"))
    hand = reader.mapping(root["human_hand"], "human_hand", ("pose",))
    objects = reader.mapping(root["objects"], "objects")
    return Scene(
        source=source,
        table=Table(
            height=reader.number(table["height"], "table.height"),
            centre=reader.vector(table["centre"], "table.centre", 2),
            half_size=reader.vector(table["half_size"], "table.half_size", 3, positive=True),
        ),
        home=reader.home(root["home"]),
        objects=tuple(reader.scene_object(name, value) for name, value in objects.items()),
        human_hand=reader.pose(hand["pose"], "human_hand.pose"),
        handover_zone=HandoverZone(
            centre=reader.vector(zone["centre"], "handover_zone.centre", 3),
            radius=reader.number(zone["radius"], "handover_zone.radius", positive=True),
        ),
        named_poses=reader.named_poses(root["named_poses"]),
    )


class _SceneReader:
    """Checks the parts of a scene document, raising SceneError with file and key."""

    def __init__(self, source: Path) -> None:
        self.source = source

    def error(self, key: str, reason: str) -> SceneError:
        return SceneError(f"{self.source}: {key or 'document'}: {reason}")

    def mapping(
        self,
        value: Any,
        key: str,
        required: tuple[str, ...] = (),
        optional: tuple[str, ...] = (),
    ) -> dict[str, Any]:
        if not isinstance(value, dict) or not all(isinstance(name, str) for name in value):
            raise self.error(key, "must be a mapping with names as keys")
        if required or optional:
            for name in value:
                if name not in required and name not in optional:
                    raise self.error(_join(key, name), "unknown key")
            for name in required:
                if name not in value:
                    raise self.error(_join(key, name), "missing")
        return value

    def number(self, value: Any, key: str, *, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, f"expected a number, got {value!r}")
        if not math.isfinite(value):
            raise self.error(key, f"must be finite, got {value}")
        if positive and value <= 0:
            raise self.error(key, f"must be positive, got {value}")
        return float(value)

    def vector(self, value: Any, key: str, length: int, *, positive: bool = False) -> tuple:
        if not isinstance(value, list) or len(value) != length:
            raise self.error(key, f"expected a list of {length} numbers, got {value!r}")
        return tuple(
            self.number(item, f"{key}[{index}]", positive=positive)
            for index, item in enumerate(value)
        )

    def quaternion(self, value: Any, key: str) -> tuple[float, float, float, float]:
        quaternion = self.vector(value, key, 4)
        norm = math.sqrt(sum(item * item for item in quaternion))
        if abs(norm - 1.0) > 1e-3:
            raise self.error(key, f"quaternion (qw, qx, qy, qz) of norm {norm:.4f}, not 1")
        return tuple(item / norm for item in quaternion)

    def pose(self, value: Any, key: str) -> Pose:
        if not isinstance(value, list) or len(value) != 7:
            raise self.error(key, f"expected (x, y, z, qw, qx, qy, qz), got {value!r}")
        return (*self.vector(value[:3], key, 3), *self.quaternion(value[3:], key))

    def home(self, value: Any) -> dict[str, float]:
        joints = ARM_JOINTS["left"] + ARM_JOINTS["right"]
        home = self.mapping(value, "home", joints)
        return {name: self.number(home[name], f"home.{name}") for name in joints}

    def named_poses(self, value: Any) -> dict[str, Pose]:
        poses = self.mapping(value, "named_poses")
        for name in poses:
            arm, _, rest = name.rpartition("/")
            if not rest or (arm and arm not in ARMS):
                raise self.error(f"named_poses.{name}", "expected NAME, left/NAME or right/NAME")
        return {name: self.pose(pose, f"named_poses.{name}") for name, pose in poses.items()}

    def scene_object(self, name: str, value: Any) -> SceneObject:
        key = f"objects.{name}"
        fields = self.mapping(
            value, key, ("pose", "geoms", "grasp_points"), ("mass", "static", "rgba")
        )
        static = fields.get("static", False)
        if not isinstance(static, bool):
            raise self.error(f"{key}.static", f"expected true or false, got {static!r}")
        if not static and "mass" not in fields:
            raise self.error(f"{key}.mass", "missing (a movable object needs a mass)")
        geoms = fields["geoms"]
        if not isinstance(geoms, list) or not geoms:
            raise self.error(f"{key}.geoms", "expected a non-empty list of geoms")
        points = fields["grasp_points"]
        if not isinstance(points, list):
            raise self.error(f"{key}.grasp_points", "expected a list of (x, y, z)")
        return SceneObject(
            name=name,
            pose=self.pose(fields["pose"], f"{key}.pose"),
            geoms=tuple(self.geom(geom, f"{key}.geoms[{i}]") for i, geom in enumerate(geoms)),
            grasp_points=tuple(
                self.vector(point, f"{key}.grasp_points[{i}]", 3) for i, point in enumerate(points)
            ),
            mass=self.number(fields.get("mass", 1.0), f"{key}.mass", positive=True),
            static=static,
            rgba=self.vector(fields.get("rgba", [0.6, 0.6, 0.6, 1.0]), f"{key}.rgba", 4),
        )

    def geom(self, value: Any, key: str) -> Geom:
        fields = self.mapping(value, key, ("type", "size", "pos"), ("quat",))
        kind = fields["type"]
        if kind not in _GEOM_SIZES:
            raise self.error(f"{key}.type", f"expected one of {', '.join(_GEOM_SIZES)}")
        return Geom(
            type=kind,
            size=self.vector(fields["size"], f"{key}.size", _GEOM_SIZES[kind], positive=True),
            position=self.vector(fields["pos"], f"{key}.pos", 3),
            orientation=self.quaternion(fields.get("quat", [1, 0, 0, 0]), f"{key}.quat"),
        )


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name
