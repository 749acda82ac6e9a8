"""The work cell as data: table, objects and their seats, the person's hand, named poses, home.

One YAML file describes the cell for every backend: the MuJoCo backend builds its bodies from
it and the kinematic backend integrates over it, so both offer the same objects, seats, poses
and table. The shipped scenes are the YAML files next to this module (``workcell.yaml``, the
screwing cell, by default); :func:`find_scene` finds one by name. Lengths are in metres, angles
in radians, poses are (x, y, z, qw, qx, qy, qz) in the world frame (Baxter's ``base`` link, z
up) unless a key says otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from tandem.baxter import ARM_JOINTS, ARMS
from tandem.messages import HumanHand, Pose, Seat
from tandem.yamlerrors import yaml_error_line

from .errors import BackendError

__all__ = [
    "DEFAULT_SCENE",
    "SHIPPED_SCENES",
    "Geom",
    "Scene",
    "SceneError",
    "SceneObject",
    "Table",
    "find_scene",
    "load_scene",
]

SHIPPED_SCENES = Path(__file__).parent
"""The folder of the shipped scenes (``NAME.yaml``)."""
DEFAULT_SCENE = SHIPPED_SCENES / "workcell.yaml"
HAND_DEFAULTS = {"palm_offset": 0.08, "hand_radius": 0.045, "forearm_radius": 0.035}
"""The hand's sizes [m] when the scene gives none (an adult's, roughly)."""
FOREARM_LENGTH_M = 0.26
"""Wrist to elbow [m] when the scene gives no elbow: the elbow is this far behind the wrist."""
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
        tip: A driver's tip [m, body frame] (a screwdriver's): held by the hand near a seated
            object that is fastened by turns, it turns it; ``None`` for other objects.
    """

    name: str
    pose: Pose
    geoms: tuple[Geom, ...]
    grasp_points: tuple[Vector3, ...]
    mass: float
    static: bool
    rgba: tuple[float, float, float, float]
    tip: Vector3 | None = None


@dataclass(frozen=True, slots=True)
class Table:
    """The table: top at world z ``height`` [m], centred at ``centre`` (x, y) [m]."""

    height: float
    centre: tuple[float, float]
    half_size: Vector3


@dataclass(frozen=True, slots=True)
class Scene:
    """Everything a backend needs to know about the cell.

    Attributes:
        source: File the scene was read from.
        table: The table.
        home: Initial joint positions of the 14 arm joints [rad].
        objects: Every object, movable and static.
        seats: Where objects go and are fastened (each object's ``seats:`` in the file).
        human_hand: The person's hand and forearm before any ``world/human_hand`` message:
            where it rests, its sizes, grip open.
        named_poses: Gripper frame poses by name (``NAME`` or ``left/NAME``, ``right/NAME``).
    """

    source: Path
    table: Table
    home: dict[str, float]
    objects: tuple[SceneObject, ...]
    seats: tuple[Seat, ...]
    human_hand: HumanHand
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


def find_scene(reference: str | Path) -> Path:
    """The file of a scene: a shipped one by its name (``workcell``), otherwise ``reference``
    as a path (relative to the current folder; a missing file is reported by the reader)."""
    text = str(reference)
    if "/" not in text and not text.endswith((".yaml", ".yml")):
        shipped = SHIPPED_SCENES / f"{text}.yaml"
        if shipped.is_file():
            return shipped
    return Path(reference)


def load_scene(reference: str | Path = DEFAULT_SCENE) -> Scene:
    """Reads and validates a scene, a shipped one's name or a file (:func:`find_scene`);
    raises :class:`SceneError` naming file and key."""
    source = find_scene(reference)
    try:
        document = yaml.safe_load(source.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise SceneError(f"{source}: cannot read the scene: {error}") from error
    except yaml.YAMLError as error:
        raise SceneError(yaml_error_line(str(source), error)) from error
    reader = _SceneReader(source)
    root = reader.mapping(document, "", ("table", "home", "objects", "human_hand", "named_poses"))
    table = reader.mapping(root["table"], "table", ("height", "centre", "half_size"))
    objects = reader.mapping(root["objects"], "objects")
    items = tuple(reader.scene_object(name, value) for name, value in objects.items())
    return Scene(
        source=source,
        table=Table(
            height=reader.number(table["height"], "table.height"),
            centre=reader.vector(table["centre"], "table.centre", 2),
            half_size=reader.vector(table["half_size"], "table.half_size", 3, positive=True),
        ),
        home=reader.home(root["home"]),
        objects=items,
        seats=reader.seats(objects, items),
        human_hand=reader.hand(root["human_hand"]),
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
        x, y, z = self.vector(value[:3], key, 3)
        qw, qx, qy, qz = self.quaternion(value[3:], key)
        return (x, y, z, qw, qx, qy, qz)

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
            value,
            key,
            ("pose", "geoms", "grasp_points"),
            ("mass", "static", "rgba", "tip", "seats"),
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
            tip=None if fields.get("tip") is None else self.vector(fields["tip"], f"{key}.tip", 3),
        )

    def seats(self, objects: dict[str, Any], items: tuple[SceneObject, ...]) -> tuple[Seat, ...]:
        """Every object's ``seats:`` (name, on, pose in the frame of ``on``, turns, depth)."""
        names = {item.name: item for item in items}
        seats: list[Seat] = []
        for item in items:
            listed = objects[item.name].get("seats", [])
            key = f"objects.{item.name}.seats"
            if not isinstance(listed, list):
                raise self.error(key, "expected a list of seats")
            if listed and item.static:
                raise self.error(key, "a static object cannot be seated")
            for index, value in enumerate(listed):
                where = f"{key}[{index}]"
                if isinstance(value, dict) and True in value and "on" not in value:
                    value = {("on" if name is True else name): item for name, item in value.items()}
                    # YAML 1.1 reads a bare key `on` as true: it is the seat's `on`
                fields = self.mapping(value, where, ("name", "on", "pose"), ("turns", "depth"))
                name = fields["name"]
                if not isinstance(name, str) or not name:
                    raise self.error(f"{where}.name", "expected a name")
                if any(seat.name == name for seat in seats):
                    raise self.error(f"{where}.name", f"seat {name!r} is defined twice")
                on = fields["on"]
                if on is not None and (on not in names or on == item.name):
                    others = ", ".join(other for other in names if other != item.name)
                    raise self.error(
                        f"{where}.on", f"expected null (the world) or one of {others}, got {on!r}"
                    )
                turns = self.number(fields.get("turns", 0.0), f"{where}.turns")
                depth = self.number(fields.get("depth", 0.0), f"{where}.depth")
                if not 0.0 <= turns <= 100.0:
                    raise self.error(f"{where}.turns", f"must be in [0, 100], got {turns}")
                if not 0.0 <= depth <= 1.0:
                    raise self.error(f"{where}.depth", f"must be in [0, 1] m, got {depth}")
                seats.append(
                    Seat(
                        name=name,
                        object=item.name,
                        on=on,
                        pose=self.pose(fields["pose"], f"{where}.pose"),
                        turns=turns,
                        depth=depth,
                    )
                )
        return tuple(seats)

    def hand(self, value: Any) -> HumanHand:
        """The hand at rest: ``pose`` (the wrist frame), optional ``elbow`` and sizes."""
        fields = self.mapping(value, "human_hand", ("pose",), ("elbow", *HAND_DEFAULTS))
        wrist = self.pose(fields["pose"], "human_hand.pose")
        sizes = {
            name: self.number(fields.get(name, default), f"human_hand.{name}", positive=True)
            for name, default in HAND_DEFAULTS.items()
        }
        if "elbow" in fields:
            elbow = self.vector(fields["elbow"], "human_hand.elbow", 3)
        else:  # behind the wrist, along the wrist frame's -x
            qw, qx, qy, qz = wrist[3:]
            forward = (
                1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), 2 * (qx * qz - qw * qy)
            )  # fmt: skip
            elbow = tuple(p - FOREARM_LENGTH_M * f for p, f in zip(wrist[:3], forward, strict=True))
        if math.dist(elbow, wrist[:3]) < 0.05:
            raise self.error("human_hand.elbow", "must be at least 5 cm from the wrist")
        return HumanHand(
            stamp=0.0,
            person="",
            wrist=wrist,
            elbow=elbow,
            palm_offset=sizes["palm_offset"],
            hand_radius=sizes["hand_radius"],
            forearm_radius=sizes["forearm_radius"],
            grip="open",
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
