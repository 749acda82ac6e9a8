"""The protective separation distance of speed and separation monitoring (ISO/TS 15066)."""

from __future__ import annotations

import math
from typing import NamedTuple

from .errors import ControlTaskError

__all__ = [
    "DEFAULT_SEPARATION",
    "SeparationLimits",
    "power_force_limited_speed",
    "protective_distance",
]


class SeparationLimits(NamedTuple):
    """Parameters of the protective separation distance, ISO/TS 15066:2016 clause 5.5.4.2.3
    (formula 1) with the speeds held over the reaction and stopping times:

        S_p = v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + C + Z_d + Z_r

    with ``v_h`` the person's speed towards the robot, ``v_r`` the robot's speed towards the
    person, and the robot's stopping distance ``v_r T_s / 2`` (constant deceleration).

    Attributes:
        human_speed: ``v_h`` when the person's speed is not measured (the first pose, a gap in
            the poses, or ``measured_speed`` off) [m/s]: 1.6, the standard's value for an
            unmonitored operator.
        measured_speed: Use the person's measured speed towards the robot (plus
            ``human_speed_margin``); off, ``human_speed`` always (larger distances, but a
            person who suddenly speeds up cannot come inside them).
        human_speed_margin: Added to the measured speed towards the robot [m/s]: tracking
            noise, and the person speeding up within the reaction time.
        reaction_time: ``T_r`` without the pose's age [s]: the tracker's latency and one
            control period; the age of the pose in use is added at every step.
        stopping_time: ``T_s``, the robot's stopping time [s] (on a real cell, measured as in
            ISO 10218-1 annex B; Baxter's arms stop from the pose task's speed cap in about
            0.15 s).
        intrusion: ``C``, how far the person reaches beyond the tracked spheres and capsules
            (fingers) [m].
        sensing_uncertainty: ``Z_d``, the position uncertainty of the person's pose [m].
        robot_uncertainty: ``Z_r``, the position uncertainty of the robot's points [m].
        handover_speed: Cap on the speed towards the person's hand and forearm of the hand of
            an arm in a handover [m/s]: a handover ends in contact, so near the person it is
            power and force limited (ISO/TS 15066 clause 5.5.5) instead of stopped.
        contact_speed: Power and force limiting for the whole robot, an option [m/s]: when
            > 0, every sphere may approach the person at up to this speed whatever the
            distance, so that the robot meets a person in its way at no more than it instead
            of stopping short (:func:`power_force_limited_speed` gives it for a body region);
            0, the default: separation monitoring alone.

    Raises:
        ControlTaskError: On a negative, infinite or NaN parameter, or a zero speed.
    """

    human_speed: float = 1.6
    measured_speed: bool = True
    human_speed_margin: float = 0.25
    reaction_time: float = 0.05
    stopping_time: float = 0.15
    intrusion: float = 0.02
    sensing_uncertainty: float = 0.02
    robot_uncertainty: float = 0.01
    handover_speed: float = 0.1
    contact_speed: float = 0.0

    def check(self) -> SeparationLimits:
        """These limits, if usable; raises ControlTaskError naming the first that is not."""
        for name, value in self._asdict().items():
            if isinstance(value, bool):
                continue
            if not math.isfinite(value) or value < 0.0:
                raise ControlTaskError(f"separation limits: {name} {value} must be >= 0")
        if self.human_speed <= 0.0 or self.reaction_time + self.stopping_time <= 0.0:
            raise ControlTaskError(
                f"separation limits: human_speed {self.human_speed} must be > 0 and"
                " reaction_time + stopping_time > 0"
            )
        return self

    @property
    def distance_terms(self) -> float:
        """``C + Z_d + Z_r`` [m]."""
        return self.intrusion + self.sensing_uncertainty + self.robot_uncertainty


DEFAULT_SEPARATION = SeparationLimits()


def protective_distance(
    human_speed: float, robot_speed: float, pose_age: float, limits: SeparationLimits
) -> float:
    """``S_p`` [m] for the person approaching at ``human_speed`` and the robot at
    ``robot_speed`` [m/s], on a pose ``pose_age`` [s] old."""
    reaction = limits.reaction_time + pose_age
    return (
        human_speed * (reaction + limits.stopping_time)
        + robot_speed * (reaction + limits.stopping_time / 2.0)
        + limits.distance_terms
    )


def power_force_limited_speed(
    max_force: float, stiffness: float, human_mass: float, robot_mass: float
) -> float:
    """The highest speed [m/s] at which a transient contact with a body region of effective
    ``stiffness`` [N/m] and ``human_mass`` [kg] stays under ``max_force`` [N], the robot's
    moving parts having effective ``robot_mass`` [kg]: the contact model of ISO/TS 15066
    annex A, the kinetic energy of the relative motion taken up by the region as a spring,
    ``mu v^2 / 2 = F^2 / (2 k)``, so ``v = F / sqrt(mu k)`` with ``mu`` the reduced mass.
    Take the force, stiffness and mass of the region at risk from the standard's tables.

    Raises:
        ControlTaskError: On a value that is not finite and > 0.
    """
    values = {
        "max_force": max_force,
        "stiffness": stiffness,
        "human_mass": human_mass,
        "robot_mass": robot_mass,
    }
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0.0):
            raise ControlTaskError(f"power and force limiting: {name} {value} must be > 0")
    reduced_mass = 1.0 / (1.0 / human_mass + 1.0 / robot_mass)
    return max_force / math.sqrt(reduced_mass * stiffness)
