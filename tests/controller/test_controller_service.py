"""The controller service as a real process, against the sim's kinematic backend process."""

from __future__ import annotations

import signal
import subprocess
import threading
import time

import msgpack
import pytest

from support.router import Router, wait_for
from tandem.bus import Bus
from tandem.messages import TOPICS, JointCommand, RobotCommand, RobotFeedback, ServiceStatus

pytestmark = pytest.mark.slow


class Cell:
    """Stands in for the planner: sends commands, records feedback and joint commands."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self.feedback: list[RobotFeedback] = []
        self.joint_commands: list[tuple[float, JointCommand]] = []
        self.lock = threading.Lock()
        self.commands = bus.publisher(TOPICS.robot_command)
        bus.subscribe(TOPICS.robot_feedback, lambda m, k: self.feedback.append(m))
        bus.subscribe(TOPICS.joint_command, self._on_joint_command)

    def _on_joint_command(self, command: JointCommand, key: str) -> None:
        with self.lock:
            self.joint_commands.append((time.monotonic(), command))
            del self.joint_commands[:-2000]

    def send(self, **fields) -> None:
        self.commands.put(RobotCommand(**fields))

    def statuses(self, command_id: str) -> list[str]:
        return [f.status for f in self.feedback if f.id == command_id]

    def final(self, command_id: str, timeout_s: float = 30.0) -> RobotFeedback | None:
        done = ("succeeded", "failed", "cancelled")
        wait_for(lambda: any(s in done for s in self.statuses(command_id)), timeout_s)
        return next((f for f in self.feedback if f.id == command_id and f.status in done), None)

    def status(self, service: str) -> ServiceStatus:
        replies = self.bus.query(TOPICS.status, 2.0, service=service)
        assert len(replies) == 1 and isinstance(replies[0][1], ServiceStatus), replies
        return replies[0][1]


def stop(process: subprocess.Popen[str]) -> str:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
    return process.communicate()[1]


@pytest.fixture
def running(router: Router):
    """Router, kinematic sim and controller processes, and a planner stand-in."""
    sim = router.spawn("-m", "tandem.sim", "--backend", "kinematic", "--headless")
    controller = router.spawn("-m", "tandem.controller")
    try:
        with Bus("cell", router.config) as bus:
            cell = Cell(bus)
            assert wait_for(lambda: {"sim", "controller"} <= set(bus.alive(0.5)), 30.0)
            assert wait_for(lambda: cell.status("controller").health["stale"] is False, 20.0)
            yield cell, sim, controller
    finally:
        for process in (controller, sim):
            if process.poll() is None:
                process.send_signal(signal.SIGCONT)
        errors = stop(controller)
        stop(sim)
        assert controller.returncode == 0, errors


def test_commands_run_to_success_on_the_kinematic_backend(running) -> None:
    cell, _, _ = running
    for index, (name, pose, obj) in enumerate(
        [
            ("position", "plate_approach", None),
            ("position", "plate_pregrasp", None),
            ("grasp", None, "plate"),
            ("position", "plate_lift", None),
        ]
    ):
        cell.send(id=f"s{index}", command=name, arm="right", pose=pose, object=obj, timeout_s=20.0)
        final = cell.final(f"s{index}")
        assert final is not None and final.status == "succeeded", cell.feedback
        assert cell.statuses(f"s{index}") == ["accepted", "running", "succeeded"]
        assert final.stamp > 0.0  # backend time
    health = cell.status("controller").health
    assert health["qp_failures"] == 0.0 and health["rate_hz"] > 0
    sim = cell.status("sim").health
    assert sim["rejected_commands"] == 0.0 and sim["deadman_holds"] == 0.0
    with cell.lock:
        sent = [command for _, command in cell.joint_commands[-200:]]
    assert all(len(command.names) == 14 for command in sent)


def test_rejections_resends_and_bad_payloads_change_nothing(running, router: Router) -> None:
    cell, _, _ = running
    cell.send(id="bad", command="position", arm="left", pose="moon")
    final = cell.final("bad", 10.0)
    assert final is not None and final.status == "failed" and "unknown pose 'moon'" in final.reason
    cell.send(id="bad", command="position", arm="left", pose="moon")  # re-sent: re-reported
    assert wait_for(lambda: cell.statuses("bad") == ["failed", "failed"], 10.0)
    key = f"{router.config.prefix}/robot/command"
    raw = cell.bus.session.declare_publisher(key)
    nan_target = {
        "v": 1,
        "id": "nan",
        "command": "position",
        "arm": "left",
        "object": None,
        "pose": None,
        "target": [float("nan"), 0, 0, 1, 0, 0, 0],
        "timeout_s": None,
    }
    raw.put(msgpack.packb(nan_target))
    assert wait_for(lambda: cell.status("controller").errors.get(key, 0) == 1, 10.0)
    assert cell.statuses("nan") == []
    raw.undeclare()


def test_stale_joint_state_zeroes_the_command_and_fails_the_action(running) -> None:
    cell, sim, _ = running
    cell.send(id="long", command="position", arm="right", pose="retreat", timeout_s=60.0)
    assert wait_for(lambda: "running" in cell.statuses("long"), 10.0)
    time.sleep(0.3)
    sim.send_signal(signal.SIGSTOP)  # the backend freezes: no joint state any more
    try:
        final = cell.final("long", 10.0)
        assert final is not None and final.status == "failed"
        assert "joint state stale" in final.reason
        time.sleep(0.2)
        with cell.lock:
            latest = cell.joint_commands[-1][1]
        assert all(v == 0.0 for v in latest.velocities)
        cell.send(id="while-stale", command="position", arm="right", pose="plate_approach")
        rejected = cell.final("while-stale", 10.0)
        assert rejected is not None and "stale" in rejected.reason
    finally:
        sim.send_signal(signal.SIGCONT)
    assert wait_for(lambda: cell.status("controller").health["stale"] is False, 10.0)
    cell.send(id="after", command="position", arm="right", pose="plate_approach", timeout_s=20.0)
    after = cell.final("after")
    assert after is not None and after.status == "succeeded", cell.feedback
