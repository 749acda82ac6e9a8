"""Task-priority control of Baxter's two arms (Simetti & Casalino): tasks with smooth
activation, a strict cascade of QPs (DAQP or ProxQP), the paper's robot commands, the
control step (:class:`ControlLoop`) and the ``controller`` service that runs it on the bus."""

from .acceleration_limit import ACCELERATION_LIMIT, STOP_ACCELERATION_LIMIT, AccelerationLimit
from .arm_clearance_task import ArmClearanceTask
from .cascade import Cascade, CascadeResult
from .cell import GRIPPER_DOWN, Cell, Grasp, grasp_rotation, se3_from_pose
from .commander import (
    CLOSED_FULLY,
    CONTACT_LOST_AFTER_S,
    RELEASED,
    Commander,
    Report,
    Snapshot,
    Tolerances,
)
from .daqp_solver import DaqpSolver
from .dual_arm import DualArmController, DualArmGains
from .errors import (
    CellError,
    ControllerError,
    ControlTaskError,
    ModelError,
    QPSolverError,
    RobotCommandRejected,
)
from .handover import DEFAULT_HANDOVER_LIMITS, Follower, HandoverLimits, offer_point, palm_position
from .hierarchical_solver import HierarchicalProblem, HierarchicalSolver
from .hierarchy import Hierarchy
from .joint_limit_task import JointLimitTask
from .link_table_task import LinkTableTask
from .loop import (
    HAND_STALE_AFTER_S,
    LATEST_STEP_PERIODS,
    NO_JOINT_STATE,
    OBJECTS_STALE_AFTER_S,
    STALE_AFTER_S,
    STALE_WAIT_S,
    Arrival,
    ControlLoop,
    ControlStats,
    ControlStep,
    StampedStream,
)
from .manipulability_task import ManipulabilityTask, manipulability
from .model import HOME_POSTURE, FrameKinematics, RobotModel
from .person import PersonPose, PersonTracker
from .pose_task import PoseTask, pose_error, saturate
from .posture_task import PostureTask
from .proxqp_solver import ProxqpSolver
from .reach import Reach, ReachChecker
from .reach_worker import (
    InlineReach,
    ProcessReach,
    ReachAnswer,
    ReachCheck,
    ReachJob,
    ReachWorker,
    run_checks,
)
from .relative_pose_task import RelativePoseTask
from .robot_spheres import ROBOT_SPHERES, RobotSphere, SphereTravel
from .separation import (
    DEFAULT_SEPARATION,
    SeparationLimits,
    power_force_limited_speed,
    protective_distance,
)
from .separation_task import SeparationTask
from .solver import QPProblem, QPSolution, QPSolver
from .table_task import TableTask
from .task import (
    ControlTask,
    EqualityTask,
    InequalityTask,
    TaskRows,
    inactive_rows,
    smooth_step,
)

__all__ = [
    "ACCELERATION_LIMIT",
    "CLOSED_FULLY",
    "CONTACT_LOST_AFTER_S",
    "DEFAULT_HANDOVER_LIMITS",
    "DEFAULT_SEPARATION",
    "GRIPPER_DOWN",
    "HAND_STALE_AFTER_S",
    "HOME_POSTURE",
    "LATEST_STEP_PERIODS",
    "NO_JOINT_STATE",
    "OBJECTS_STALE_AFTER_S",
    "RELEASED",
    "ROBOT_SPHERES",
    "STALE_AFTER_S",
    "STALE_WAIT_S",
    "STOP_ACCELERATION_LIMIT",
    "AccelerationLimit",
    "ArmClearanceTask",
    "Arrival",
    "Cascade",
    "CascadeResult",
    "Cell",
    "CellError",
    "Commander",
    "ControlLoop",
    "ControlStats",
    "ControlStep",
    "ControlTask",
    "ControlTaskError",
    "ControllerError",
    "DaqpSolver",
    "DualArmController",
    "DualArmGains",
    "EqualityTask",
    "Follower",
    "FrameKinematics",
    "Grasp",
    "HandoverLimits",
    "HierarchicalProblem",
    "HierarchicalSolver",
    "Hierarchy",
    "InequalityTask",
    "InlineReach",
    "JointLimitTask",
    "LinkTableTask",
    "ManipulabilityTask",
    "ModelError",
    "PersonPose",
    "PersonTracker",
    "PoseTask",
    "PostureTask",
    "ProcessReach",
    "ProxqpSolver",
    "QPProblem",
    "QPSolution",
    "QPSolver",
    "QPSolverError",
    "Reach",
    "ReachAnswer",
    "ReachCheck",
    "ReachChecker",
    "ReachJob",
    "ReachWorker",
    "RelativePoseTask",
    "Report",
    "RobotCommandRejected",
    "RobotModel",
    "RobotSphere",
    "SeparationLimits",
    "SeparationTask",
    "Snapshot",
    "SphereTravel",
    "StampedStream",
    "TableTask",
    "TaskRows",
    "Tolerances",
    "grasp_rotation",
    "inactive_rows",
    "manipulability",
    "offer_point",
    "palm_position",
    "pose_error",
    "power_force_limited_speed",
    "protective_distance",
    "run_checks",
    "saturate",
    "se3_from_pose",
    "smooth_step",
]
