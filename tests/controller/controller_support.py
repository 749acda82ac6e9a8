"""Helpers of the controller tests: the commander closed-loop on the sim's kinematic backend,
in process (no bus), with a clock that advances one control period per step."""

from __future__ import annotations

import numpy as np

from tandem.controller import (
    Cell,
    Commander,
    DaqpSolver,
    DualArmController,
    ReachChecker,
    Report,
    RobotModel,
    Snapshot,
)
from tandem.messages import HumanHand, JointCommand, RobotCommand
from tandem.sim.service import create_backend

PERIOD_S = 0.002


class Loop:
    """The service's control step, without the bus, against the real kinematic backend."""

    def __init__(self) -> None:
        self.backend = create_backend("kinematic")
        self.cell = Cell(self.backend.describe())
        self.model = RobotModel()
        self.controller = DualArmController(self.model, DaqpSolver(), self.cell.table_height)
        self.commander = Commander(
            self.controller, self.cell, ReachChecker(DaqpSolver(), self.cell.table_height)
        )
        self.now = 0.0
        self.reports: list[Report] = []
        self.max_speed_ratio = 0.0

    def q(self) -> np.ndarray:
        state = self.backend.joint_state()
        index = {name: i for i, name in enumerate(state.names)}
        return np.array([state.positions[index[joint]] for joint in self.model.joints])

    def step(self, commands: list[RobotCommand] | None = None) -> list[Report]:
        state = self.backend.joint_state()
        objects = {item.name: item for item in self.backend.world_objects().objects}
        snapshot = Snapshot(self.q(), state.grippers, objects, self.now)
        reports = self.commander.step(snapshot, commands or [])
        velocity = self.controller.step(snapshot.q, PERIOD_S).velocity
        self.max_speed_ratio = max(
            self.max_speed_ratio, float(np.max(np.abs(velocity) / self.model.velocity_limit))
        )
        self.backend.command(
            JointCommand(
                stamp=state.stamp,
                names=self.model.joints,
                velocities=tuple(float(v) for v in velocity),
                grippers=dict(self.commander.closure),
            )
        )
        self.backend.step(PERIOD_S)
        self.now += PERIOD_S
        self.reports += reports
        return reports

    def run(self, command: RobotCommand, limit_s: float = 20.0) -> list[Report]:
        """Sends ``command`` and steps until it is over; returns its reports."""
        self.step([command])
        for _ in range(int(limit_s / PERIOD_S)):
            if self.final(command.id) is not None:
                break
            self.step()
        return [report for report in self.reports if report.id == command.id]

    def final(self, command_id: str) -> Report | None:
        for report in self.reports:
            if report.id == command_id and report.status in ("succeeded", "failed", "cancelled"):
                return report
        return None

    def hand(self, action: HumanHand) -> None:
        self.backend.human_hand(action)
