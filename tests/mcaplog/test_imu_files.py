"""The ecosystem's IMU files in: MCAP files (Tandem's recordings, ROS 2's ``sensor_msgs/Imu``
in CDR, JSON IMU channels) and ROS 2 bags written with ``rosbags``, read by
``tandem inject imu`` and ``tandem har train``/``evaluate``; their errors; and a bag of a
simulated person's wrist injected into a real HAR on a real router."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer as McapWriter
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as BagWriter
from rosbags.typesys import Stores, get_typestore

from support.bus import Recorder, running_service
from support.router import Router, wait_for
from tandem.bus import Bus
from tandem.cli import main
from tandem.errors import CONFIGURATION_EXIT
from tandem.har.dataset import load_dataset
from tandem.har.modelfile import DEFAULT_MODELS, load_models
from tandem.har.synthetic import ASSEMBLY_GESTURES, Person, generate
from tandem.human.streams import Stream, record_stream
from tandem.launcher import tandem_command
from tandem.mcaplog.writer import LogWriter
from tandem.messages import TOPICS, Gesture, ImuBatch
from tandem.recordings import Recording, RecordingError, read_recording, write_native

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
ROS1_TYPESTORE = get_typestore(Stores.ROS1_NOETIC)
ROS_IMU = "sensor_msgs/msg/Imu"
EPOCH_S = 1_766_000_000.0
"""Where the bags' clock starts [s since the Unix epoch]: a ROS clock's, as a real bag's."""
SECOND = 1_000_000_000


def ros_imu(stamp_s: float, acceleration: np.ndarray) -> object:
    """A ``sensor_msgs/msg/Imu`` of one sample (no orientation, no rates: covariance -1)."""
    types = TYPESTORE.types
    seconds = int(stamp_s)
    return types[ROS_IMU](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](
                sec=seconds, nanosec=round((stamp_s - seconds) * 1e9)
            ),
            frame_id="wrist",
        ),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.array([-1.0] + [0.0] * 8),
        angular_velocity=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        angular_velocity_covariance=np.array([-1.0] + [0.0] * 8),
        linear_acceleration=types["geometry_msgs/msg/Vector3"](
            x=float(acceleration[0]), y=float(acceleration[1]), z=float(acceleration[2])
        ),
        linear_acceleration_covariance=np.zeros(9),
    )


def write_bag(
    path: Path,
    recording: Recording,
    topic: str = "/wrist/imu",
    storage: StoragePlugin = StoragePlugin.SQLITE3,
    extra: tuple[str, ...] = (),
    epoch_s: float = EPOCH_S,
) -> Path:
    """A ROS 2 bag of ``recording`` on ``topic``, one message a sample, stamped on a ROS
    clock (``epoch_s`` on) and logged one period after the other; ``extra`` topics carry the
    same samples."""
    with BagWriter(path, version=8, storage_plugin=storage) as writer:
        connections = [
            writer.add_connection(name, ROS_IMU, typestore=TYPESTORE) for name in (topic, *extra)
        ]
        start_ns, period_ns = round((epoch_s + recording.stamps[0]) * 1e9), 1e9 / recording.rate_hz
        for index, (stamp, acceleration) in enumerate(
            zip(recording.stamps, recording.acceleration, strict=True)
        ):
            data = TYPESTORE.serialize_cdr(ros_imu(epoch_s + stamp, acceleration), ROS_IMU)
            for connection in connections:  # received one period after the other
                writer.write(connection, start_ns + round(index * period_ns), data)
    return path


def short_recording(samples: int = 40, rate_hz: float = 50.0) -> Recording:
    rng = np.random.default_rng(3)
    stamps = np.arange(samples) / rate_hz
    return Recording(stamps, rng.normal((0.0, 0.0, 9.81), 1.0, (samples, 3)))


def tandem_recording(path: Path, recording: Recording, wearer: str = "p7") -> Path:
    """A Tandem recording of ``recording`` as the wearable batches it (10 samples a batch),
    with a gesture besides."""
    writer = LogWriter(path)
    for seq, first in enumerate(range(0, len(recording.stamps), 10)):
        batch = ImuBatch(
            wearer=wearer,
            rate_hz=recording.rate_hz,
            stamps=tuple(float(t) for t in recording.stamps[first : first + 10]),
            acceleration=tuple(
                (float(x), float(y), float(z))
                for x, y, z in recording.acceleration[first : first + 10]
            ),
            seq=seq,
        )
        writer.add(f"wearable/{wearer}/imu", batch.encode(), (10 + seq) * SECOND)
    gesture = Gesture(label="pick_up", confidence=0.9, t_start=0.1, t_end=0.5, wearer=wearer, seq=1)
    writer.add("har/gesture", gesture.encode(), 20 * SECOND)
    writer.close()
    return path


def json_mcap(path: Path, objects: list[object], schema_name: str = "sensor_msgs/Imu") -> Path:
    """An MCAP file of a foreign JSON IMU channel ``/imu``, one message per object."""
    with path.open("wb") as stream:
        writer = McapWriter(stream)
        writer.start(profile="", library="a foreign bridge")
        schema = writer.register_schema(schema_name, "jsonschema", b"{}")
        channel = writer.register_channel("/imu", "json", schema)
        for index, message in enumerate(objects):
            time_ns = (100 + index) * 20_000_000
            writer.add_message(channel, time_ns, json.dumps(message).encode(), time_ns)
        writer.finish()
    return path


def ros_json(stamp_s: float, x: float, y: float, z: float) -> dict[str, object]:
    seconds = int(stamp_s)
    return {
        "header": {"stamp": {"sec": seconds, "nanosec": round((stamp_s - seconds) * 1e9)}},
        "linear_acceleration": {"x": x, "y": y, "z": z},
    }


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_a_ros2_bag_reads_as_its_samples(tmp_path: Path, storage: StoragePlugin) -> None:
    source = short_recording()
    bag = write_bag(tmp_path / "bag", source, storage=storage)
    recording = read_recording(bag)
    assert np.allclose(recording.stamps - EPOCH_S, source.stamps, atol=1e-6)
    assert np.array_equal(recording.acceleration, source.acceleration)
    assert recording.metadata == {"format": "ros2 bag", "topic": "/wrist/imu"}
    if storage == StoragePlugin.MCAP:  # the bag's MCAP file alone: ROS 2's CDR channel
        [file] = bag.glob("*.mcap")
        alone = read_recording(file)
        assert np.array_equal(alone.stamps, recording.stamps)
        assert np.array_equal(alone.acceleration, source.acceleration)
        assert alone.metadata == {"format": "mcap", "topic": "/wrist/imu"}


def test_a_ros1_bag_reads_as_its_samples(tmp_path: Path) -> None:
    source = short_recording(12)
    path = tmp_path / "wrist.bag"
    with Ros1Writer(path) as writer:
        connection = writer.add_connection("/imu", ROS_IMU, typestore=ROS1_TYPESTORE)
        for index, (stamp, acceleration) in enumerate(
            zip(source.stamps, source.acceleration, strict=True)
        ):
            cdr = TYPESTORE.serialize_cdr(ros_imu(EPOCH_S + stamp, acceleration), ROS_IMU)
            writer.write(connection, SECOND + index, TYPESTORE.cdr_to_ros1(cdr, ROS_IMU))
    recording = read_recording(path)
    assert np.allclose(recording.stamps - EPOCH_S, source.stamps, atol=1e-6)
    assert np.array_equal(recording.acceleration, source.acceleration)
    assert recording.metadata == {"format": "ros1 bag", "topic": "/imu"}
    path.with_name("empty.bag").write_bytes(b"#ROSBAG V2.0\n")
    with pytest.raises(RecordingError, match=r"empty.bag: not a readable ros1 bag \("):
        read_recording(path.with_name("empty.bag"))


def test_a_tandem_recording_reads_as_its_wearable_stream(tmp_path: Path) -> None:
    source = short_recording(35)
    recording = read_recording(tandem_recording(tmp_path / "run.mcap", source))
    assert np.array_equal(recording.stamps, source.stamps)
    assert np.array_equal(recording.acceleration, source.acceleration)
    assert recording.metadata == {"format": "mcap", "topic": "wearable/p7/imu", "wearer": "p7"}


def test_a_foreign_json_imu_channel_reads_with_its_stamps(tmp_path: Path) -> None:
    path = json_mcap(
        tmp_path / "bridge.mcap",
        [ros_json(5.0, 0.0, 0.1, 9.8), ros_json(5.02, 0.2, 0.0, 9.7), ros_json(5.04, 0, 0, 9.9)],
    )
    recording = read_recording(path)
    assert np.allclose(recording.stamps, (5.0, 5.02, 5.04))
    assert recording.acceleration.tolist() == [[0.0, 0.1, 9.8], [0.2, 0.0, 9.7], [0, 0, 9.9]]
    # without a header, the publish time
    path = json_mcap(tmp_path / "bare.mcap", [{"linear_acceleration": {"x": 1, "y": 2, "z": 3}}])
    assert read_recording(path).stamps.tolist() == [2.0]


def test_several_imu_topics_need_one_named(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "bag", short_recording(), extra=("/other/imu",))
    with pytest.raises(RecordingError) as error:
        read_recording(bag)
    assert str(error.value) == (
        f"{bag}: several IMU topics (/other/imu, /wrist/imu): name one (--topic)"
    )
    assert read_recording(bag, "/other/imu").metadata["topic"] == "/other/imu"
    with pytest.raises(RecordingError, match=r"bag: no topic /nope; IMU topics: /other/imu, /wr"):
        read_recording(bag, "/nope")


def bad_cdr_mcap(folder: Path) -> Path:
    """A ROS 2 MCAP file whose second ``sensor_msgs/msg/Imu`` message is cut short."""
    path = folder / "cdr.mcap"
    with path.open("wb") as stream:
        writer = McapWriter(stream)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(ROS_IMU, "ros2msg", b"")
        channel = writer.register_channel("/imu", "cdr", schema)
        good = TYPESTORE.serialize_cdr(ros_imu(1.0, np.zeros(3)), ROS_IMU)
        writer.add_message(channel, 1, good, 1)
        writer.add_message(channel, 2, good[:30], 2)
        writer.finish()
    return path


def backwards_bag(folder: Path) -> Path:
    """A bag whose fourth sample is stamped as its second."""
    source = short_recording(5)
    stamps = source.stamps.copy()
    stamps[3] = stamps[1]
    return write_bag(folder / "bag", Recording(stamps, source.acceleration))


@pytest.mark.parametrize(
    ("make", "topic", "expected"),
    [
        (
            lambda tmp: tandem_recording(tmp / "run.mcap", short_recording()),
            "har/gesture",
            r"run.mcap: topic har/gesture: Gesture, not an IMU stream .*; "
            r"IMU topics: wearable/p7/imu$",
        ),
        (
            bad_cdr_mcap,
            None,
            r"cdr.mcap: topic /imu, message 1: not a CDR sensor_msgs/msg/Imu \(",
        ),
        (
            backwards_bag,
            None,
            r"bag: topic /wrist/imu, message 3: time 1766000000.020000 s does "
            r"not follow 1766000000.040000 s$",
        ),
        (
            lambda tmp: json_mcap(tmp / "j.mcap", [ros_json(1.0, 0, 0, 9.8), {"x": 1}]),
            None,
            r"j.mcap: topic /imu, message 1: expected an object with linear_acceleration "
            r"\{x, y, z\} \(numbers\)$",
        ),
        (
            lambda tmp: json_mcap(tmp / "nan.mcap", [{"linear_acceleration": {"x": 0, "y": 0}}]),
            None,
            r"nan.mcap: topic /imu, message 0: expected an object with linear_acceleration",
        ),
        (
            lambda tmp: json_mcap(tmp / "other.mcap", [{"a": 1}], "Pose"),
            None,
            r"other.mcap: no IMU topic \(wearable/\{wearer\}/imu ImuBatch, sensor_msgs/msg/Imu "
            r"or a JSON IMU\); topics: /imu \(Pose\)$",
        ),
        (
            lambda tmp: (tmp / "folder").mkdir() or tmp / "folder",
            None,
            r"folder: a folder, but not a ROS 2 bag \(no metadata.yaml\)$",
        ),
        (
            lambda tmp: (
                (tmp / "cut.mcap").write_bytes(b"\x89MCAP0\r\n\x01garbage") and tmp / "cut.mcap"
            ),
            None,
            r"cut.mcap: damaged or cut short before any IMU message$",
        ),
        (
            lambda tmp: write_native(tmp / "r.csv", short_recording()) or tmp / "r.csv",
            "/imu",
            r"r.csv: a text recording, without topics \(topic '/imu'\)$",
        ),
    ],
    ids=[
        "not-imu",
        "bad-cdr",
        "backwards",
        "no-acceleration",
        "missing-axis",
        "foreign",
        "folder",
        "cut",
        "text-with-topic",
    ],
)
def test_a_bad_or_foreign_file_names_the_file_the_topic_and_what_is_wrong(
    tmp_path: Path, make, topic: str | None, expected: str
) -> None:
    path = make(tmp_path)
    with pytest.raises(RecordingError, match=expected) as error:
        read_recording(path, topic)
    assert str(error.value).startswith(str(path))


def test_inject_imu_says_what_is_wrong_before_it_streams(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = backwards_bag(tmp_path)
    code = main(["inject", "imu", str(bag)])  # no router needed: it reads first
    assert code == CONFIGURATION_EXIT
    out = capsys.readouterr().out
    assert out.startswith(f"tandem inject imu: {bag}: topic /wrist/imu, message 3: time ")


@pytest.fixture(scope="module")
def person_stream() -> Stream:
    """A simulated person at work (person 3 of the training spread), cut after its first
    four gestures (a few seconds after the end of the fourth)."""
    stream = record_stream(3, "train", 0.3, 0)
    first = stream.truth.gestures[:4]
    keep = stream.recording.stamps <= first[-1].t_end + 3.0
    recording = Recording(
        stream.recording.stamps[keep],
        stream.recording.acceleration[keep],
        stream.recording.metadata,
    )
    return Stream(recording, stream.truth._replace(gestures=first), stream.person)


def test_har_evaluate_reads_mcap_files_and_bags(
    tmp_path: Path, person_stream: Stream, capsys: pytest.CaptureFixture[str]
) -> None:
    """Each true gesture of the stream (with a second either side) as an example: a bag, or
    a Tandem recording, in its class's folder; ``tandem har evaluate`` with the shipped
    models recognises them as the text files of the same samples."""
    recording = person_stream.recording
    for kind in ("ros", "text"):
        for index, span in enumerate(person_stream.truth.gestures):
            keep = (recording.stamps >= span.t_start - 1.0) & (recording.stamps <= span.t_end + 1.0)
            cut = Recording(recording.stamps[keep], recording.acceleration[keep], {"wearer": "p3"})
            folder = tmp_path / kind / span.label
            folder.mkdir(parents=True, exist_ok=True)
            if kind == "text":
                write_native(folder / f"{index}.csv", cut)
            elif index % 2:
                write_bag(folder / f"bag-{index}", cut)
            else:
                tandem_recording(folder / f"{index}.mcap", cut, "p3")
    examples = load_dataset(tmp_path / "ros")
    assert sorted((e.label, e.path.name) for e in examples) == [
        ("pick_up", "0.mcap"),
        ("pick_up", "2.mcap"),
        ("put_down", "bag-1"),
        ("screwing", "bag-3"),
    ]
    texts = {e.label: e for e in load_dataset(tmp_path / "text")}
    for example in examples:
        assert example.recording.acceleration.shape[0] > 50
    reports = {}
    for kind in ("ros", "text"):
        assert main(["har", "evaluate", str(DEFAULT_MODELS), str(tmp_path / kind), "--json"]) == 0
        reports[kind] = json.loads(capsys.readouterr().out)
    assert reports["ros"]["accuracy"] == reports["text"]["accuracy"] == 1.0
    assert texts.keys() == {"pick_up", "put_down", "screwing"}


@pytest.mark.slow
def test_har_train_reads_mcap_files_and_bags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Four recordings per gesture of the synthetic generator (each the gesture alone), as
    text files, and the same samples as ROS 2 bags and Tandem recordings: ``tandem har
    train`` gives the same models from either folder."""
    for label in ASSEMBLY_GESTURES:
        for seed in range(4):
            generated = generate(label, 40.0, seed, person=Person.sample(seed))
            # no t_start, t_end: an MCAP file or a bag holds no span; the whole is the gesture
            recording = Recording(generated.stamps, generated.acceleration, {"wearer": f"s{seed}"})
            text = tmp_path / "text" / label / f"{seed}.csv"
            text.parent.mkdir(parents=True, exist_ok=True)
            write_native(text, recording)
            samples = read_recording(text)  # as rounded in the text file
            folder = tmp_path / "ros" / label
            folder.mkdir(parents=True, exist_ok=True)
            if seed % 2:
                write_bag(folder / f"{seed}-bag", samples, epoch_s=0.0)  # in the same order
            else:
                tandem_recording(folder / f"{seed}.mcap", samples, f"s{seed}")
    models = {}
    for kind in ("text", "ros"):
        out = tmp_path / f"{kind}.npz"
        assert main(["har", "train", str(tmp_path / kind), "--out", str(out)]) == 0
        models[kind] = load_models(out)
    capsys.readouterr()
    assert models["ros"].labels == models["text"].labels == tuple(sorted(ASSEMBLY_GESTURES))
    for ros, text in zip(models["ros"].models, models["text"].models, strict=True):
        assert ros.components == text.components
        assert np.allclose(ros.mean, text.mean, rtol=1e-6, atol=1e-9), ros.label
        assert np.allclose(ros.covariance, text.covariance, rtol=1e-6, atol=1e-9), ros.label
        assert np.isclose(ros.threshold, text.threshold, rtol=1e-6), ros.label


@pytest.mark.slow
def test_a_ros2_bag_of_a_persons_wrist_is_injected_and_har_recognises_its_gestures(
    router: Router, tmp_path: Path, person_stream: Stream
) -> None:
    bag = write_bag(tmp_path / "wrist", person_stream.recording, storage=StoragePlugin.MCAP)
    with Bus("listener", router.config) as bus, running_service(router, "har", quiet=True):
        heard = Recorder(bus, TOPICS.gesture)
        inject = subprocess.run(
            [*tandem_command("inject", "imu", str(bag), "--wearer", "person-3")],
            env=router.env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert inject.returncode == 0, inject.stdout + inject.stderr
        truth = person_stream.truth.gestures
        assert wait_for(lambda: len(heard.messages(TOPICS.gesture)) >= len(truth), 5.0)
        time.sleep(0.5)
        gestures = heard.messages(TOPICS.gesture)
    assert f"streamed {len(person_stream.recording.stamps)} samples" in inject.stdout
    assert [g.label for g in gestures] == [span.label for span in truth]
    for gesture, span in zip(gestures, truth, strict=True):
        assert gesture.wearer == "person-3"
        # on the bag's clock, over the true gesture
        start, end = gesture.t_start - EPOCH_S, gesture.t_end - EPOCH_S
        assert start < span.t_end and end > span.t_start, (gesture, span)
