"""Reach checks off the control thread: the worker process answers as the check on the
caller's thread does; a command waits for its check while the control step goes on; a
command pending on an arm is superseded by the next one on that arm; the arm that follows a
shared object is checked too."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pinocchio as pin
import pytest
from controller_support import Loop
from plant_support import ScriptedPlant
from test_controller_grippers import both_tabs

from tandem.baxter import ARM_JOINTS
from tandem.controller import (
    Cell,
    InlineReach,
    ProcessReach,
    ReachAnswer,
    ReachCheck,
    ReachJob,
    ReachWorker,
    Report,
    RobotModel,
)
from tandem.messages import RobotCommand
from tandem.sim import create_backend

WAIT_S = 60.0  # the worker's start-up (its imports) on a loaded machine, and the checks


def command(id: str, name: str, arm: str = "right", **fields: object) -> RobotCommand:
    return RobotCommand(id=id, command=name, arm=arm, **fields)  # type: ignore[arg-type]


def answers(worker: ReachWorker, count: int) -> list[ReachAnswer]:
    """Polls ``worker`` until ``count`` answers came (wall clock, up to :data:`WAIT_S`)."""
    found: list[ReachAnswer] = []
    deadline = time.monotonic() + WAIT_S
    while len(found) < count and time.monotonic() < deadline:
        found += worker.poll()
        time.sleep(0.005)
    return found


@pytest.fixture(scope="module")
def cell() -> Cell:
    return Cell(create_backend("kinematic").describe())


def right_check(target: pin.SE3) -> ReachCheck:
    """``target`` for the right arm from its home joints."""
    return ReachCheck("right", target.homogeneous, RobotModel(ARM_JOINTS["right"]).home())


TABLE = Cell(create_backend("kinematic").describe()).table_height
FAR = pin.SE3(np.eye(3), np.array([2.5, 0.0, 0.0]))


def test_the_worker_process_answers_as_the_check_on_the_callers_thread(cell: Cell) -> None:
    near = right_check(cell.pose("right", "plate_approach"))
    far = right_check(FAR)
    jobs = [ReachJob(1, (near, far), False, TABLE), ReachJob(2, (far, near), True, TABLE)]
    inline, worker = InlineReach(), ProcessReach()
    try:
        assert worker.wait_ready(WAIT_S) and worker.ready  # its checker built
        for job in jobs:
            worker.submit(job)
            inline.submit(job)
        assert worker.pending == 2
        found = answers(worker, 2)
    finally:
        worker.close()
    expected = inline.poll()
    assert [answer.ticket for answer in found] == [1, 2]
    assert [[r.reachable for r in a.reaches] for a in found] == [[True, False], [False, True]]
    for answer, same in zip(found, expected, strict=True):
        assert answer.error == ""
        for reach, other in zip(answer.reaches, same.reaches, strict=True):
            assert reach.position_error == pytest.approx(other.position_error, abs=1e-9)
            assert reach.rotation_error == pytest.approx(other.rotation_error, abs=1e-9)


def test_a_worker_whose_process_died_answers_with_the_error_and_starts_again(cell: Cell) -> None:
    worker = ProcessReach()
    try:
        check = right_check(cell.pose("right", "plate_approach"))
        worker.submit(ReachJob(1, (check,), False, TABLE))
        pid = worker.pid
        assert pid is not None
        os.kill(pid, signal.SIGKILL)  # before it answered: its imports alone take longer
        found = answers(worker, 1)
        assert found == [ReachAnswer(1, (), "the reach worker process ended (exit code -9)")]
        assert worker.restarts == 1 and worker.pid != pid
        worker.submit(ReachJob(2, (check,), False, TABLE))
        (again,) = answers(worker, 1)
        assert again.ticket == 2 and again.error == "" and again.reaches[0].reachable
    finally:
        worker.close()


def test_a_command_waits_for_its_check_in_the_worker_while_the_loop_steps(cell: Cell) -> None:
    loop = Loop(reach=ProcessReach())
    try:
        start = loop.q()
        assert loop.step([command("p", "position", pose="plate_approach")]) == []
        assert loop.control.commander.pending == ["p"]
        steps = 0
        deadline = time.monotonic() + WAIT_S
        before = loop.q()
        while not loop.reports and time.monotonic() < deadline:
            before = loop.q()
            loop.step()
            steps += 1
        assert [r.status for r in loop.reports] == ["accepted", "running"], loop.reports
        assert steps > 0  # the loop stepped while the worker checked
        assert np.abs(before - start).max() < 1e-9  # nothing moved before the acceptance
        assert loop.control.commander.pending == []
        for _ in range(10000):
            if loop.final("p") is not None:
                break
            loop.step()
        assert loop.final("p") == Report("p", "succeeded")
    finally:
        loop.control.close()


def test_an_unreachable_target_is_rejected_when_the_worker_answers(cell: Cell) -> None:
    loop = Loop(reach=ProcessReach())
    try:
        target = (2.5, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
        assert loop.step([command("r", "position", target=target)]) == []
        deadline = time.monotonic() + WAIT_S
        while loop.final("r") is None and time.monotonic() < deadline:
            loop.step()
        final = loop.final("r")
        assert final is not None and final.status == "failed", final
        assert final.reason.startswith("rejected: right arm cannot reach the target")
        assert [r.id for r in loop.reports] == ["r"]  # never accepted
    finally:
        loop.control.close()


def test_a_pending_command_is_superseded_by_the_next_one_on_its_arm(cell: Cell) -> None:
    """The second command cancels the pending first, whose check is dropped when it comes;
    the running action goes on until the new one is accepted."""
    loop = Loop(reach=ProcessReach())
    try:
        loop.step([command("a", "position", pose="plate_approach")])
        reports = loop.step([command("b", "position", pose="plate_centre")])
        assert reports == [
            Report("a", "cancelled", "superseded by b before its reach check finished")
        ]
        assert loop.control.commander.pending == ["b"]
        loop.step([command("b", "position", pose="plate_centre")])  # re-sent: no new check
        assert loop.control.commander.pending == ["b"]
        for _ in range(10000):
            if loop.final("b") is not None:
                break
            loop.step()
        statuses = [(r.id, r.status) for r in loop.reports]
        assert statuses == [
            ("a", "cancelled"),
            ("b", "accepted"),
            ("b", "running"),
            ("b", "succeeded"),
        ]
    finally:
        loop.control.close()


def test_stop_cancels_a_pending_command(cell: Cell) -> None:
    loop = Loop(reach=ProcessReach())
    try:
        loop.step([command("a", "position", pose="plate_approach")])
        reports = loop.step([command("s", "stop")])
        assert reports == [
            Report("a", "cancelled", "superseded by s before its reach check finished"),
            Report("s", "succeeded"),
        ]
        worker = loop.control.reach
        assert isinstance(worker, ProcessReach)
        deadline = time.monotonic() + WAIT_S
        while worker.pending and time.monotonic() < deadline:
            loop.step()
        assert worker.pending == 0
        loop.step()
        assert [r.id for r in loop.reports] == ["a", "s"]  # a's answer came and was dropped
    finally:
        loop.control.close()


def test_the_arm_following_a_shared_object_is_checked_too() -> None:
    """Both grippers hold the plate; a target for the left one that would carry the right
    one out of its reach is rejected for the right arm (before, only the left was checked)."""
    plant = ScriptedPlant()
    plant.place("plate", (0.80, 0.0, -0.05))
    plant.sense = both_tabs
    assert plant.run(command("g", "grasp", "both", object="plate"))[-1].status == "succeeded"
    left = plant.gripper("left")
    inside = (*(left.translation + np.array([0.0, 0.0, 0.05])), 0.0, 0.0, 1.0, 0.0)
    reports = plant.run(command("up", "position", "left", target=inside))
    assert reports[-1].status == "succeeded", reports
    far = (*(left.translation + np.array([0.0, 0.45, 0.05])), 0.0, 0.0, 1.0, 0.0)
    reports = plant.run(command("far", "position", "left", target=far), limit_s=0.01)
    assert reports[-1].status == "failed", reports
    assert reports[-1].reason.startswith("rejected: right arm cannot reach"), reports
    alone = plant.commander.reach
    assert isinstance(alone, InlineReach)
    here = plant.model.q[plant.model.arm_indices("left")]
    check = ReachCheck("left", pin.SE3(left.rotation, np.array(far[:3])).homogeneous, here)
    alone.submit(ReachJob(0, (check,), False, TABLE))
    assert alone.poll()[0].reaches[0].reachable  # the left arm alone would reach it
