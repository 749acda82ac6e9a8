"""Faults with real processes on a real router (kinematic backend, real-time pacing): a dead
backend, a dead controller, a restarted router, a network partition between the controller's
host and the backend's, and every service SIGKILLed in turn during ``tandem demo``. What is
checked is the robot's state, from the backend's joint states and object poses, and the
planner's journal; the figures are printed (``pytest -s``) and reported in docs/faults.md."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from support.bus import (
    Recorder,
    describe,
    health,
    service_status,
    start_service,
    stop_services,
)
from support.demo import PIPELINE_PERSON
from support.netns import Partition, PartitionUnavailable
from support.router import Router, wait_for
from tandem.bus import Bus
from tandem.config import BusConfig, loopback_cell
from tandem.launcher import tandem_command
from tandem.messages import FINAL_STATUSES, TOPICS, JointState, RobotCommand, RobotFeedback
from tandem.planner import find_task
from tandem.services import SERVICES
from tandem.sim import DEADMAN_S

TASK = find_task("screwing")


def report(what: str, value_s: float) -> None:
    """Prints a measured figure (``pytest -s`` shows them)."""
    print(f"\n[fault figure] {what}: {value_s * 1e3:.1f} ms", file=sys.stderr)


def record_robot(bus: Bus) -> Recorder:
    """Everything the robot side says, with arrival times [s, monotonic]."""
    return Recorder(
        bus, TOPICS.joint_state, TOPICS.joint_command, TOPICS.robot_feedback, TOPICS.robot_command
    )


def start(router: Router, name: str, *arguments: str) -> subprocess.Popen[str]:
    """``tandem run NAME ARGUMENTS``, its output discarded."""
    return start_service(router, ("-m", "tandem", "run", name, *arguments), quiet=True)


def start_sim(router: Router) -> subprocess.Popen[str]:
    return start(router, "sim", "--backend", "kinematic", "--headless")


@pytest.fixture
def cell(
    router: Router, tmp_path: Path
) -> Iterator[tuple[Recorder, dict[str, subprocess.Popen[str]]]]:
    """Kinematic backend, controller and planner processes (the planner starts the task:
    its first robot steps need no human); a recorder on the bus."""
    processes = {
        "sim": start_sim(router),
        "controller": start(router, "controller"),
        "planner": start(
            router, "planner", "--task", str(TASK), "--journal", str(tmp_path / "journal")
        ),
    }
    try:
        with Bus("watch", router.config) as bus:
            recorder = record_robot(bus)
            assert wait_for(lambda: set(processes) <= set(bus.alive(0.5)), 60.0)
            yield recorder, processes
    finally:
        stop_services(processes.values())


def reports(recorder: Recorder, status: str, after_s: float = 0.0) -> list[RobotFeedback]:
    """The feedback of ``status`` that arrived after ``after_s`` [s, monotonic]."""
    return [f for f in recorder.messages(TOPICS.robot_feedback, after_s) if f.status == status]


def running_command(
    recorder: Recorder, after_s: float = 0.0, timeout_s: float = 30.0
) -> RobotFeedback:
    """The first command reported running after ``after_s``."""
    assert wait_for(lambda: reports(recorder, "running", after_s), timeout_s), recorder.messages(
        TOPICS.robot_feedback
    )
    return reports(recorder, "running", after_s)[0]


def final_report(recorder: Recorder, command_id: str, timeout_s: float = 30.0) -> RobotFeedback:
    result = recorder.wait(
        TOPICS.robot_feedback,
        lambda f: f.id == command_id and f.status in FINAL_STATUSES,
        timeout_s,
    )
    assert result is not None, (command_id, recorder.messages(TOPICS.robot_feedback)[-10:])
    return result


def gripper_error(watch: Recorder, arm: str, pose_name: str) -> float:
    """Distance [m] of ``arm``'s gripper (from the backend's joint state) to a named pose."""
    from tandem.sim.kinematics import BaxterKinematics

    state = watch.latest(TOPICS.joint_state)
    poses = BaxterKinematics().gripper_poses(dict(zip(state.names, state.positions, strict=True)))
    named = describe(watch.bus).named_poses
    target = named.get(f"{arm}/{pose_name}", named.get(pose_name))
    assert target is not None
    return float(np.linalg.norm(poses[f"{arm}_gripper"].position - np.array(target[:3])))


def hold_times(bus: Bus) -> tuple[float, float]:
    """When the backend began to hold and when its last joint command came [s, backend
    time], from its health."""
    sim = service_status(bus, "sim").health
    held_s, last_s = sim["held_since_s"], sim["last_command_s"]
    assert isinstance(held_s, float) and isinstance(last_s, float), sim
    return held_s, last_s


def hold_after(states: list[JointState], start_stamp: float) -> float | None:
    """Backend time [s] from which the positions stay exactly where they are, if they do."""
    later = [s for s in states if s.stamp >= start_stamp]
    if len(later) < 2:
        return None
    last = later[-1].positions
    held_from = later[-1].stamp
    for state in reversed(later[:-1]):
        if state.positions != last:
            break
        held_from = state.stamp
    return held_from


@pytest.mark.slow
def test_dead_backend_stops_the_controller_and_pauses_the_planner(router: Router, cell) -> None:
    watch, processes = cell
    first = running_command(watch)
    time.sleep(0.3)  # the left arm is on its way to plate_approach
    processes["sim"].send_signal(signal.SIGKILL)
    killed_at = time.monotonic()
    failed = final_report(watch, first.id, 10.0)
    assert failed.status == "failed" and "joint state stale" in failed.reason, failed
    age_ms = float(re.search(r"\((\d+) ms old", failed.reason).group(1))  # type: ignore[union-attr]
    assert age_ms <= 100, failed.reason  # the controller's own measure of the state's age

    def zero_commands() -> list[float]:
        return [
            at for at, c in watch.arrivals(TOPICS.joint_command, killed_at) if not any(c.velocities)
        ]

    assert wait_for(zero_commands, 5.0), "the controller never commanded zero velocity"
    zero = zero_commands()
    report("sim SIGKILL -> controller commands zero velocity", zero[0] - killed_at)
    assert wait_for(lambda: health(watch.bus, "planner", "paused") is True, 5.0)
    assert health(watch.bus, "planner", "paused_for") == "sim"
    paused_at = time.monotonic()
    time.sleep(2.0)  # longer than the retry delay: the planner sends nothing while paused
    sent = watch.messages(TOPICS.robot_command, paused_at)
    assert sent == [], sent
    controller = service_status(watch.bus, "controller").health
    assert controller["stale"] is True and "joint state stale" in str(controller["stale_reason"])

    processes["sim"] = start_sim(router)  # as the launcher would
    restarted_at = time.monotonic()
    retry = running_command(watch, restarted_at, 60.0)
    assert retry.id != first.id
    report("sim back -> the retried step runs", time.monotonic() - restarted_at)
    done = final_report(watch, retry.id, 30.0)
    assert done.status == "succeeded", done
    assert gripper_error(watch, "left", "plate_approach") < 0.005
    planner = service_status(watch.bus, "planner")
    assert planner.health["paused"] is False
    assert planner.health["pauses"] == 1.0


@pytest.mark.slow
def test_dead_controller_the_backend_holds_within_the_deadman(router: Router) -> None:
    sim = start_sim(router)
    controller = start(router, "controller")
    try:
        with Bus("watch", router.config) as bus:
            watch = record_robot(bus)
            assert wait_for(lambda: health(bus, "controller", "stale") is False, 60.0)
            bus.publisher(TOPICS.robot_command).put(
                RobotCommand(id="long", command="position", arm="right", pose="retreat")
            )
            running_command(watch)
            time.sleep(0.3)
            seen = watch.latest(TOPICS.joint_state).stamp  # when the controller dies (or before)
            controller.send_signal(signal.SIGKILL)
            killed_at = time.monotonic()
            assert wait_for(lambda: health(bus, "sim", "holding") is True, 5.0)
            report("controller SIGKILL -> backend holds (wall)", time.monotonic() - killed_at)
            held_s, last_s = hold_times(bus)
            assert held_s - last_s == pytest.approx(DEADMAN_S, abs=1e-9)
            assert held_s - seen <= DEADMAN_S + 0.05, (held_s, seen)  # `seen` was a little late
            report("controller SIGKILL -> backend holds (backend time)", held_s - seen)
            assert wait_for(lambda: watch.latest(TOPICS.joint_state).stamp > held_s + 1.0, 10.0)
            states = watch.messages(TOPICS.joint_state, killed_at)
            held = [s for s in states if s.stamp >= held_s]
            assert len(held) > 100
            assert all(s.positions == held[0].positions for s in held), "drift while holding"
            assert all(not any(s.velocities) for s in held[1:])
            moved = [s for s in states if s.stamp < held_s]
            assert moved and moved[0].positions != held[0].positions  # it was moving till then
            assert hold_after(states, seen) == pytest.approx(held_s, abs=0.005)
    finally:
        stop_services([controller, sim])


@pytest.mark.slow
def test_router_restart_services_reconnect_and_the_run_goes_on(router: Router, cell) -> None:
    watch, processes = cell
    first = running_command(watch)
    time.sleep(0.2)
    assert router.process is not None
    router.process.send_signal(signal.SIGKILL)
    router.process.wait()
    killed_at = time.monotonic()
    router.start()
    listening_at = time.monotonic()
    expected = {"sim", "controller", "planner"}
    assert wait_for(lambda: expected <= set(watch.bus.alive(0.2)), 20.0, 0.02)
    report("router back -> every service alive again", time.monotonic() - listening_at)
    assert wait_for(lambda: watch.messages(TOPICS.joint_state, time.monotonic() - 0.05), 10.0)
    report("router SIGKILL -> joint state flows again", time.monotonic() - killed_at)
    # the step that ran fails (stale joint state); the planner learns it from the feedback, or
    # from the controller when it sends the step again, offers it again, and the task goes on
    retry = running_command(watch, listening_at, 30.0)
    report("router back -> a robot step runs again", time.monotonic() - listening_at)
    assert all(p.poll() is None for p in processes.values())
    final = final_report(watch, retry.id, 30.0)
    assert final.status == "succeeded", final
    first_final = final_report(watch, first.id, 5.0)
    assert first_final.status == "failed" and "joint state stale" in first_final.reason
    command = next(c for c in watch.messages(TOPICS.robot_command) if c.id == retry.id)
    assert command.command == "position" and command.pose is not None
    assert gripper_error(watch, command.arm, command.pose) < 0.005


@pytest.mark.slow
def test_network_partition_the_robot_holds_and_the_run_goes_on(tmp_path: Path) -> None:
    """Controller and planner on one host, the backend on another (two network namespaces
    joined by a veth pair, a router on each); the link is cut, then mended."""
    prefix = f"part{os.getpid()}"
    try:
        partition = Partition.create(f"tandem{os.getpid()}", tmp_path)
    except PartitionUnavailable as error:
        pytest.skip(f"cannot make network namespaces here: {error}")
    processes: list[subprocess.Popen[str]] = []
    try:
        env = dict(os.environ, TANDEM_PREFIX=prefix, PYTHONUNBUFFERED="1")
        processes += partition.start_routers(env)
        control_env = dict(env, TANDEM_CONNECT=partition.local_endpoint)
        backend_env = dict(env, TANDEM_CONNECT=partition.local_endpoint)
        processes.append(
            partition.spawn(
                partition.backend,
                backend_env,
                *tandem_command("run", "sim", "--backend", "kinematic", "--headless"),
            )
        )
        processes.append(
            partition.spawn(partition.control, control_env, *tandem_command("run", "controller"))
        )
        processes.append(
            partition.spawn(
                partition.control,
                control_env,
                *tandem_command(
                    "run", "planner", "--task", str(TASK), "--journal", str(tmp_path / "j")
                ),
            )
        )
        backend_config = BusConfig(
            connect=(partition.probe_endpoint(partition.backend),), prefix=prefix
        )
        control_config = BusConfig(
            connect=(partition.probe_endpoint(partition.control),), prefix=prefix
        )
        with (
            Bus("watch-backend", backend_config) as backend_bus,
            Bus("watch-control", control_config) as control_bus,
        ):
            robot = record_robot(backend_bus)  # the backend's side: joint states in its time
            control = record_robot(control_bus)  # the controller's side: feedback, status
            assert wait_for(
                lambda: {"sim", "controller", "planner"} <= set(control_bus.alive(0.5)), 90.0
            ), partition.logs()
            first = running_command(control, timeout_s=60.0)
            time.sleep(0.3)
            seen = robot.latest(TOPICS.joint_state).stamp
            partition.cut()
            cut_at = time.monotonic()
            assert wait_for(lambda: health(backend_bus, "sim", "holding") is True, 5.0)
            held_s, last_s = hold_times(backend_bus)
            assert held_s - last_s == pytest.approx(DEADMAN_S, abs=1e-9)
            assert held_s - seen <= DEADMAN_S + 0.05, (held_s, seen)  # the cut takes a moment
            report("link cut -> backend holds (backend time)", held_s - seen)
            failed = final_report(control, first.id, 10.0)
            assert "joint state stale" in failed.reason, failed
            assert wait_for(lambda: health(control_bus, "planner", "paused") is True, 5.0)
            report("link cut -> planner paused", time.monotonic() - cut_at)
            assert wait_for(lambda: robot.latest(TOPICS.joint_state).stamp > held_s + 1.0, 10.0)
            held = [s for s in robot.messages(TOPICS.joint_state, cut_at) if s.stamp >= held_s]
            assert all(s.positions == held[0].positions for s in held), "drift while cut off"
            partition.mend()
            mended_at = time.monotonic()
            assert wait_for(lambda: health(control_bus, "planner", "paused") is False, 20.0)
            report("link mended -> planner resumed", time.monotonic() - mended_at)
            retry = running_command(control, mended_at, 30.0)
            report("link mended -> a robot step runs again", time.monotonic() - mended_at)
            done = final_report(control, retry.id, 30.0)
            assert done.status == "succeeded", done
            moved = robot.latest(TOPICS.joint_state).positions
            assert moved != held[0].positions  # the arm moved again
    finally:
        stop_services(processes)
        partition.destroy()


def _children(pid: int) -> dict[str, int]:
    """``tandem run NAME`` processes whose parent is ``pid``: name -> pid (from /proc)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        words = [word.decode() for word in argv]
        if parent == pid and "run" in words and words.index("run") + 1 < len(words):
            found[words[words.index("run") + 1]] = int(entry.name)
    return found


@pytest.mark.slow
def test_every_service_sigkilled_in_turn_during_the_demo(tmp_path: Path) -> None:
    """``tandem up`` supervises the cell, ``tandem demo`` joins it with the simulated human;
    the test SIGKILLs each service in turn (the backend and the controller during the robot's
    first hyperarc, HAR and the planner once the person takes part) and checks that the task
    still completes, with every event journaled once."""
    state_dir = tmp_path / "state"
    config, env = loopback_cell(f"kill{os.getpid()}", state_dir)
    log = tmp_path / "cell.log"
    with log.open("w") as output:
        cell = subprocess.Popen(
            [*tandem_command("up", "--headless", "--backend", "kinematic")],
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=output,
            stderr=subprocess.STDOUT,
        )
    demo: subprocess.Popen[str] | None = None
    killed: list[str] = []
    try:
        expected = {spec.name for spec in SERVICES}
        assert wait_for(lambda: set(_children(cell.pid)) == expected, 60.0, 0.1), log.read_text()
        with Bus("watch", config) as bus:
            watch = record_robot(bus)
            assert wait_for(lambda: expected <= set(bus.alive(0.5)), 60.0), log.read_text()

            def kill(name: str) -> float:
                os.kill(_children(cell.pid)[name], signal.SIGKILL)
                killed.append(name)
                at = time.monotonic()
                assert wait_for(lambda: name not in bus.alive(0.2), 5.0)
                assert wait_for(lambda: name in bus.alive(0.2), 60.0), f"{name} not restarted"
                return at

            # the backend, during the first robot step (before any grasp: a restarted
            # simulation starts from its home configuration)
            running_command(watch, timeout_s=90.0)
            time.sleep(0.3)
            kill("sim")
            # the controller, in a step between the right arm's grasp and the left arm's:
            # sent again, it runs again (the new controller learns what is held)
            between = {
                "plate_lift",
                "plate_centre",
                "plate_second_approach",
                "plate_second_pregrasp",
            }
            step_id = ""

            def step_between() -> bool:
                nonlocal step_id
                poses = {c.id: c.pose for c in watch.messages(TOPICS.robot_command)}
                feedback = watch.messages(TOPICS.robot_feedback)
                over = {f.id for f in feedback if f.status in FINAL_STATUSES}
                running = [
                    f.id
                    for f in feedback
                    if f.status == "running" and poses.get(f.id) in between and f.id not in over
                ]
                step_id = running[-1] if running else ""
                return bool(step_id)

            assert wait_for(step_between, 60.0), watch.messages(TOPICS.robot_command)
            at = kill("controller")
            assert wait_for(
                lambda: any(f.id == step_id for f in reports(watch, "running", at)), 60.0
            ), "the step was not sent again to the restarted controller"
            # the demo joins the whole cell (it refuses one with a service missing) while
            # the robot works; HAR and the planner die while the person works with it
            demo = subprocess.Popen(
                [
                    *tandem_command("demo", "--headless", "--backend", "kinematic", "--json"),
                    *("--timeout", "150", "--person", PIPELINE_PERSON),
                ],
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            assert wait_for(lambda: "human" in bus.alive(0.2), 60.0), "the demo did not join"
            kill("har")
            # the planner while the person performs a gesture: HAR sends the recent gestures
            # again when the planner is back, the planner drops those it journaled already
            assert wait_for(lambda: health(bus, "human", "acting") is True, 60.0)
            kill("planner")
        stdout, stderr = demo.communicate(timeout=180)
    finally:
        for process in (demo, cell):
            if process is not None and process.poll() is None:
                process.send_signal(signal.SIGINT)
                try:
                    process.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    process.kill()
    cell_log = log.read_text()
    assert demo.returncode == 0, stderr[-3000:] + cell_log[-5000:]
    summary = json.loads(stdout)
    assert summary["solved"] is True, summary
    assert summary["plan_executed"] == ["h8", "h4", "h2", "h1"], summary
    assert killed == ["sim", "controller", "har", "planner"]
    for name in killed:
        assert f"{name} exited (signal SIGKILL)" in cell_log, name
    assert summary["object_positions"]["plate"][1] > 0.2  # the plate reached its final place
    # the journal: every event once, every dispatched command finished once
    records = [json.loads(line) for line in (state_dir / "planner" / "screwing.journal").open()]
    body = records[1:]
    assert [r["seq"] for r in body] == list(range(1, len(body) + 1))
    gestures = [(r["stream"], r["gesture_seq"]) for r in body if r["kind"] == "gesture"]
    assert len(gestures) == len(set(gestures)), "a gesture sent again was journaled twice"
    # the person's gestures, in order; a retried gesture (HAR restarted mid-gesture) or the
    # put-back before a retried pick-up may add recognitions between them
    labels = iter(r["label"] for r in body if r["kind"] == "gesture")
    assert all(label in labels for label in ("pick_up", "screwing", "put_down")), body
    dispatched = [r["id"] for r in body if r["kind"] == "dispatch"]
    finished = [r["id"] for r in body if r["kind"] == "feedback"]
    assert len(dispatched) == len(set(dispatched))
    assert len(finished) == len(set(finished)) and set(finished) <= set(dispatched)


def test_a_step_withdrawn_for_an_unavailable_robot_uses_no_retry() -> None:
    """A step that failed because the robot's state was unavailable is offered again as
    often as it happens; a real failure uses up the step's retry, a second blocks it."""
    from tandem.planner import Event, Planner, load_task

    planner = Planner(load_task(TASK))
    step = planner.state().next[0]
    event = Event(step.agent, step.action, step.hyperarc)
    for _ in range(5):
        assert planner.start(step).result == "started"
        outcome = planner.withdraw(event, "joint state stale (60 ms old; limit 50 ms)")
        assert outcome.result == "retried" and "no retry used" in outcome.reason
        assert planner.state().next[0] == step and planner.state().in_flight == ()
    planner.start(step)
    assert planner.fail(event, "timeout").result == "retried"
    planner.start(step)
    assert planner.fail(event, "timeout").result == "blocked"
