"""Helpers of the controller tests: the service's control step (:class:`ControlLoop`) closed
on the sim's kinematic backend, in process (no bus), with a clock that advances one control
period per step.
"""

from __future__ import annotations

import numpy as np

from tandem.controller import (
    Arrival,
    Cell,
    ControlLoop,
    ControlStep,
    DaqpSolver,
    ReachWorker,
    Report,
)
from tandem.messages import FINAL_STATUSES, RobotCommand
from tandem.sim import create_backend

PERIOD_S = 0.002


class Loop:
    """The library's control step against the real kinematic backend: every step gives it
    the backend's joint state and objects as just arrived, sends its joint command and
    steps the backend by ``interval_s`` (one period, unless the loop is to run late)."""

    def __init__(
        self,
        reach: ReachWorker | None = None,
        scene: str | None = None,
        interval_s: float = PERIOD_S,
    ) -> None:
        self.backend = create_backend("kinematic", *(() if scene is None else (scene,)))
        self.cell = Cell(self.backend.describe())
        self.control = ControlLoop(self.cell, DaqpSolver(), PERIOD_S, reach=reach)
        self.model = self.control.model
        self.controller = self.control.controller
        self.commander = self.control.commander
        self.interval_s = interval_s
        self.now = 0.0
        self.reports: list[Report] = []
        self.max_speed_ratio = 0.0
        self.max_acceleration_ratio = 0.0  # of the commanded velocities' steps, over the
        # acceleration limit (the stop deceleration for a stopping joint slowing down)
        self.velocity = np.zeros(self.model.size)

    def q(self) -> np.ndarray:
        state = self.backend.joint_state()
        index = {name: i for i, name in enumerate(state.names)}
        return np.array([state.positions[index[joint]] for joint in self.model.joints])

    def step(self, commands: list[RobotCommand] | None = None) -> list[Report]:
        state = Arrival(self.backend.joint_state(), self.now)
        output = self.control.step(self.now, state, self.backend.world_objects(), commands or [])
        self.apply(output)
        self.backend.step(self.interval_s)
        self.now += self.interval_s
        return output.reports

    def apply(self, output: ControlStep) -> None:
        """Records the step's feedback and sends its joint command to the backend."""
        assert output.failure is None and output.bad_state is None, output
        assert output.command is not None, output
        velocity = np.array(output.command.velocities)
        self.max_speed_ratio = max(
            self.max_speed_ratio, float(np.max(np.abs(velocity) / self.model.velocity_limit))
        )
        ratios = self.controller.acceleration.ratios(velocity, self.velocity, self.interval_s)
        self.max_acceleration_ratio = max(self.max_acceleration_ratio, float(np.max(ratios)))
        self.velocity = velocity
        self.backend.command(output.command)
        self.reports += output.reports

    def run(self, command: RobotCommand, limit_s: float = 20.0) -> list[Report]:
        """Sends ``command`` and steps until it is over; returns its reports."""
        self.step([command])
        for _ in range(int(limit_s / self.interval_s)):
            if self.final(command.id) is not None:
                break
            self.step()
        return [report for report in self.reports if report.id == command.id]

    def final(self, command_id: str) -> Report | None:
        for report in self.reports:
            if report.id == command_id and report.status in FINAL_STATUSES:
                return report
        return None
