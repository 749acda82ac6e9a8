"""Task-priority control of Baxter's two arms (Simetti & Casalino): tasks with smooth
activation, a strict cascade of QPs (DAQP or ProxQP), the paper's robot commands, and the
``controller`` service that runs them against a backend's joint state."""

from .cascade import Cascade, CascadeResult
from .cell import GRASP_POINTS, GRIPPER_DOWN, Cell, CellError, Grasp, se3_from_pose
from .commander import Commander, CommandRejected, Report, Snapshot, Tolerances
from .daqp_solver import DaqpSolver
from .dual_arm import DualArmController, DualArmGains
from .hierarchical_solver import HierarchicalProblem, HierarchicalSolver
from .hierarchy import Hierarchy
from .joint_limit_task import JointLimitTask
from .manipulability_task import ManipulabilityTask, manipulability
from .model import HOME_POSTURE, FrameKinematics, ModelError, RobotModel
from .pose_task import PoseTask, pose_error, saturate
from .posture_task import PostureTask
from .proxqp_solver import ProxqpSolver
from .reach import Reach, ReachChecker
from .relative_pose_task import RelativePoseTask
from .solver import QPProblem, QPSolution, QPSolver, QPSolverError
from .table_task import TableTask
from .task import EqualityTask, InequalityTask, Task, TaskError, TaskRows, smooth_step

__all__ = [
    "GRASP_POINTS",
    "GRIPPER_DOWN",
    "HOME_POSTURE",
    "Cascade",
    "CascadeResult",
    "Cell",
    "CellError",
    "CommandRejected",
    "Commander",
    "DaqpSolver",
    "DualArmController",
    "DualArmGains",
    "EqualityTask",
    "FrameKinematics",
    "Grasp",
    "HierarchicalProblem",
    "HierarchicalSolver",
    "Hierarchy",
    "InequalityTask",
    "JointLimitTask",
    "ManipulabilityTask",
    "ModelError",
    "PoseTask",
    "PostureTask",
    "ProxqpSolver",
    "QPProblem",
    "QPSolution",
    "QPSolver",
    "QPSolverError",
    "Reach",
    "ReachChecker",
    "RelativePoseTask",
    "Report",
    "RobotModel",
    "Snapshot",
    "TableTask",
    "Task",
    "TaskError",
    "TaskRows",
    "Tolerances",
    "manipulability",
    "pose_error",
    "saturate",
    "se3_from_pose",
    "smooth_step",
]
