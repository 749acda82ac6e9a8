"""The message contracts: every message type and every key, in one place.

``docs/messages.md`` is the human-readable reference of this module; a test keeps the two in
step. Keys are relative to the bus prefix (default ``tandem``); ``{name}`` chunks are filled in
by the publisher (``wearable/{wearer}/imu``) and are wildcards for subscribers.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise
from typing import Annotated, Generic, Literal, TypeVar, get_args

from tandem.schema import SCHEMA_VERSION, Bounds, MaxItems, Message, MessageError, field

__all__ = [
    "FINAL_STATUSES",
    "SCHEMA_VERSION",
    "TOPICS",
    "BackendDescription",
    "BenchProbe",
    "ClockTick",
    "FeedbackStatus",
    "FinalStatus",
    "Gesture",
    "GripperState",
    "HandoverDirection",
    "HumanHand",
    "ImuBatch",
    "JointCommand",
    "JointLimits",
    "JointState",
    "Message",
    "MessageError",
    "NextAction",
    "ObjectPose",
    "PlannerState",
    "Pose",
    "RobotCommand",
    "RobotFeedback",
    "Seat",
    "ServiceStatus",
    "Suggestion",
    "Topic",
    "WorldObjects",
    "Wrist",
]

Probability = Annotated[float, Bounds(0.0, 1.0)]
Seconds = Annotated[float, Bounds(0.0)]
Vector3 = tuple[float, float, float]
Wrist = Literal["left", "right"]
Quaternion = tuple[float, float, float, float]
Pose = tuple[float, float, float, float, float, float, float]

MAX_IMU_SAMPLES = 1024
MAX_JOINTS = 64


# --- wearable -> har ------------------------------------------------------------------------


class ImuBatch(Message, frozen=True):
    """A batch of wrist acceleration samples from one wearable.

    Attributes:
        wearer: Who wears the sensor.
        rate_hz: Nominal sample rate [Hz].
        stamps: Sample times [s], increasing.
        acceleration: One (ax, ay, az) per stamp [m/s^2], in the sensor frame.
        seq: Batch counter of this wearable, starting at 0.
        wrist: The wrist the sensor is worn on.
    """

    wearer: str
    rate_hz: Annotated[float, Bounds(1.0, 10_000.0)]
    stamps: Annotated[tuple[float, ...], MaxItems(MAX_IMU_SAMPLES)]
    acceleration: Annotated[tuple[Vector3, ...], MaxItems(MAX_IMU_SAMPLES)]
    seq: Annotated[int, Bounds(0)] = 0
    wrist: Wrist = "right"

    def invariant(self) -> tuple[str, str] | None:
        if len(self.acceleration) != len(self.stamps):
            return "acceleration", f"{len(self.acceleration)} samples for {len(self.stamps)} stamps"
        if any(later <= earlier for earlier, later in pairwise(self.stamps)):
            return "stamps", "must be strictly increasing"
        return None


# --- har -> planner -------------------------------------------------------------------------


class Gesture(Message, frozen=True):
    """A recognised human gesture.

    Attributes:
        label: Gesture label (``pick_up``, ``put_down``, ``screwing``, ...).
        confidence: Recogniser confidence in [0, 1].
        t_start: Start of the gesture [s, wearable clock].
        t_end: End of the gesture [s, wearable clock].
        wearer: Who performed it.
        seq: Event counter of the publisher, so a consumer can drop repeats.
        source: Publishing process (``har`` or ``inject``).
    """

    label: str
    confidence: Probability
    t_start: float
    t_end: float
    wearer: str
    seq: Annotated[int, Bounds(0)]
    source: str = "har"

    @property
    def stream(self) -> str:
        """The gesture's stream, ``source/wearer``: where its ``seq`` counts."""
        return f"{self.source}/{self.wearer}"

    def invariant(self) -> tuple[str, str] | None:
        if self.t_end < self.t_start:
            return "t_end", f"{self.t_end} is before t_start {self.t_start}"
        return None


# --- planner -> all -------------------------------------------------------------------------


class NextAction(Message, frozen=True):
    """An action the plan asks for next.

    Attributes:
        agent: Who is to act (an agent of the task file).
        action: The action's name in the task file.
        hyperarc: The hyperarc the action belongs to.
        wait_s: A robot action may start this long [s] after the state was published (null
            mode: the time left for an event that explains the one out of context).
        started: The robot action was dispatched and is not finished yet.
    """

    agent: str
    action: str
    hyperarc: str
    wait_s: Seconds = 0.0
    started: bool = False


class PlannerState(Message, frozen=True):
    """The cooperation state, published on every change and answered on query.

    Attributes:
        task: Task name.
        seq: State counter, incremented on every change.
        solved: Whether the root node is solved.
        mode: ``normal``, ``null`` (last event out of context), ``ambiguous`` or ``stuck``.
        remaining_cost: Cost of the cheapest completion (0 when solved; -1 when stuck).
        plan: Hyperarcs of the cheapest completion, in executable order.
        next: What each agent is to do next (empty only when solved or stuck).
        hypotheses: Number of states consistent with the events (1 unless ambiguous).
        nodes: Node name -> label (``solved``, ``consumed``, ``unsolved``).
        hyperarcs: Hyperarc name -> label (``active``, ``done``, ``blocked``, ``inactive``).
        reason: Why the mode is what it is (empty in normal mode).
        exact: Whether ``remaining_cost`` is proven minimal (false when a replan's budget
            cut the search short).
        blocked: Agents blocked from steps after failing them (``action`` by ``agent`` on
            ``hyperarc``), until an operator clears them.
        elapsed_s: Time from the first action (gesture or robot command) to now, or to the
            task solved [s]; the makespan once solved.
        run: The planner run's id, part of every command id.
        paused: An operator paused the planner: no robot command goes out until resumed.
        progress: Hyperarc name -> indices of its finished steps, for the hyperarcs under way.
        gestures: Gesture stream (``source/wearer``) -> ``seq`` of its newest gesture the
            state has taken in: a wearer sees whether the state follows its gesture.
    """

    task: str
    seq: Annotated[int, Bounds(0)]
    solved: bool
    mode: Literal["normal", "null", "ambiguous", "stuck"]
    remaining_cost: float
    plan: tuple[str, ...]
    next: tuple[NextAction, ...]
    hypotheses: Annotated[int, Bounds(0)]
    nodes: dict[str, str]
    hyperarcs: dict[str, str]
    reason: str = ""
    exact: bool = True
    blocked: tuple[NextAction, ...] = ()
    elapsed_s: Seconds = 0.0
    run: str = ""
    paused: bool = False
    progress: dict[str, tuple[int, ...]] = field(default_factory=dict)
    gestures: dict[str, int] = field(default_factory=dict)


class Suggestion(Message, frozen=True):
    """What the human is asked to do next.

    Attributes:
        seq: Counter, incremented on every new suggestion.
        actions: Human actions the plan allows now, cheapest first (empty when it is the
            robot's turn).
        text: The same for a person to read.
        unexpected: In null mode, the action that was not expected (empty otherwise).
    """

    seq: Annotated[int, Bounds(0)]
    actions: tuple[NextAction, ...]
    text: str
    unexpected: str = ""


# --- planner <-> controller -----------------------------------------------------------------

CommandName = Literal["initialise", "stop", "position", "grasp", "leave", "handover", "hold"]
HandoverDirection = Literal["to_human", "from_human"]
"""Which way a ``handover`` goes: the arm gives to the person's hand, or takes from it."""


class RobotCommand(Message, frozen=True):
    """A high-level command for the controller.

    Attributes:
        id: Unique command id, echoed in every feedback message.
        command: One of the paper's commands.
        arm: ``left``, ``right`` or ``both`` (an object held with both hands).
        object: Object to grasp, hand over or move (from the backend's description).
        pose: Named target pose (from the backend's description or the task file).
        target: Explicit target pose (x, y, z [m], qw, qx, qy, qz) in the world frame.
        timeout_s: Give up after this long [s]; ``None`` for the controller's default.
        direction: For ``handover``: ``to_human`` (the arm gives what it holds to the
            person's hand) or ``from_human`` (the arm takes ``object`` from the hand).
    """

    id: str
    command: CommandName
    arm: Literal["left", "right", "both"]
    object: str | None = None
    pose: str | None = None
    target: Pose | None = None
    timeout_s: Annotated[float, Bounds(0.0, 3600.0)] | None = None
    direction: HandoverDirection = "to_human"


FinalStatus = Literal["succeeded", "failed", "cancelled"]
"""The statuses that end a robot command."""
FeedbackStatus = Literal["accepted", "running", "succeeded", "failed", "cancelled"]
"""Every status of a robot command: on its way, then one of :data:`FinalStatus`."""
FINAL_STATUSES: tuple[FinalStatus, ...] = get_args(FinalStatus)


class RobotFeedback(Message, frozen=True):
    """Progress of a robot command.

    Attributes:
        id: The command's id.
        status: ``accepted``, ``running``, ``succeeded``, ``failed`` or ``cancelled``.
        reason: Why it failed or was cancelled.
        stamp: Time of the report [s, backend clock].
    """

    id: str
    status: FeedbackStatus
    reason: str = ""
    stamp: float = 0.0


# --- controller <-> backend -----------------------------------------------------------------


class JointCommand(Message, frozen=True):
    """Joint velocity set-points for the backend.

    Attributes:
        stamp: Time of the joint state the command was computed from [s, backend clock].
        names: Joint names.
        velocities: One velocity per name [rad/s].
        grippers: Gripper name -> closure in [0 = open, 1 = closed].
    """

    stamp: float
    names: Annotated[tuple[str, ...], MaxItems(MAX_JOINTS)]
    velocities: Annotated[tuple[float, ...], MaxItems(MAX_JOINTS)]
    grippers: Annotated[dict[str, Probability], MaxItems(8)] = field(default_factory=dict)

    def invariant(self) -> tuple[str, str] | None:
        return _per_joint(self, "velocities")


class GripperState(Message, frozen=True):
    """What one gripper senses.

    Attributes:
        closure: Measured closure in [0 = open, 1 = closed].
        contact: Both fingers touch an object (a grasp is made only then).
        pulled: Someone else holds the gripped object too (the person's hand, in a handover):
            the simulation's stand-in for the wrist's force estimate of a pull.
    """

    closure: Probability
    contact: bool = False
    pulled: bool = False


class JointState(Message, frozen=True):
    """Measured joint state from the backend.

    Attributes:
        stamp: Backend time [s].
        names: Joint names.
        positions: One position per name [rad].
        velocities: One velocity per name [rad/s].
        grippers: Gripper name -> what it senses.
    """

    stamp: float
    names: Annotated[tuple[str, ...], MaxItems(MAX_JOINTS)]
    positions: Annotated[tuple[float, ...], MaxItems(MAX_JOINTS)]
    velocities: Annotated[tuple[float, ...], MaxItems(MAX_JOINTS)]
    grippers: Annotated[dict[str, GripperState], MaxItems(8)] = field(default_factory=dict)

    def invariant(self) -> tuple[str, str] | None:
        return _per_joint(self, "positions", "velocities")


def _per_joint(message: JointCommand | JointState, *arrays: str) -> tuple[str, str] | None:
    """Whether each of ``arrays`` has one value per name, and the names are unique."""
    count = len(message.names)
    for name in arrays:
        values = getattr(message, name)
        if len(values) != count:
            return name, f"{len(values)} values for {count} names"
    if len(set(message.names)) != count:
        return "names", "duplicate joint name"
    return None


class ObjectPose(Message, frozen=True):
    """Pose and state of one object of the work cell.

    ``world/objects`` is the simulation's stand-in for perception: the controller takes the
    outcome of its grasps from :class:`GripperState`, not from ``held_by``.

    Attributes:
        name: Object name.
        position: (x, y, z) [m] in the world frame.
        orientation: (qw, qx, qy, qz).
        held_by: Gripper or hand holding it, if any.
        attached_to: The object it is fastened to or seated in (a screw in the plate's hole,
            a leg on the tabletop), if any.
        driven: How far its fastening is done, in [0, 1] (a screw turned fully in: 1).
    """

    name: str
    position: Vector3
    orientation: Quaternion
    held_by: str | None = None
    attached_to: str | None = None
    driven: Probability = 0.0


class WorldObjects(Message, frozen=True):
    """Poses of the objects of the work cell, from the backend.

    Attributes:
        stamp: Backend time [s].
        objects: One pose per object.
    """

    stamp: float
    objects: Annotated[tuple[ObjectPose, ...], MaxItems(256)]


class JointLimits(Message, frozen=True):
    """Limits of one joint.

    Attributes:
        name: Joint name.
        lower: Lower position limit [rad].
        upper: Upper position limit [rad].
        velocity: Velocity limit [rad/s].
    """

    name: str
    lower: float
    upper: float
    velocity: Annotated[float, Bounds(0.0)]


class Seat(Message, frozen=True):
    """A place an object goes to and stays in: a screw's hole, a leg's slot on the tabletop.

    Attributes:
        name: Seat name (``plate_hole``).
        object: The object that goes in it.
        on: The object the seat is on (it moves with it); ``None`` for the world.
        pose: The seated object's pose in the frame of ``on`` (x, y, z [m], qw, qx, qy, qz).
        turns: Turns that fasten it (0: the object just rests in the seat).
        depth: How far the fastening drives it in, along the seat's z axis [m].
    """

    name: str
    object: str
    on: str | None
    pose: Pose
    turns: Annotated[float, Bounds(0.0, 100.0)] = 0.0
    depth: Annotated[float, Bounds(0.0, 1.0)] = 0.0


class BackendDescription(Message, frozen=True):
    """What a robot backend offers, answered on ``backend/describe``.

    Attributes:
        backend: Backend name (``mujoco``, ``kinematic``, ...).
        joints: Commandable joints and their limits.
        grippers: Gripper names.
        frames: Frames the backend reports or accepts poses in.
        objects: Object names.
        named_poses: Pose name -> (x, y, z [m], qw, qx, qy, qz) of a gripper frame in the world
            frame; ``left/NAME`` or ``right/NAME`` for one arm only (it wins over ``NAME``).
        table_height: Height of the table top in the world frame [m].
        seats: Where objects go and are fastened.
        grasp_points: Object name -> the points a gripper grasps it at (x, y, z) [m], in the
            object's body frame (the frame of its pose on ``world/objects``); an object without
            any cannot be grasped.
    """

    backend: str
    joints: Annotated[tuple[JointLimits, ...], MaxItems(MAX_JOINTS)]
    grippers: tuple[str, ...]
    frames: tuple[str, ...]
    objects: tuple[str, ...]
    named_poses: dict[str, Pose]
    table_height: float
    seats: tuple[Seat, ...] = ()
    grasp_points: dict[str, tuple[Vector3, ...]] = field(default_factory=dict)


class HumanHand(Message, frozen=True):
    """The person's hand and forearm in the work cell: from the simulated person, or a tracker.

    The hand is a sphere of ``hand_radius`` around the palm, ``palm_offset`` along the wrist
    frame's x axis; the forearm is a capsule of ``forearm_radius`` from ``elbow`` to the wrist.

    Attributes:
        stamp: Time of the pose [s, the publisher's clock].
        person: Who the hand belongs to (``person-17``).
        wrist: Wrist frame (x, y, z [m], qw, qx, qy, qz) in the world frame: origin at the wrist
            joint, x along the forearm towards the fingers, z out of the back of the hand.
        elbow: Elbow position (x, y, z) [m] in the world frame.
        palm_offset: Wrist to palm centre along the wrist frame's x axis [m].
        hand_radius: Radius of the hand's sphere [m].
        forearm_radius: Radius of the forearm's capsule [m].
        grip: ``closed`` when the hand closes on what is at the palm (it takes hold of an
            object within reach), ``open`` when it lets go.
        object: The object the hand reaches for or holds (``None``: none in particular).
        action: The task action being performed (empty between actions), for display.
    """

    stamp: float
    person: str
    wrist: Pose
    elbow: Vector3
    palm_offset: Annotated[float, Bounds(0.0, 0.5)]
    hand_radius: Annotated[float, Bounds(0.0, 0.5)]
    forearm_radius: Annotated[float, Bounds(0.0, 0.5)]
    grip: Literal["open", "closed"]
    object: str | None = None
    action: str = ""


# --- backend -> all (simulated time) --------------------------------------------------------


class ClockTick(Message, frozen=True):
    """The simulated cell's time, from the backend (``--sim-time``): every service schedules
    on it, as ROS nodes do on ``/clock``.

    Attributes:
        time_s: Backend time [s]; it only increases while the backend runs.
    """

    time_s: Seconds


# --- every service --------------------------------------------------------------------------


class ServiceStatus(Message, frozen=True):
    """A service's answer on ``<service>/status``.

    Attributes:
        service: Service name.
        pid: Process id.
        uptime_s: Time since the service started [s].
        received: Key -> messages accepted.
        published: Key -> messages sent.
        errors: Key -> messages rejected (bad payloads, failed handlers).
        last_error: The most recent error, with key and field.
        health: Service-specific health fields.
    """

    service: str
    pid: Annotated[int, Bounds(0)]
    uptime_s: Seconds
    received: dict[str, int]
    published: dict[str, int]
    errors: dict[str, int]
    last_error: str
    health: dict[str, str | float | bool | None] = field(default_factory=dict)


class BenchProbe(Message, frozen=True):
    """A timestamped filler message for ``tandem bench bus``.

    Attributes:
        seq: Message counter.
        sent_ns: Sender's monotonic clock at sending [ns] (same host only).
        filler: Padding to the message size under test.
    """

    seq: Annotated[int, Bounds(0)]
    sent_ns: Annotated[int, Bounds(0)]
    filler: str


# --- the key table --------------------------------------------------------------------------

M = TypeVar("M", bound=Message)


@dataclass(frozen=True)
class Topic(Generic[M]):
    """A key and the message type carried on it.

    Attributes:
        key: Key relative to the prefix; ``{name}`` chunks are parameters.
        message: Message type.
        kind: ``pub`` (publish/subscribe) or ``query`` (queryable answering with ``message``).
        source: Service that publishes or answers.
        rate: Expected rate, for the documentation.
        lossy: A stream where only the newest sample matters: under congestion, samples are
            dropped instead of blocking the publisher.
    """

    key: str
    message: type[M]
    kind: Literal["pub", "query"]
    source: str
    rate: str
    lossy: bool = False

    def resolve(self, **parameters: str) -> str:
        """The key with its parameters filled in; missing ones become ``*``."""
        chunks = []
        for chunk in self.key.split("/"):
            if chunk.startswith("{") and chunk.endswith("}"):
                value = parameters.get(chunk[1:-1], "*")
                if value != "*" and (not value or "/" in value or "*" in value):
                    raise ValueError(f"{self.key}: bad value {value!r} for {chunk}")
                chunks.append(value)
            else:
                chunks.append(chunk)
        return "/".join(chunks)


class TOPICS:
    """Every key of the system (relative to the prefix)."""

    imu = Topic("wearable/{wearer}/imu", ImuBatch, "pub", "wearable", "batches at 10-50 Hz")
    gesture = Topic("har/gesture", Gesture, "pub", "har", "one per recognised gesture")
    planner_state = Topic("planner/state", PlannerState, "pub", "planner", "on change")
    planner_state_query = Topic("planner/state", PlannerState, "query", "planner", "on demand")
    planner_unblock = Topic(
        "planner/unblock/{agent}", PlannerState, "query", "planner", "by an operator"
    )
    planner_pause = Topic("planner/pause", PlannerState, "query", "planner", "by an operator")
    planner_resume = Topic("planner/resume", PlannerState, "query", "planner", "by an operator")
    planner_restart = Topic("planner/restart", PlannerState, "query", "planner", "by an operator")
    suggestion = Topic("planner/suggestion", Suggestion, "pub", "planner", "on change")
    robot_command = Topic("robot/command", RobotCommand, "pub", "planner", "per plan step")
    robot_feedback = Topic("robot/feedback", RobotFeedback, "pub", "controller", "per change")
    joint_command = Topic(
        "robot/joint_command", JointCommand, "pub", "controller", ">= 500 Hz", lossy=True
    )
    joint_state = Topic("robot/joint_state", JointState, "pub", "backend", ">= 200 Hz", lossy=True)
    world_objects = Topic("world/objects", WorldObjects, "pub", "backend", "30 Hz", lossy=True)
    human_hand = Topic(
        "world/human_hand", HumanHand, "pub", "human", "50 Hz, with the wearable", lossy=True
    )
    clock = Topic("cell/clock", ClockTick, "pub", "backend", "100 Hz of cell time", lossy=True)
    describe = Topic("backend/describe", BackendDescription, "query", "backend", "on demand")
    status = Topic("{service}/status", ServiceStatus, "query", "every service", "on demand")
    bench = Topic("bench/probe", BenchProbe, "pub", "bench", "as fast as possible")

    @classmethod
    def all(cls) -> tuple[Topic[Message], ...]:
        """Every topic, in declaration order."""
        return tuple(value for value in vars(cls).values() if isinstance(value, Topic))


ALIVE_KEY = "alive/{service}"
