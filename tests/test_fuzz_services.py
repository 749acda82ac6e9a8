"""Bad input for every service as a real process: every key it subscribes to and every
queryable gets random bytes, msgpack of the wrong shape, wrong types, huge arrays, NaN/inf,
unknown names and stale stamps. Each service stays alive and answers, counts every payload
with its key and field, and applies nothing: the robot (joint state from the backend) does
not move and no NaN reaches the simulator."""

from __future__ import annotations

import math
import os
import re
import subprocess
from collections.abc import Iterator
from pathlib import Path

import msgspec
import numpy as np
import pytest

from support.bus import Recorder, health, service_status, start_service, stop_services
from support.fuzz import bad_payloads, send_raw
from support.router import Router, free_port, wait_for
from tandem.baxter import ARM_JOINTS
from tandem.bus import Bus
from tandem.messages import (
    TOPICS,
    BackendDescription,
    Gesture,
    HumanHand,
    ImuBatch,
    JointCommand,
    JointState,
    ObjectPose,
    RobotCommand,
    ServiceStatus,
    WorldObjects,
)
from tandem.schema import Message

pytestmark = pytest.mark.slow

NAMES = ARM_JOINTS["left"] + ARM_JOINTS["right"]


@pytest.fixture(scope="module")
def cell() -> Iterator[tuple[Recorder, dict[str, subprocess.Popen[str]]]]:
    """Router, kinematic backend, controller and HAR processes; an observer on the bus."""
    router = Router(free_port(), prefix=f"fuzz{os.getpid()}")
    processes: dict[str, subprocess.Popen[str]] = {}
    try:
        router.start()
        for name, *arguments in (
            ("sim", "--backend", "kinematic", "--headless"),
            ("controller",),
            ("har",),
        ):
            command = ("-m", "tandem", "run", name, *arguments)
            processes[name] = start_service(router, command, quiet=True)
        with Bus("observer", router.config) as bus:
            observer = Recorder(bus, TOPICS.joint_state, TOPICS.gesture, TOPICS.robot_feedback)
            assert wait_for(lambda: set(processes) <= set(bus.alive(0.5)), 60.0)
            assert wait_for(lambda: health(bus, "controller", "stale") is False, 30.0)
            yield observer, processes
    finally:
        stop_services(processes.values())
        router.stop()


def fuzz(
    observer: Recorder, service: str, key: str, payloads: list[bytes], fields: set[str]
) -> ServiceStatus:
    """Sends ``payloads`` on ``key``; waits until ``service`` counted every one of them;
    checks it is alive, answers, and that its last error names the key and one of the
    ``fields``."""
    before = service_status(observer.bus, service).errors.get(key, 0)
    send_raw(observer.bus, key, payloads)
    assert wait_for(
        lambda: service_status(observer.bus, service).errors.get(key, 0) == before + len(payloads),
        30.0,
    ), (service_status(observer.bus, service).errors, before, len(payloads))
    status = service_status(observer.bus, service)
    assert service in observer.bus.alive(1.0)
    assert status.last_error.startswith(f"{key}: "), status.last_error
    assert any(name in status.last_error for name in fields), status.last_error
    return status


def assert_still(observer: Recorder, before: JointState, since_s: float = 0.3) -> None:
    """The robot has not moved since ``before``, and the joint state is still coming."""
    assert wait_for(
        lambda: observer.latest(TOPICS.joint_state).stamp > before.stamp + since_s, 10.0
    )
    now = observer.latest(TOPICS.joint_state)
    assert all(math.isfinite(p) for p in now.positions)
    moved = np.abs(np.array(now.positions) - np.array(before.positions)).max()
    assert moved < 1e-6, f"the arms moved {moved} rad"


def test_backend_rejects_every_bad_joint_command_and_hand_action(cell) -> None:
    observer, processes = cell
    bus = observer.bus
    before = observer.latest(TOPICS.joint_state)
    command_key = bus.key(TOPICS.joint_command)
    valid = JointCommand(stamp=before.stamp, names=NAMES, velocities=(0.0,) * 14)
    fuzz(observer, "sim", command_key, bad_payloads(valid, seed=1), {"JointCommand"})
    # well-formed, but stale, made-up or from the future: the stamp is no published state's
    rejected_before = service_status(observer.bus, "sim").health["rejected_commands"]
    wrong_stamps = [
        JointCommand(stamp=stamp, names=("left_s0",), velocities=(1.0,)).encode()
        for stamp in (0.0, before.stamp - 1.0, before.stamp + 0.0001, before.stamp + 100.0)
    ]
    status = fuzz(observer, "sim", command_key, wrong_stamps, {"stamp"})
    assert status.health["rejected_commands"] == rejected_before + len(wrong_stamps)
    assert "not that of a joint state published" in str(status.health["last_rejection"])
    # unknown names and velocities over the limit, on a fresh stamp
    fresh = observer.latest(TOPICS.joint_state).stamp
    unknown = [
        JointCommand(stamp=fresh, names=("left_elbow",), velocities=(0.1,)).encode(),
        JointCommand(stamp=fresh, names=("left_s0",), velocities=(99.0,)).encode(),
        JointCommand(stamp=fresh, names=(), velocities=(), grippers={"claw": 1.0}).encode(),
    ]
    fuzz(observer, "sim", command_key, unknown, {"unknown joint", "exceeds", "unknown gripper"})
    hand_key = bus.key(TOPICS.human_hand)
    hand = HumanHand(
        stamp=0.0,
        person="fuzz",
        wrist=(1.1, -0.15, -0.12, 0.0, 0.0, 0.0, 1.0),
        elbow=(1.36, -0.15, -0.12),
        palm_offset=0.08,
        hand_radius=0.045,
        forearm_radius=0.035,
        grip="open",
    )
    fuzz(observer, "sim", hand_key, bad_payloads(hand, seed=2), {"HumanHand"})
    unusable = [  # well-formed, but a degenerate quaternion or forearm, an unknown object
        msgspec.structs.replace(hand, wrist=(1.1, -0.15, -0.12, 0.0, 0.0, 0.0, 3.0)).encode(),
        msgspec.structs.replace(hand, elbow=(1.1, -0.15, -0.10)).encode(),
        msgspec.structs.replace(hand, object="bolt").encode(),
    ]
    fuzz(observer, "sim", hand_key, unusable, {"quaternion", "HumanHand.elbow", "unknown object"})
    assert_still(observer, before)
    assert all(processes[name].poll() is None for name in processes)


def test_controller_rejects_bad_commands_states_and_objects(cell) -> None:
    observer, processes = cell
    bus = observer.bus
    before = observer.latest(TOPICS.joint_state)
    sim_errors = service_status(observer.bus, "sim").errors.get(bus.key(TOPICS.joint_command), 0)
    command = RobotCommand(id="fuzz", command="position", arm="left", pose="home")
    key = bus.key(TOPICS.robot_command)
    fuzz(observer, "controller", key, bad_payloads(command, seed=3), {"RobotCommand"})
    state_key = bus.key(TOPICS.joint_state)
    state = JointState(stamp=1.0, names=NAMES, positions=(0.0,) * 14, velocities=(0.0,) * 14)
    fuzz(observer, "controller", state_key, bad_payloads(state, seed=4), {"JointState"})
    objects = WorldObjects(
        stamp=1.0, objects=(ObjectPose(name="plate", position=(0, 0, 0), orientation=(1, 0, 0, 0)),)
    )
    objects_key = bus.key(TOPICS.world_objects)
    fuzz(observer, "controller", objects_key, bad_payloads(objects, seed=5), {"WorldObjects"})
    # well-formed but stale: older than the newest of a fresh stream
    old = before.stamp - 5.0
    fuzz(
        observer,
        "controller",
        state_key,
        [JointState(**{**state.to_dict(), "stamp": old}).encode()],  # type: ignore[arg-type]
        {"stamp"},
    )
    fuzz(
        observer,
        "controller",
        objects_key,
        [WorldObjects(stamp=old, objects=objects.objects).encode()],
        {"stamp"},
    )
    # well-formed commands the controller cannot carry out: one `failed` report, no motion
    publisher = bus.publisher(TOPICS.robot_command)
    for index, fields in enumerate(
        [
            {"command": "position", "arm": "left", "pose": "moon"},
            {"command": "grasp", "arm": "right", "object": "anvil"},
            {"command": "position", "arm": "left", "target": (0.5, 0.2, 0.1, 2.0, 0.0, 0.0, 0.0)},
            {"command": "position", "arm": "left", "pose": "home", "target": (0.5,) * 7},
            {"command": "handover", "arm": "both"},
        ]
    ):
        command_id = f"bad-{index}"
        publisher.put(RobotCommand(id=command_id, **fields))  # type: ignore[arg-type]
        final = observer.wait(
            TOPICS.robot_feedback,
            lambda f, command_id=command_id: f.id == command_id and f.status == "failed",
        )
        feedback = observer.messages(TOPICS.robot_feedback)
        assert final is not None and final.reason.startswith("rejected: "), feedback
    assert_still(observer, before)
    status = service_status(observer.bus, "controller")
    assert status.health["stale"] is False and status.health["running"] == ""
    # the controller never sent the backend anything it rejected (a NaN least of all)
    assert (
        service_status(observer.bus, "sim").errors.get(bus.key(TOPICS.joint_command), 0)
        == sim_errors
    )
    assert processes["controller"].poll() is None


def test_har_rejects_bad_batches_and_recognises_nothing(cell) -> None:
    observer, processes = cell
    bus = observer.bus
    key = bus.key(TOPICS.imu, wearer="fuzz")
    valid = ImuBatch(
        wearer="fuzz", rate_hz=50.0, stamps=(0.0, 0.02), acceleration=((0, 0, 9.8),) * 2
    )
    fuzz(observer, "har", key, bad_payloads(valid, seed=6), {"ImuBatch"})
    well_formed_but_wrong = [
        ImuBatch(**{**valid.to_dict(), "wearer": "mallory"}).encode(),  # not the key's wearer
        valid.encode(),
        ImuBatch(**{**valid.to_dict(), "seq": 1}).encode(),  # the same samples again: time back
    ]
    status = fuzz(observer, "har", key, well_formed_but_wrong[:1], {"wearer"})
    send_raw(bus, key, well_formed_but_wrong[1:2])
    status = fuzz(observer, "har", key, well_formed_but_wrong[2:], {"batch 1"})
    assert status.health["detections"] == 0.0
    assert observer.messages(TOPICS.gesture) == []
    assert processes["har"].poll() is None


@pytest.mark.parametrize("service", ["sim", "controller", "har"])
def test_queries_with_garbage_are_answered(cell, service: str) -> None:
    observer, _ = cell
    session = observer.bus.session
    keys = [observer.bus.key(TOPICS.status, service=service)]
    expected: list[type[Message]] = [ServiceStatus]
    if service == "sim":
        keys.append(observer.bus.key(TOPICS.describe))
        expected.append(BackendDescription)
    for key, message_type in zip(keys, expected, strict=True):
        for selector, payload in [
            (key, b"\xc1"),
            (key + "?x=1;;y=%00", b""),
            (key + "?" + "p" * 4000, b"x" * 100_000),
            (key, bytes(range(256))),
        ]:
            replies = list(session.get(selector, payload=payload, timeout=5.0))
            assert len(replies) == 1 and replies[0].ok is not None, (selector, replies)
            message_type.decode(replies[0].ok.payload.to_bytes())
    assert service in observer.bus.alive(1.0)


def test_bad_model_file_is_a_clear_error(tmp_path: Path) -> None:
    from tandem.har.modelfile import DEFAULT_MODELS

    with np.load(DEFAULT_MODELS) as shipped:
        arrays = {name: shipped[name] for name in shipped.files if name != "mean_1"}
    models = tmp_path / "models.npz"
    np.savez(models, **arrays)
    router = Router(free_port(), prefix=f"fuzzmodel{os.getpid()}")
    try:
        router.start()
        process = start_service(router, ("-m", "tandem", "run", "har", "--models", str(models)))
        _, stderr = process.communicate(timeout=60)
    finally:
        router.stop()
    assert process.returncode == 2, stderr
    assert f"{models}: models[1]: array mean_1 is missing" in stderr, stderr


@pytest.mark.parametrize(
    ("command", "reason"),
    [
        (JointCommand(stamp=0.0, names=("left_s0",), velocities=(float("nan"),)), "not finite"),
        (JointCommand(stamp=0.0, names=("left_s0",), velocities=(float("inf"),)), "not finite"),
        (
            JointCommand(stamp=0.0, names=(), velocities=(), grippers={"left_gripper": 1.5}),
            "not in [0, 1]",
        ),
    ],
)
def test_backend_refuses_nan_without_the_schema(command: JointCommand, reason: str) -> None:
    """A caller that bypasses the bus (a bridge, a benchmark) cannot hand the backend a NaN."""
    from tandem.sim import create_backend
    from tandem.sim.errors import JointCommandRejected

    backend = create_backend("kinematic")
    before = backend.joint_positions()
    with pytest.raises(JointCommandRejected, match=re.escape(reason)):
        backend.command(command)
    backend.step(0.05)
    assert np.array_equal(backend.joint_positions(), before)
    assert backend.rejected_commands == 1 and reason in backend.last_rejection


def test_har_sends_recent_gestures_again_when_a_planner_appears(cell) -> None:
    """Not bad input but a lost-event guard, on the same HAR process: a gesture recognised
    while no planner runs is published again, with its seq, when a planner's token appears."""
    from tandem.har import generate_stream

    observer, processes = cell
    bus = observer.bus
    recording, _ = generate_stream(["pick_up"], 50.0, 7003, edges=True)
    publisher = bus.publisher(TOPICS.imu, wearer="replay")
    assert wait_for(publisher.matched, 10.0)
    for seq, start in enumerate(range(0, len(recording.stamps), 10)):
        publisher.put(
            ImuBatch(
                wearer="replay",
                rate_hz=50.0,
                stamps=tuple(float(t) for t in recording.stamps[start : start + 10]),
                acceleration=tuple(
                    tuple(float(v) for v in row)
                    for row in recording.acceleration[start : start + 10]
                ),
                seq=seq,
            )
        )

    def replayed() -> list[Gesture]:
        return [g for g in observer.messages(TOPICS.gesture) if g.wearer == "replay"]

    assert wait_for(lambda: any(g.label == "pick_up" for g in replayed()), 20.0)
    (first,) = [g for g in replayed() if g.label == "pick_up"]
    with Bus("planner", bus.config) as planner:
        planner.declare_alive()
        # the same event, same seq: a planner that has it drops it
        assert wait_for(lambda: replayed().count(first) == 2)
    assert service_status(observer.bus, "har").health["replayed"] >= 1.0
    assert processes["har"].poll() is None
