"""The screwing cooperation end to end: router, every service and the simulated human, as
real processes, through ``tandem demo``."""

from __future__ import annotations

from pathlib import Path

import pytest

from support.bus import health
from support.demo import run_demo
from support.router import wait_for
from tandem.bus import Bus
from tandem.config import BusConfig
from tandem.inject import inject_gesture
from tandem.messages import TOPICS


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["kinematic", "mujoco"])
def test_optimal_order(tmp_path: Path, backend: str) -> None:
    separations: list[object] = []

    def watch_the_separation(config: BusConfig) -> None:
        """The controller's separation from the person, from its status, until it has one."""
        with Bus("separation", config) as bus:
            wait_for(lambda: separations.append(health(bus, "controller", "separation_m")) or
                     separations[-1] is not None, 240.0, 0.5)  # fmt: skip

    code, summary, log = run_demo(tmp_path, "--backend", backend, during=watch_the_separation)
    assert code == 0, log[-4000:]
    # the controller monitored the person the demo's person process published
    assert separations and isinstance(separations[-1], float), separations
    assert summary["solved"] is True
    assert summary["plan_executed"] == ["h8", "h4", "h2", "h1"]
    assert summary["modes"][0] == "normal" and "null" not in summary["modes"]
    assert summary["human_actions"] == ["pick_up", "screwing", "put_down"]
    statuses = [command["status"] for command in summary["robot_commands"]]
    # a step may fail once on a starved machine (stale joint state) and succeed on its retry
    assert statuses.count("failed") <= 2 and set(statuses) <= {"succeeded", "failed"}, summary
    assert all("stale" in c["reason"] for c in summary["robot_commands"] if c["status"] == "failed")
    plate = summary["object_positions"]["plate"]
    assert plate[1] > 0.2, plate  # from the right of the table (y = -0.30) to its final place
    assert summary["gesture_to_command_ms_median"] is not None


@pytest.mark.slow
@pytest.mark.parametrize(
    ("backend", "sim_time"),
    [("kinematic", True), ("mujoco", False)],
    ids=["kinematic", "mujoco-wall"],
)
def test_human_takes_the_h5_branch(tmp_path: Path, backend: str, sim_time: bool) -> None:
    # after h8, PickUp fits h4 and h5 (ambiguous); PutDown then commits to h5. The planner
    # expects the cheaper h4's pick-up (the driver): the person chooses h5's (the screw).
    # On MuJoCo the cell runs on the wall clock, as with a real robot; elsewhere on its own.
    code, summary, log = run_demo(
        tmp_path,
        *("--backend", backend),
        *("--human-sequence", "PickUp@h5,PutDown,PickUp,Screwing,PutDown"),
        sim_time=sim_time,
    )
    assert code == 0, log[-4000:]
    assert summary["solved"] is True
    assert summary["plan_executed"] == ["h8", "h5", "h3", "h2", "h1"]
    assert "ambiguous" in summary["modes"]


@pytest.mark.slow
def test_a_spurious_gesture_waits_in_null_mode_and_the_task_goes_on(tmp_path: Path) -> None:
    """A gesture the person never made (a recogniser's insertion: a screwing once the person
    has put the driver down, while the robot finishes) puts the robot in null mode for the
    task's wait; then the robot goes on and the task is solved as planned."""

    def insert_a_screwing(config: BusConfig) -> None:
        with Bus("spurious", config) as bus:
            labels: list[str] = []
            bus.subscribe(TOPICS.gesture, lambda gesture, key: labels.append(gesture.label))
            if wait_for(lambda: labels[-1:] == ["put_down"], 240.0, 0.05):
                inject_gesture(config, "screwing", 0.9, "operator")

    code, summary, log = run_demo(tmp_path, "--backend", "kinematic", during=insert_a_screwing)
    assert code == 0, log[-4000:]
    assert summary["solved"] is True
    assert summary["modes"][:4] == ["normal", "ambiguous", "normal", "null"], summary["modes"]
    assert summary["plan_executed"] == ["h8", "h4", "h2", "h1"]
    assert summary["human_actions"] == ["pick_up", "screwing", "put_down", "screwing"]


@pytest.mark.slow
def test_wrong_sequence_ends_with_a_clear_report(tmp_path: Path) -> None:
    code, summary, log = run_demo(
        tmp_path, "--backend", "kinematic", "--human-sequence", "Screwing", timeout_s=300
    )
    assert code == 1, log[-4000:]
    assert summary["solved"] is False
    assert "the plan waits for" in summary["error"]


def test_unknown_action_in_the_sequence_is_refused(tmp_path: Path) -> None:
    code, _, log = run_demo(tmp_path, "--human-sequence", "PickUp,Dance", timeout_s=60)
    assert code == 2
    assert "entry 2 'Dance': not a human action of the task" in log


@pytest.mark.slow
def test_the_same_person_and_seed_give_the_same_run(tmp_path: Path) -> None:
    """Under simulated time, the person's choices and motion follow from the person and the
    seed: the gestures, the plan and the robot's commands come out the same."""
    runs = []
    for index in range(2):
        code, summary, log = run_demo(
            tmp_path / str(index), "--backend", "kinematic", "--seed", "7"
        )
        assert code == 0, log[-4000:]
        runs.append(summary)
    first, second = runs
    for field in ("human_actions", "plan_executed", "modes"):
        assert first[field] == second[field], field
    assert [c["command"] for c in first["robot_commands"]] == [
        c["command"] for c in second["robot_commands"]
    ]
    assert first["makespan_s"] == pytest.approx(second["makespan_s"], abs=0.5)
