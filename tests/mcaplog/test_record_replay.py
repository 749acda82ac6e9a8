"""``tandem record`` and ``tandem replay`` as processes on a real cell: a kinematic demo
recorded whole and read back with the ``mcap`` library, its wearable stream replayed into a
fresh HAR and planner, and a recorder killed mid-run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from itertools import groupby, pairwise
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from google.protobuf import descriptor_pool, message_factory
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from google.protobuf.message import Message as ProtobufMessage
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Schema

from support.bus import Recorder, running_service, service_status
from support.demo import PIPELINE_PERSON
from support.router import Router, wait_for
from tandem.bus import Bus
from tandem.config import BusConfig, loopback_cell
from tandem.controller.model import RobotModel
from tandem.launcher import tandem_command
from tandem.mcaplog import RecordedMessage, read_messages
from tandem.mcaplog.channels import decode_json, json_schema, topic_of
from tandem.mcaplog.reader import LogReader
from tandem.messages import (
    TOPICS,
    Gesture,
    ImuBatch,
    JointState,
    PlannerState,
    RobotCommand,
    RobotFeedback,
    ServiceStatus,
)
from tandem.planner import find_task, load_task
from tandem.planner.journal import Journal, task_digest
from tandem.services import DEFAULT_TASK, SERVICES

DEMO_KEYS = {
    "har/gesture",
    "planner/state",
    "planner/suggestion",
    "robot/command",
    "robot/feedback",
    "robot/joint_command",
    "robot/joint_state",
    "world/objects",
    "world/human_hand",
}


def published(config: BusConfig) -> dict[str, int]:
    """Every service's ``published`` counters, by relative key, summed."""
    counts: Counter[str] = Counter()
    with Bus("probe-published", config) as bus:
        for _, reply in bus.query(TOPICS.status, 2.0, service="*"):
            assert isinstance(reply, ServiceStatus), reply
            for key, count in reply.published.items():
                counts[bus.relative(key)] += count
    return dict(counts)


def start_recorder(env: dict[str, str], path: Path, *options: str) -> subprocess.Popen[str]:
    """``tandem record PATH --json OPTIONS`` until it says it records."""
    errors = path.with_suffix(".stderr")
    process = subprocess.Popen(
        [*tandem_command("record", str(path), "--json"), *options],
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=errors.open("w"),
        text=True,
    )
    assert wait_for(lambda: "recording" in errors.read_text(), 60.0), errors.read_text()
    return process


@dataclass
class RecordedDemo:
    """A kinematic demo recorded whole, and the publishers' counters around it."""

    path: Path
    report: dict
    summary: dict
    before: dict[str, int]
    after: dict[str, int]
    before_ns: int
    """When the test asked for the ``before`` counters, every service up, the demo about to
    start [ns, Unix epoch: the log times' clock]."""
    after_ns: int
    """When the test asked for the ``after`` counters [ns, Unix epoch: the log times' clock]."""
    messages: list[RecordedMessage]


@pytest.fixture(scope="module")
def recorded_demo(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RecordedDemo]:
    """``tandem record``, then ``tandem up`` (kinematic) under it, then ``tandem demo``
    joining the cell; the recorder is stopped (SIGINT) once the demo is over."""
    directory = tmp_path_factory.mktemp("recorded-demo")
    config, cell_environment = loopback_cell(f"rec{os.getpid()}", directory / "state")
    env = cell_environment | {"PYTHONUNBUFFERED": "1"}
    path = directory / "demo.mcap"
    # the recorder first, waiting for the router: the planner sends the task's first robot
    # steps as soon as it is up, and the recording is to hold them
    errors = path.with_suffix(".stderr")
    recorder = subprocess.Popen(
        [*tandem_command("record", str(path), "--json")],
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=errors.open("w"),
        text=True,
    )
    # its meshes loaded, it joins the cell's router within RETRY_MAX_S of the router's start
    assert wait_for(lambda: "joining the cell" in errors.read_text(), 60.0), errors.read_text()
    cell_log = (directory / "cell.log").open("w")
    cell = subprocess.Popen(
        tandem_command("up", "--backend", "kinematic", "--headless", "--fresh"),
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=cell_log,
        stderr=subprocess.STDOUT,
    )
    try:
        assert wait_for(lambda: "recording" in errors.read_text(), 60.0), errors.read_text()
        needed = {spec.name for spec in SERVICES}
        with Bus("probe-alive", config) as bus:
            assert wait_for(lambda: needed <= set(bus.alive(0.5)), 60.0, 0.2)
        before_ns = time.time_ns()
        before = published(config)
        demo = subprocess.run(
            [
                *tandem_command("demo", "--headless", "--json", "--backend", "kinematic"),
                *("--person", PIPELINE_PERSON, "--log", str(directory / "demo.log")),
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert demo.returncode == 0, demo.stderr[-3000:]
        after_ns = time.time_ns()
        after = published(config)
        time.sleep(0.5)  # what was published before the query is still on its way
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=30)
        assert recorder.returncode == 0, out + path.with_suffix(".stderr").read_text()
    finally:
        if recorder.poll() is None:  # the fixture failed before it stopped the recorder
            recorder.kill()
            recorder.wait(timeout=10)
        cell.terminate()
        cell.wait(timeout=30)
        cell_log.close()
    yield RecordedDemo(
        path,
        json.loads(out),
        json.loads(demo.stdout),
        before,
        after,
        before_ns,
        after_ns,
        read_messages(path),
    )


@pytest.mark.slow
def test_a_recorded_demo_has_every_key_with_its_schema(recorded_demo: RecordedDemo) -> None:
    with recorded_demo.path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        channels = {
            channel.topic: channel
            for channel in summary.channels.values()
            if not channel.topic.startswith("foxglove/")
        }
        wearables = [key for key in channels if key.startswith("wearable/")]
        assert len(wearables) == 1 and wearables[0].endswith("/imu"), sorted(channels)
        assert channels.keys() >= DEMO_KEYS, sorted(channels)
        for key, channel in channels.items():
            found = topic_of(key)
            assert found is not None, key
            schema = summary.schemas[channel.schema_id]
            assert schema.name == found[0].message.__name__
            assert (schema.encoding, channel.message_encoding) == ("jsonschema", "json")
            assert json.loads(schema.data) == json.loads(json_schema(found[0].message))
            assert summary.statistics.channel_message_counts[channel.id] > 0, key
        for _, channel, message in reader.iter_messages(topics=sorted(channels)):
            type_ = topic_of(channel.topic)[0].message  # type: ignore[index]
            decoded = decode_json(type_, message.data)  # every message as the bus checks it
            assert message.publish_time > 0 or getattr(decoded, "stamp", None) == 0.0


@pytest.mark.slow
def test_the_recorded_counts_match_the_publishers_counters(recorded_demo: RecordedDemo) -> None:
    report, before, after = recorded_demo.report, recorded_demo.before, recorded_demo.after
    assert report["lost"] == 0 and report["missed"] == 0, report
    counts = Counter(message.key for message in recorded_demo.messages)
    recorded = {key: entry["recorded"] for key, entry in report["keys"].items()}
    assert {key: count for key, count in recorded.items() if count} == dict(counts)
    # received before the last query was asked: published before its answers counted
    early = Counter(m.key for m in recorded_demo.messages if m.log_time_ns < recorded_demo.after_ns)
    for key, total in after.items():
        if topic_of(key) is None or key == "planner/state":  # it counts query replies too
            continue
        # from before the first query to after the last: all of what was published between
        assert total - before.get(key, 0) <= counts[key], key
        assert early[key] <= total, key
    # the event streams, whose every message has a counter of its own: none is missing
    states = [m.message.seq for m in recorded_demo.messages if isinstance(m.message, PlannerState)]
    assert states == list(range(states[0], states[0] + len(states)))
    imu = [m.message.seq for m in recorded_demo.messages if isinstance(m.message, ImuBatch)]
    assert imu == list(range(imu[0], imu[0] + len(imu)))
    gestures = [m.message for m in recorded_demo.messages if isinstance(m.message, Gesture)]
    summary = recorded_demo.summary
    assert len(gestures) == after["har/gesture"] - before.get("har/gesture", 0)
    assert len(gestures) == len(summary["human_actions"]) + len(summary["uncertain_gestures"])
    labels = iter(g.label for g in gestures)
    assert all(action in labels for action in summary["human_actions"])  # in order


@pytest.mark.slow
def test_joint_states_arrive_at_their_rate(recorded_demo: RecordedDemo) -> None:
    states = [m for m in recorded_demo.messages if isinstance(m.message, JointState)]
    assert np.all(np.diff([m.message.stamp for m in states]) > 0)  # in order, none twice
    # during the demo (not while the cell starts, every service loading at once on the
    # shared cores): about 250 ticks per second of backend time (docs/sim.md), and as many
    # per wall second
    demo = [m for m in states if recorded_demo.before_ns <= m.log_time_ns <= recorded_demo.after_ns]
    stamps = np.array([m.message.stamp for m in demo])
    log_s = np.array([m.log_time_ns for m in demo]) / 1e9
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert 200.0 < rate < 300.0, rate
    assert 0.6 * rate < (len(log_s) - 1) / (log_s[-1] - log_s[0]) < 1.4 * rate
    # the publish time is the message's own stamp
    assert [m.publish_time_ns for m in demo[:5]] == [round(t * 1e9) for t in stamps[:5]]


def fresh_journal(path: Path, run: str) -> Path:
    """A new planner journal of the default task whose run id is ``run``: the fresh planner's
    command ids (``<task>-<run>-<seq>``) are then those of the recorded run's."""
    task = find_task(DEFAULT_TASK)
    Journal.open(path, load_task(task).name, task_digest(task), run=run).close()
    return path


def plan_of(state: PlannerState) -> tuple[object, ...]:
    """What a planner state says of the plan (not its counters and times: of a null mode's
    wait, only whether the next action waits, as its time left depends on when it is said)."""
    next_actions = tuple(
        (a.agent, a.action, a.hyperarc, a.wait_s > 0.0, a.started) for a in state.next
    )
    return (state.mode, state.solved, state.plan, next_actions, state.nodes, state.hyperarcs)


GESTURE_MARGIN_S = 0.05
"""How long after hearing a gesture the test waits before a feedback that follows it [s]:
the planner hears it about when the test does."""


def feed_back(bus: Bus, heard: Recorder, messages: list[RecordedMessage], deadline_s: float) -> int:
    """Says the recorded run's controller feedback again, in its recorded order with the
    planner's other inputs: each as soon as the fresh planner has sent every command sent
    before it in the recording (its cause: a command's acceptance, a stop's cancellation) and
    the fresh HAR has said every gesture said before it. What the planner does depends on the
    order of its events, not on their times, while the fresh HAR's latency varies by
    milliseconds and a controller answers a stop within as few. Returns how many it said."""
    publisher = bus.publisher(TOPICS.robot_feedback)
    sent_before: set[str] = set()
    gestures_before = 0
    count = 0
    for recorded in messages:
        if isinstance(recorded.message, RobotCommand):
            sent_before.add(recorded.message.id)
        if isinstance(recorded.message, Gesture):
            gestures_before += 1
        if not isinstance(recorded.message, RobotFeedback):
            continue
        causes, gestures = set(sent_before), gestures_before
        had = len(heard.messages(TOPICS.gesture))
        assert wait_for(
            lambda causes=causes, gestures=gestures: (
                causes <= {c.id for c in heard.messages(TOPICS.robot_command)}
                and len(heard.messages(TOPICS.gesture)) >= gestures
            ),
            max(0.0, deadline_s - time.monotonic()),
            0.001,
        ), (sorted(causes - {c.id for c in heard.messages(TOPICS.robot_command)}), gestures)
        if gestures > had:
            time.sleep(GESTURE_MARGIN_S)
        publisher.put(recorded.message)
        count += 1
    return count


@pytest.mark.slow
def test_a_replayed_wearable_stream_gives_the_same_gestures_and_plan(
    recorded_demo: RecordedDemo, router: Router, tmp_path: Path
) -> None:
    """The wearable stream of the recorded demo, replayed into a fresh HAR and planner (the
    default task, the shipped model, the recorded run's id), with the controller's recorded
    feedback said again by the test in its recorded order (no controller runs): the same
    gestures, the same robot commands, the same sequence of plans."""
    messages = recorded_demo.messages
    recorded = [m.message for m in messages if isinstance(m.message, Gesture)]
    states = [m.message for m in messages if isinstance(m.message, PlannerState)]
    commands = [m.message for m in messages if isinstance(m.message, RobotCommand)]
    assert len(recorded) >= 3 and len(commands) >= 2 and states[-1].solved
    journal = fresh_journal(tmp_path / "planner.journal", states[-1].run)
    with Bus("listener", router.config) as bus:
        # listening before the planner starts: it sends the task's first robot step at once
        heard = Recorder(bus, TOPICS.gesture, TOPICS.robot_command, TOPICS.planner_state)
        with (
            running_service(router, "har", quiet=True),
            running_service(
                router, "planner", *("-m", "tandem", "run", "planner"), *("--journal", str(journal))
            ),
        ):
            fed, report = replay_into(bus, heard, recorded_demo, journal, router.env)
        # (the services stopped: what they said is all in)
        replayed = heard.messages(TOPICS.gesture)
        assert [g.label for g in replayed] == [g.label for g in recorded]
        for again, first in zip(replayed, recorded, strict=True):
            assert again.wearer == first.wearer
            assert (
                abs(again.t_end - first.t_end) < 0.05 and abs(again.t_start - first.t_start) < 0.05
            )
            assert abs(again.confidence - first.confidence) < 0.05
        # the same commands, ids included: the same events reached the planner in the same
        # order (a command a planner sent again, as it does until acknowledged, counts once)
        sent = once_each(heard.messages(TOPICS.robot_command))
        assert [c.id for c in sent] == [c.id for c in once_each(commands)]
        assert sent == once_each(commands)
        # the same plans one after the other (a state repeated unchanged counts once)
        again_states = heard.messages(TOPICS.planner_state)
        assert distinct(plan_of(s) for s in again_states) == distinct(plan_of(s) for s in states)
        assert again_states[-1].solved and again_states[-1].run == states[-1].run
    assert fed == sum(isinstance(m.message, RobotFeedback) for m in messages)
    assert set(report["published"]) == {m.key for m in messages if m.key.startswith("wearable/")}
    assert report["late_ms_median"] >= 0.0  # never early (its size is a figure of the docs)


def replay_into(
    bus: Bus, heard: Recorder, recorded_demo: RecordedDemo, journal: Path, env: dict[str, str]
) -> tuple[int, dict[str, Any]]:
    """``tandem replay`` of the wearable stream, the feedback said meanwhile (:func:`feed_back`),
    until the planner has taken every gesture; returns the feedback said and the replay's
    report."""
    messages = recorded_demo.messages
    recorded = [m.message for m in messages if isinstance(m.message, Gesture)]
    replay = subprocess.Popen(
        [*tandem_command("replay", str(recorded_demo.path), "--json", "--keys", "wearable/**")],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        fed = feed_back(bus, heard, messages, time.monotonic() + 120.0)
    except AssertionError as error:  # what each planner did, event by event
        recorded_journal = recorded_demo.path.parent / "state" / "planner" / "screwing.journal"
        raise AssertionError(
            f"{error}\nthe fresh planner's journal:\n{journal.read_text()}\n"
            f"the recorded run's:\n{recorded_journal.read_text()}"
        ) from None
    out, errors = replay.communicate(timeout=60)
    assert replay.returncode == 0, errors
    assert wait_for(lambda: len(heard.messages(TOPICS.gesture)) >= len(recorded), 5.0)
    wait_for(lambda: any(s.solved for s in heard.messages(TOPICS.planner_state)), 5.0)
    time.sleep(0.5)
    status = service_status(bus, "planner")
    assert status.received[bus.key(TOPICS.gesture)] == len(recorded)
    return fed, json.loads(out)


def once_each(commands: Iterable[RobotCommand]) -> list[RobotCommand]:
    """``commands`` in the order first sent, each id once."""
    return list({command.id: command for command in commands}.values())


def distinct(items: Iterable[object]) -> list[object]:
    """``items`` without runs of equal neighbours."""
    return [item for item, _ in groupby(items)]


@pytest.mark.slow
def test_a_killed_recorder_leaves_a_file_that_reads_to_its_last_chunk(
    router: Router, tmp_path: Path
) -> None:
    path = tmp_path / "killed.mcap"
    with running_service(
        router,
        "sim",
        "-m",
        "tandem",
        "run",
        "sim",
        "--backend",
        "kinematic",
        "--headless",
        quiet=True,
    ):
        recorder = start_recorder(router.env, path)
        with Bus("listener", router.config) as bus:
            heard = Recorder(bus, TOPICS.joint_state)
            time.sleep(4.0)
            recorder.send_signal(signal.SIGKILL)
            recorder.wait(timeout=10)
            heard_count = len(heard.messages(TOPICS.joint_state))
    # the mcap library's own reader: records up to the cut, then the end of the file
    count = 0
    with path.open("rb") as stream, pytest.raises(EndOfFile):
        for _, channel, _ in NonSeekingReader(stream).iter_messages(log_time_order=False):
            count += channel.topic == "robot/joint_state"
    reader = LogReader(path)
    states = [m.message for m in reader if isinstance(m.message, JointState)]
    assert reader.truncated
    assert len(states) == count
    # more than one chunk of about 400 joint states, and not more than was said
    assert 400 < count <= heard_count + 50, (count, heard_count)
    assert all(b.stamp > a.stamp for a, b in pairwise(states))


def protobuf_class(schema: Schema) -> type[ProtobufMessage]:
    """The message class a protobuf channel's schema describes, built from the schema alone."""
    files = FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


@pytest.mark.slow
def test_the_foxglove_channels_decode_with_their_schemas(recorded_demo: RecordedDemo) -> None:
    transforms: list[tuple[int, ProtobufMessage]] = []
    logs: list[ProtobufMessage] = []
    hands: list[str] = []
    robots: list[ProtobufMessage] = []
    states: list[tuple[int, JointState]] = []
    with recorded_demo.path.open("rb") as stream:
        for schema, channel, message in make_reader(stream).iter_messages():
            if channel.topic == "robot/joint_state":
                states.append((message.log_time, decode_json(JointState, message.data)))  # type: ignore[arg-type]
            if not channel.topic.startswith("foxglove/"):
                continue
            assert schema is not None and channel.message_encoding == "protobuf"
            assert schema.encoding == "protobuf"
            decoded = protobuf_class(schema).FromString(message.data)
            if channel.topic == "foxglove/transforms":
                assert schema.name == "foxglove.FrameTransforms"
                transforms.append((message.log_time, decoded))
            elif channel.topic == "foxglove/robot":
                assert schema.name == "foxglove.SceneUpdate"
                robots.append(decoded)
            elif channel.topic == "foxglove/scene":
                assert schema.name == "foxglove.SceneUpdate"
                [entity] = decoded.entities  # type: ignore[attr-defined]
                hands.append(entity.id)
            else:
                assert (channel.topic, schema.name) == ("foxglove/log", "foxglove.Log")
                logs.append(decoded)
    # Baxter's links with their meshes, once
    [robot] = robots
    entities = robot.entities  # type: ignore[attr-defined]
    assert len(entities) == 38 and sum(len(entity.models) for entity in entities) == 28
    # the person's hand with every pose of it
    poses = [m for m in recorded_demo.messages if m.key == "world/human_hand"]
    assert len(hands) == len(poses) and set(hands) == {f"{poses[0].message.person}/hand"}  # type: ignore[attr-defined]
    # gestures, the planner's modes and its commands, in order
    texts = [entry.message for entry in logs]  # type: ignore[attr-defined]
    gestures = [text.split()[1] for text in texts if text.startswith("gesture ")]
    labels = [m.message.label for m in recorded_demo.messages if isinstance(m.message, Gesture)]
    assert gestures == labels
    assert "mode ambiguous" in " ".join(texts) and any(t.startswith("position ") for t in texts)
    # Baxter's links at most at 50 Hz, where the controller's model puts them
    links = [t for t in transforms if len(t[1].transforms) > 40]  # type: ignore[attr-defined]
    assert len(links) > 0.5 * 50 * (links[-1][0] - links[0][0]) / 1e9
    assert min(np.diff([time for time, _ in links])) >= 0.02e9 - 1
    model = RobotModel()
    checked = 0
    state_at = dict(states)
    for log_time, message in links[:: max(1, len(links) // 20)]:
        state = state_at[log_time]
        model.update(np.array([state.positions[state.names.index(j)] for j in model.joints]))
        for arm in ("left", "right"):
            expected = model.frame_pose(f"{arm}_gripper").translation
            found = next(
                t
                for t in message.transforms
                if t.child_frame_id == f"{arm}_gripper"  # type: ignore[attr-defined]
            )
            assert found.parent_frame_id == "world"
            position = [found.translation.x, found.translation.y, found.translation.z]
            assert np.allclose(position, expected, atol=1e-9), (arm, position, expected)
            checked += 1
    assert checked >= 10
