"""Speed and separation monitoring: the robot's approach to the person (inequality, top level)."""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np

from .errors import ControlTaskError
from .model import RobotModel
from .person import PersonPose
from .robot_spheres import ROBOT_SPHERES, RobotSphere, SphereTravel
from .separation import DEFAULT_SEPARATION, SeparationLimits
from .task import ControlTask, TaskRows, inactive_rows

__all__ = ["SeparationTask"]


class SeparationTask(ControlTask):
    """Keeps each robot sphere's approach speed to the person's hand and forearm low enough
    that the separation stays above the protective distance (:mod:`.separation`).

    For a sphere at surface distance ``d`` from a part of the person approaching it at
    ``v_h``, the speed towards the person ``u`` must satisfy ``d >= S_p(v_h, u)``, so
    ``u <= (d - v_h (T_r + T_s) - C - Z_d - Z_r) / (T_r + T_s / 2)``, and ``u <= 0`` once
    the right-hand side is negative: the robot slows as the person comes near, stops
    approaching at the distance, and may still move away or along the person. Zero velocity
    always satisfies the rows, so the level below can never be made infeasible by them. A row
    is active where its bound is below the largest speed the velocity limits allow, so the
    bound is continuous and no velocity jumps when a row switches on. While a row of an arm is
    active, the arm's joints may slow towards zero at the stop deceleration (:meth:`braking`):
    a protective stop, which the stopping time ``T_s`` assumes.

    Without a person (:meth:`see` with None) the task has no rows. A sphere's Jacobian is
    computed only for the rows it could bind: where the allowed speed is below a bound on the
    sphere's speed (:meth:`limit_speeds`; by default the velocity limits') it cannot reach.

    Args:
        model: The model.
        spheres: The robot's spheres.
        limits: The separation distance's parameters.
    """

    def __init__(
        self,
        model: RobotModel,
        spheres: Sequence[RobotSphere] = ROBOT_SPHERES,
        limits: SeparationLimits = DEFAULT_SEPARATION,
    ) -> None:
        if not spheres or any(not sphere.radius >= 0.0 for sphere in spheres):
            raise ControlTaskError(f"separation task: spheres {spheres} need radii >= 0")
        self.name = "separation"
        self.spheres = tuple(spheres)
        self.frames = tuple(sphere.frame for sphere in self.spheres)
        self.travel = SphereTravel(model, self.frames)
        self.speed_bound = np.tile(model.velocity_limit @ self.travel.levers, 2)  # per row [m/s]
        self.computed = np.zeros(0, dtype=int)  # rows of the last step with a Jacobian
        self.limits = limits.check()
        self.radii = np.array([sphere.radius for sphere in self.spheres])
        self.person: PersonPose | None = None
        self.pose_age = 0.0
        self.handing: frozenset[str] = frozenset()
        self.distances = np.zeros(0)
        self.minimum = np.zeros(0)  # protective distance for a robot at rest, per row
        self.reaction = 0.0
        self.nearest: float | None = None  # the smallest ``distances - minimum`` [m]
        self.jacobian = np.zeros((0, 0))  # the rows of the last step: rate of each distance
        self._handing = np.zeros(2 * len(self.spheres), dtype=bool)  # rows of handing arms
        arm_joints = np.zeros((len(self.spheres), model.size), dtype=bool)
        for index, sphere in enumerate(self.spheres):
            arm_joints[index, model.arm_indices(sphere.arm)] = True
        self._row_joints = np.tile(arm_joints, (2, 1))  # each row's arm's joints
        self._braking: np.ndarray | None = None

    def see(
        self, person: PersonPose | None, pose_age: float = 0.0, handing: Collection[str] = ()
    ) -> None:
        """The person for the next steps (None: no person tracked), their pose's age [s], and
        the arms in a handover."""
        if not pose_age >= 0.0:
            raise ControlTaskError(f"separation task: pose age {pose_age} s must be >= 0")
        self.person = person
        self.pose_age = pose_age
        handing = frozenset(handing)
        if handing != self.handing:
            self.handing = handing
            self._handing = np.array(
                [sphere.distal and sphere.arm in handing for sphere in self.spheres] * 2
            )

    def limit_speeds(self, joint_speeds: np.ndarray) -> None:
        """Bounds the spheres' speeds in the next step from a bound on each joint's speed
        [rad/s] (the last velocity widened by the acceleration limits): a sphere moves at
        most ``sum_j joint_speed_j * L_j`` (:class:`SphereTravel`)."""
        self.speed_bound = np.tile(joint_speeds @ self.travel.levers, 2)

    def rows(self, model: RobotModel, dt: float) -> TaskRows:
        person = self.person
        if person is None:
            self.distances, self.minimum, self.nearest = np.zeros(0), np.zeros(0), None
            self.jacobian, self.computed = np.zeros((0, model.size)), np.zeros(0, dtype=int)
            self._braking = None
            return inactive_rows(model.size)
        limits = self.limits
        points = model.frame_positions(self.frames)
        self.reaction = limits.reaction_time + self.pose_age
        # both parts at once (part, sphere, axis): the hand's sphere is a capsule of length 0
        starts = np.array((person.palm, person.elbow))
        axes = np.array((np.zeros(3), person.wrist - person.elbow))
        lengths = np.einsum("pj,pj->p", axes, axes)
        relative = points[None, :, :] - starts[:, None, :]
        along = np.einsum("pkj,pj->pk", relative, axes) / np.maximum(lengths, 1e-12)[:, None]
        np.clip(along, 0.0, 1.0, out=along)
        offset = relative - along[:, :, None] * axes[:, None, :]
        norm = np.sqrt(np.einsum("pkj,pkj->pk", offset, offset))
        normal = (offset / np.maximum(norm, 1e-9)[:, :, None]).reshape(-1, 3)
        part_radii = np.array((person.hand_radius, person.forearm_radius))
        distance = (norm - self.radii[None, :] - part_radii[:, None]).ravel()
        velocities = (
            person.palm_velocity,
            person.palm_velocity,
            person.elbow_velocity,
            person.wrist_velocity,
        )
        if not limits.measured_speed or any(velocity is None for velocity in velocities):
            human_speed = np.full(distance.shape, limits.human_speed)
        else:
            ends = np.array(velocities).reshape(2, 2, 3)  # part, (start, end), axis
            velocity = ends[:, None, 0, :] + along[:, :, None] * (ends[:, 1] - ends[:, 0])[:, None]
            speed = np.einsum("kj,kj->k", velocity.reshape(-1, 3), normal)  # towards the sphere
            human_speed = np.maximum(speed, 0.0) + limits.human_speed_margin
        self.distances = distance
        self.minimum = human_speed * (self.reaction + limits.stopping_time) + limits.distance_terms
        self.nearest = float(np.min(distance - self.minimum))
        allowed = np.maximum(
            (distance - self.minimum) / (self.reaction + limits.stopping_time / 2.0), 0.0
        )
        if self.handing:
            allowed = np.where(self._handing, np.maximum(allowed, limits.handover_speed), allowed)
        if limits.contact_speed > 0.0:
            np.maximum(allowed, limits.contact_speed, out=allowed)
        count = len(self.frames)
        computed = np.flatnonzero(allowed < self.speed_bound)
        self.computed = computed
        self._braking = None
        if not computed.size:
            self.jacobian = np.zeros((0, model.size))
            return inactive_rows(model.size)
        rows = np.empty((computed.size, model.size))
        for row, index in enumerate(computed.tolist()):
            rows[row] = normal[index] @ model.frame(self.frames[index % count]).jacobian[:3]
        self.jacobian = rows
        max_rate = np.abs(rows) @ model.velocity_limit
        bound = allowed[computed]
        active = (bound < max_rate) & (max_rate > 1e-9)
        if active.any():
            self._braking = self._row_joints[computed[active]].any(axis=0)
        return TaskRows(rows, -bound, np.full(computed.size, np.inf), active.astype(float))

    def braking(self) -> np.ndarray | None:
        """The joints of the arms with an active row in the last :meth:`rows` (None: no
        row active)."""
        return self._braking

    def error(self, model: RobotModel) -> np.ndarray:
        """Per sphere and part: how far the separation is below the protective distance of
        a robot at rest [m] (0 where it is not), as of the last :meth:`rows`."""
        return np.minimum(self.distances - self.minimum, 0.0)

    def approach_speeds(self, velocity: np.ndarray) -> np.ndarray:
        """Each row's speed of the sphere towards the person at joint velocity ``velocity``
        [rad/s], as of the last :meth:`rows` [m/s]; NaN for rows that could not bind (their
        allowed speed is above any the sphere can reach)."""
        speeds = np.full(self.distances.shape, np.nan)
        speeds[self.computed] = -(self.jacobian @ velocity)
        return speeds

    def violations(self, velocity: np.ndarray) -> int:
        """Rows of the last :meth:`rows` whose separation is below the protective distance
        while the sphere moves towards the person at joint velocity ``velocity`` [rad/s]
        (the hand of an arm in a handover, power and force limited, excepted, and with a
        ``contact_speed`` any row approaching no faster; a row that could not bind cannot be
        below it)."""
        if not self.computed.size:
            return 0
        towards = np.maximum(-(self.jacobian @ velocity), 0.0)
        rows = self.computed
        distance = self.minimum[rows] + towards * (self.reaction + self.limits.stopping_time / 2.0)
        below = (towards > 1e-6) & (self.distances[rows] < distance - 1e-9) & ~self._handing[rows]
        if self.limits.contact_speed > 0.0:
            below &= towards > self.limits.contact_speed + 1e-9
        return int(np.count_nonzero(below))
