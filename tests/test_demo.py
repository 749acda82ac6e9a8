"""The screwing and table cooperations end to end: router, every service and the simulated
human, as real processes, through ``tandem demo``."""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

from support.bus import health
from support.demo import run_demo
from support.router import wait_for
from tandem.baxter import GRIPPERS
from tandem.bus import Bus
from tandem.config import BusConfig
from tandem.human import HAND
from tandem.human.handover_film import handover_task
from tandem.inject import inject_gesture
from tandem.messages import TOPICS, WorldObjects
from tandem.planner import find_task

Run = tuple[dict, list[object]]
"""A demo's summary, and the controller's separations from the person seen meanwhile."""


def run_watching_the_separation(tmp_path: Path, *arguments: str) -> Run:
    """A demo run (it must succeed), watching the controller's separation from the person in
    its status until it has one."""
    separations: list[object] = []

    def watch_the_separation(config: BusConfig) -> None:
        with Bus("separation", config) as bus:
            wait_for(lambda: separations.append(health(bus, "controller", "separation_m")) or
                     separations[-1] is not None, 240.0, 0.5)  # fmt: skip

    code, summary, log = run_demo(tmp_path, *arguments, during=watch_the_separation)
    assert code == 0, log[-4000:]
    return summary, separations


@pytest.fixture(scope="module")
def seeded_runs(tmp_path_factory: pytest.TempPathFactory) -> list[Run]:
    """Two kinematic demos of the same person and seed, under simulated time."""
    return [
        run_watching_the_separation(
            tmp_path_factory.mktemp(f"seeded{index}"), "--backend", "kinematic", "--seed", "7"
        )
        for index in range(2)
    ]


def check_the_optimal_order(summary: dict, separations: list[object]) -> None:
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
def test_optimal_order_on_the_kinematic_backend(seeded_runs: list[Run]) -> None:
    check_the_optimal_order(*seeded_runs[0])


@pytest.mark.slow
def test_optimal_order_on_mujoco(tmp_path: Path) -> None:
    check_the_optimal_order(*run_watching_the_separation(tmp_path, "--backend", "mujoco"))


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["kinematic", "mujoco"])
def test_human_takes_the_h5_branch(tmp_path: Path, backend: str) -> None:
    # after h8, PickUp fits h4 and h5 (ambiguous); PutDown then commits to h5. The planner
    # expects the cheaper h4's pick-up (the driver): the person chooses h5's (the screw).
    code, summary, log = run_demo(
        tmp_path,
        *("--backend", backend),
        *("--human-sequence", "PickUp@h5,PutDown,PickUp,Screwing,PutDown"),
    )
    assert code == 0, log[-4000:]
    assert summary["solved"] is True
    assert summary["plan_executed"] == ["h8", "h5", "h3", "h2", "h1"]
    assert "ambiguous" in summary["modes"]
    # the screw the person put in the plate's hole is there; on the kinematic backend the
    # driver drives it fully in (on MuJoCo the welded driver's tip lags the hand: it turns
    # the screw little, docs/human.md)
    seated = summary["objects_seated"]["screw"]
    assert seated["attached_to"] == "plate", seated
    if backend == "kinematic":
        assert seated["driven"] == 1.0, seated
    screw, plate = (np.array(summary["object_positions"][name]) for name in ("screw", "plate"))
    hole = math.hypot(0.04, 0.005 - 0.015 * seated["driven"])  # the seat on the plate, sunk
    assert abs(float(np.linalg.norm(screw - plate)) - hole) < 0.01, (screw, plate)


TABLE_RUNS = {
    # the robot alone (the authors' optimum): both legs connected directly
    "robot-alone": ("", ["h0", "h2", "h7", "h31"], [], {"leg1": 0.0, "leg2": 0.0}),
    # the person takes leg 1 as soon as the tabletop is in place, as the robot sets off for
    # it: the robot stops, and the person sets the leg in its slot and screws it in by hand
    "leg1-alone": (
        "PickUpLeg1@h5_human,ScrewLeg1",
        ["h0", "h5_human", "h7", "h31"],
        ["pick_up", "put_down", "screwing"],
        {"leg1": 1.0, "leg2": 0.0},
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("run", "backend"),
    [("robot-alone", "kinematic"), ("leg1-alone", "kinematic"), ("leg1-alone", "mujoco")],
)
def test_the_table_assembly_with_and_without_the_person(
    tmp_path: Path, run: str, backend: str
) -> None:
    """The table task end to end (the kinematic backend under simulated time, MuJoCo on the
    wall clock): the legs end in their slots on the assembled tabletop, a leg the person
    connected screwed fully in."""
    sequence, plan, gestures, driven = TABLE_RUNS[run]
    code, summary, log = run_demo(
        tmp_path,
        *("--task", "table", "--backend", backend, "--human-sequence", sequence),
        sim_time=backend == "kinematic",
    )
    assert code == 0, log[-4000:]
    assert summary["solved"] is True
    assert summary["plan_executed"] == plan
    assert summary["human_actions"] == gestures
    assert "null" not in summary["modes"]
    cancelled = [c for c in summary["robot_commands"] if c["status"] == "cancelled"]
    assert len(cancelled) == (1 if gestures else 0), summary["robot_commands"]
    seated = summary["objects_seated"]
    for leg, fraction in driven.items():
        assert seated[leg]["attached_to"] == "tabletop", seated
        assert seated[leg]["driven"] == pytest.approx(fraction, abs=1e-6), seated
    assert summary["object_positions"]["tabletop"] == pytest.approx([0.78, 0.0, -0.19], abs=0.01)


Holding = tuple[str | None, str | None]
"""Who holds an object, and what it is fastened to."""


def watching(name: str, holdings: list[Holding]) -> Callable[[BusConfig], None]:
    """A ``during`` of :func:`run_demo` that appends to ``holdings`` every change of who holds
    object ``name`` and what it is fastened to, as ``world/objects`` says."""

    def watch(config: BusConfig) -> None:
        def seen(world: WorldObjects, key: str) -> None:
            pose = next(pose for pose in world.objects if pose.name == name)
            if not holdings or holdings[-1] != (pose.held_by, pose.attached_to):
                holdings.append((pose.held_by, pose.attached_to))

        with Bus(f"watch-{name}", config) as bus:
            bus.subscribe(TOPICS.world_objects, seen)
            threading.Event().wait(400.0)

    return watch


def run_a_handover(tmp_path: Path, task: Path, sequence: str) -> tuple[dict, list[Holding]]:
    """A kinematic demo of ``task`` with one handover (it must succeed, and solve the task),
    watching leg 1: the summary, and the leg's holdings."""
    holders: list[Holding] = []
    code, summary, log = run_demo(
        tmp_path,
        *("--task", str(task), "--backend", "kinematic", "--human-sequence", sequence),
        during=watching("leg1", holders),
    )
    assert code == 0, log[-4000:]
    assert summary["solved"] is True
    handovers = [c for c in summary["robot_commands"] if c["command"] == "handover"]
    assert [c["status"] for c in handovers] == ["succeeded"], summary["robot_commands"]
    return summary, holders


@pytest.mark.slow
def test_the_robot_hands_a_leg_to_the_person(tmp_path: Path) -> None:
    """The table task with the robot's own ways for leg 1 made dear (as the handover film
    runs it): the left arm brings leg 1 to the middle pose and hands it over at the person's
    hand; the person takes it, seats it and screws it in. Watched on ``world/objects``: the
    leg goes from the gripper straight to the hand (never free in between, so never dropped),
    and is free again only once seated on the tabletop, where it stays."""
    summary, holders = run_a_handover(tmp_path, handover_task(tmp_path), "ScrewLeg1")
    assert summary["plan_executed"] == ["h0", "h1", "h4_human", "h7", "h31"]
    assert summary["objects_seated"]["leg1"] == {"attached_to": "tabletop", "driven": 1.0}
    # taken up, handed over, seated; then held again at its handle to screw it in
    gripper = (GRIPPERS["left"], None)
    assert holders[:4] == [(None, None), gripper, (HAND, None), (None, "tabletop")], holders
    assert all(attached == "tabletop" for _, attached in holders[3:]), holders
    assert holders[-1] == (None, "tabletop"), holders


@pytest.mark.slow
def test_the_person_hands_a_leg_to_the_robot(tmp_path: Path) -> None:
    """The four-leg table with leg 1's other ways made dear: the left arm waits at the middle
    pose (h21); the person picks leg 1 up and hands it over there (h25_human: the robot's
    ``handover`` from the person); the arm connects it (h3). The leg goes from the hand
    straight to the gripper, and ends seated on the tabletop."""
    task = yaml.safe_load(find_task("table4").read_text())
    for hyperarc in task["hyperarcs"]:
        if hyperarc["name"] in ("h1", "h2", "h5_human"):
            hyperarc["cost"] = 10
    path = tmp_path / "table4.yaml"
    path.write_text(yaml.safe_dump(task, sort_keys=False))
    summary, holders = run_a_handover(tmp_path, path, "PickUpLeg1")
    assert summary["plan_executed"][:4] == ["h0", "h21", "h25_human", "h3"], summary
    gripper = (GRIPPERS["left"], None)
    assert holders == [(None, None), (HAND, None), gripper, (None, "tabletop")], holders
    assert summary["objects_seated"]["leg1"]["attached_to"] == "tabletop", summary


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
def test_a_sequence_that_stops_short_ends_with_a_clear_report(tmp_path: Path) -> None:
    """The person picks up the screw and does nothing more: once nothing happened for the
    demo's stall time, the demo fails saying where the planner is and what it waits for (the
    pick-up fits both branches: the driver's and the screw's)."""
    code, summary, log = run_demo(
        tmp_path, "--backend", "kinematic", "--human-sequence", "PickUp@h5", timeout_s=300
    )
    assert code == 1, log[-4000:]
    assert summary["solved"] is False
    assert summary["human_actions"] == ["pick_up"]
    assert "nothing happened for 30 s" in summary["error"], summary["error"]
    assert summary["error"].endswith(
        "mode ambiguous (pick_up by human fits h4 or h5); "
        "the plan waits for Screwing by human (h4), PutDown by human (h5)"
    ), summary["error"]


def test_unknown_action_in_the_sequence_is_refused(tmp_path: Path) -> None:
    code, _, log = run_demo(tmp_path, "--human-sequence", "PickUp,Dance", timeout_s=60)
    assert code == 2
    assert "entry 2 'Dance': not a human action of the task" in log


@pytest.mark.slow
def test_the_same_person_and_seed_give_the_same_run(seeded_runs: list[Run]) -> None:
    """Under simulated time, the person's choices and motion follow from the person and the
    seed: the gestures, the plan and the robot's commands come out the same."""
    runs = [summary for summary, _ in seeded_runs]
    first, second = runs
    for field in ("human_actions", "plan_executed", "modes"):
        assert first[field] == second[field], field
    # a step offered again (its command a step or two later in cell time, as messages between
    # the planner and the controller are not held by the lockstep) counts once
    commands = [
        [name for name, _ in itertools.groupby(c["command"] for c in run["robot_commands"])]
        for run in runs
    ]
    assert commands[0] == commands[1], [run["robot_commands"] for run in runs]
    # the person finishes an idle move (0.5-1.2 s) that began as their turn came (docs/sim-time.md)
    assert first["makespan_s"] == pytest.approx(second["makespan_s"], abs=1.5)
