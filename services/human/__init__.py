"""The simulated person of the cell: a person drawn from a documented population
(:mod:`.population`) whose arm moves along minimum-jerk trajectories (:mod:`.trajectory`,
:mod:`.arm`) to the places of the scene, performing the task's human actions as the task's
motion file says (:mod:`.motionfile`, :mod:`.actor`); the same motion gives the wrist IMU
(:mod:`.imu`) and the hand's pose (:mod:`.wearable`). A library; the Zenoh service
(:mod:`tandem.human.service`) is built on it, and :mod:`tandem.human.demo` runs it in a cell.
"""

from .actor import GRASP_ABOVE_M, Actor, BodySamples, Performance
from .arm import ArmPose, arm_pose, reachable
from .cellview import HAND, CellLacksError, CellView, seat_world_pose
from .errors import HumanError, MotionFileError, SequenceError
from .imu import GRAVITY, RATE_HZ, WristImu
from .motionfile import (
    GESTURE_OF,
    MOTIONS_DIR,
    Primitive,
    TaskMotions,
    find_motions,
    load_motions,
    motions_from_dict,
)
from .performer import ATTEMPTS, RECOGNITION_WAIT_S, STATE_WAIT_S, Performer
from .population import (
    DEMO_PERSON,
    HELD_OUT_START,
    TRAINING_IDS,
    PersonProfile,
    draw_person,
    is_held_out,
)
from .sequence import Entry, human_agents, parse_sequence, task_gestures, task_hyperarcs
from .trajectory import Track, minimum_jerk
from .wearable import BATCH_SAMPLES, Batch, Wearable

__all__ = [
    "ATTEMPTS",
    "BATCH_SAMPLES",
    "DEMO_PERSON",
    "GESTURE_OF",
    "GRASP_ABOVE_M",
    "GRAVITY",
    "HAND",
    "HELD_OUT_START",
    "MOTIONS_DIR",
    "RATE_HZ",
    "RECOGNITION_WAIT_S",
    "STATE_WAIT_S",
    "TRAINING_IDS",
    "Actor",
    "ArmPose",
    "Batch",
    "BodySamples",
    "CellLacksError",
    "CellView",
    "Entry",
    "HumanError",
    "MotionFileError",
    "Performance",
    "Performer",
    "PersonProfile",
    "Primitive",
    "SequenceError",
    "TaskMotions",
    "Track",
    "Wearable",
    "WristImu",
    "arm_pose",
    "draw_person",
    "find_motions",
    "human_agents",
    "is_held_out",
    "load_motions",
    "minimum_jerk",
    "motions_from_dict",
    "parse_sequence",
    "reachable",
    "seat_world_pose",
    "task_gestures",
    "task_hyperarcs",
]
