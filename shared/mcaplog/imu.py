"""Wrist accelerometer streams from the ecosystem's files, as a
:class:`~tandem.recordings.Recording` (what ``tandem inject imu`` streams and HAR trains on):

- an MCAP file: Tandem's own recording (``wearable/<wearer>/imu``, ``ImuBatch`` as JSON), a
  ROS 2 recording (``sensor_msgs/msg/Imu``, CDR-encoded), or any channel of JSON-encoded
  ``sensor_msgs/Imu``-like objects (``linear_acceleration`` with ``x``, ``y``, ``z`` [m/s^2],
  the time in ``header.stamp`` ``sec`` and ``nanosec`` or ``nsec``, else the publish time);
- a ROS 2 bag (its folder, with ``metadata.yaml``; SQLite or MCAP storage) or a ROS 1 bag
  (``.bag``), read with ``rosbags``: a topic of ``sensor_msgs/Imu``.

Only the linear acceleration is used (with gravity, as ROS's REP 145 and the wearable give
it). A file with one IMU topic needs no topic named; with several, one must be. Every error
names the file, the topic where there is one, and what is wrong; nothing is streamed then.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from tandem.mcaplog.channels import SCHEMA_ENCODING, decode_json
from tandem.messages import TOPICS, ImuBatch
from tandem.recordings import Recording, RecordingError
from tandem.schema import MessageError

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS_IMU = "sensor_msgs/msg/Imu"
ROS_IMU_NAMES = (ROS_IMU, "sensor_msgs/Imu")
"""Schema names of ``sensor_msgs/Imu`` (ROS 2's, and ROS 1's as some JSON bridges name it)."""
BAG_METADATA = "metadata.yaml"
ROS1_BAG_SUFFIX = ".bag"
_TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)


def is_imu_file(path: Path) -> bool:
    """Whether ``path`` is read here: a folder (a ROS 2 bag), a ROS 1 bag (``.bag``) or a
    file starting with MCAP's magic."""
    if path.is_dir() or path.suffix == ROS1_BAG_SUFFIX:
        return True
    try:
        with path.open("rb") as stream:
            return stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


def read_imu_file(path: str | Path, topic: str | None = None) -> Recording:
    """The accelerometer stream of ``topic`` (default: the file's only IMU topic) in an MCAP
    file, a ROS 2 bag's folder or a ROS 1 bag; metadata ``format`` (``mcap``, ``ros2 bag``,
    ``ros1 bag``), ``topic`` and, for a Tandem recording, ``wearer``.

    Raises:
        RecordingError: The file cannot be read, has no such IMU topic (or several and none
            named), or a message of it is malformed, not finite, or goes back in time.
    """
    path = Path(path)
    if path.is_dir() or path.suffix == ROS1_BAG_SUFFIX:
        return _read_bag(path, topic)
    return _read_mcap(path, topic)


@dataclass
class _Stream:
    """The samples of one IMU topic being gathered."""

    kind: str
    """``tandem``, ``cdr`` or ``json``."""
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)
    """(log time [ns], publish time [ns], data) of each message."""


def _read_mcap(path: Path, topic: str | None) -> Recording:
    streams: dict[str, _Stream] = {}
    others: dict[str, str] = {}
    truncated = False
    for channel, schema, message in _mcap_records(path):
        if channel is None:
            truncated = True
            break
        stream = streams.get(channel.topic)
        if stream is None:
            if channel.topic in others:
                continue
            kind = _imu_kind(channel, schema)
            if kind is None:
                others[channel.topic] = schema.name if schema else channel.message_encoding
                continue
            stream = streams[channel.topic] = _Stream(kind)
        assert message is not None
        stream.messages.append((message.log_time, message.publish_time, message.data))
    if truncated and not streams:
        raise RecordingError(f"{path}: damaged or cut short before any IMU message")
    chosen = _choose(path, topic, sorted(streams), others)
    stream = streams[chosen]
    where = f"{path}: topic {chosen}"
    if stream.kind == "tandem":
        samples = _tandem_samples(where, stream.messages)
    elif stream.kind == "cdr":
        samples = (
            (index, _ros_sample(where, index, _deserialize(where, index, data), publish))
            for index, (_, publish, data) in enumerate(stream.messages)
        )
    else:
        samples = (
            (index, _json_sample(where, index, data, publish))
            for index, (_, publish, data) in enumerate(stream.messages)
        )
    metadata = {"format": "mcap", "topic": chosen}
    if stream.kind == "tandem":
        wearer = chosen.split("/")[1]
        metadata["wearer"] = wearer
    if truncated:
        metadata["truncated"] = "yes"
    return _recording(where, samples, metadata)


def _mcap_records(
    path: Path,
) -> Iterator[tuple[Channel | None, Schema | None, McapMessage | None]]:
    """(channel, its schema, message) of every message; (None, None, None) once, at the end of
    a file cut short (a recorder killed before its footer)."""
    try:
        stream = path.open("rb")
    except OSError as error:
        raise RecordingError(f"{path}: cannot read ({error.strerror})") from None
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with stream:
        records = iter(StreamReader(stream, skip_magic=False).records)
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except (McapError, EOFError, ValueError, struct.error) as error:
                if stream.tell() <= len(MCAP_MAGIC):
                    raise RecordingError(f"{path}: not an MCAP file ({error or 'empty'})") from None
                yield None, None, None
                return
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, McapMessage):
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise RecordingError(
                        f"{path}: a message on channel {record.channel_id}, "
                        "which no channel record declares"
                    )
                yield channel, schemas.get(channel.schema_id), record


def _imu_kind(channel: Channel, schema: Schema | None) -> str | None:
    """How an MCAP channel carries IMU samples, ``None`` when it does not."""
    name = schema.name if schema is not None else ""
    if (
        name == ImuBatch.__name__
        and schema is not None
        and schema.encoding == SCHEMA_ENCODING
        and channel.message_encoding == "json"
    ):
        return "tandem"
    if name in ROS_IMU_NAMES and channel.message_encoding == "cdr":
        return "cdr"
    if name in ROS_IMU_NAMES and channel.message_encoding == "json":
        return "json"
    if channel.message_encoding == "json" and name.rsplit("/", 1)[-1].lower() == "imu":
        return "json"
    return None


def _choose(path: Path, topic: str | None, imu: list[str], others: dict[str, str]) -> str:
    """The IMU topic to read: ``topic``, or the only one there is."""
    listed = ", ".join(imu) if imu else "none"
    if topic is not None:
        if topic in imu:
            return topic
        if topic in others:
            raise RecordingError(
                f"{path}: topic {topic}: {others[topic]}, not an IMU stream "
                f"({TOPICS.imu.key} ImuBatch, {ROS_IMU} or a JSON IMU); IMU topics: {listed}"
            )
        raise RecordingError(f"{path}: no topic {topic}; IMU topics: {listed}")
    if len(imu) == 1:
        return imu[0]
    if not imu:
        found = ", ".join(f"{name} ({kind})" for name, kind in sorted(others.items()))
        raise RecordingError(
            f"{path}: no IMU topic ({TOPICS.imu.key} ImuBatch, {ROS_IMU} or a JSON IMU); "
            f"topics: {found or 'none'}"
        )
    raise RecordingError(f"{path}: several IMU topics ({listed}): name one (--topic)")


def _tandem_samples(
    where: str, messages: list[tuple[int, int, bytes]]
) -> Iterator[tuple[int, tuple[float, float, float, float]]]:
    for index, (_, _, data) in enumerate(messages):
        try:
            batch = decode_json(ImuBatch, data)
        except MessageError as error:
            raise RecordingError(f"{where}, message {index}: {error}") from None
        assert isinstance(batch, ImuBatch)
        for stamp, (x, y, z) in zip(batch.stamps, batch.acceleration, strict=True):
            yield index, (stamp, x, y, z)


def _deserialize(where: str, index: int, data: bytes) -> Any:
    try:
        return _TYPESTORE.deserialize_cdr(data, ROS_IMU)
    except SerdeError as error:
        raise RecordingError(f"{where}, message {index}: not a CDR {ROS_IMU} ({error})") from None


def _ros_sample(
    where: str, index: int, message: Any, fallback_ns: int
) -> tuple[float, float, float, float]:
    """(time [s], acceleration [m/s^2]) of a deserialised ``sensor_msgs/msg/Imu``; the
    header's stamp, or ``fallback_ns`` when it is zero (drivers that leave it unset)."""
    stamp = message.header.stamp
    stamp_ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    acceleration = message.linear_acceleration
    return (
        (stamp_ns or fallback_ns) / 1e9,
        float(acceleration.x),
        float(acceleration.y),
        float(acceleration.z),
    )


def _json_sample(
    where: str, index: int, data: bytes, fallback_ns: int
) -> tuple[float, float, float, float]:
    """(time [s], acceleration [m/s^2]) of a JSON ``sensor_msgs/Imu``-like object."""
    what = f"{where}, message {index}"
    try:
        plain = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise RecordingError(f"{what}: not JSON ({error})") from None
    acceleration = plain.get("linear_acceleration") if isinstance(plain, dict) else None
    if not isinstance(acceleration, dict) or not all(
        _is_number(acceleration.get(axis)) for axis in "xyz"
    ):
        raise RecordingError(
            f"{what}: expected an object with linear_acceleration {{x, y, z}} (numbers)"
        )
    stamp_ns = fallback_ns
    stamp = plain.get("header", {}).get("stamp") if isinstance(plain.get("header"), dict) else None
    if isinstance(stamp, dict):
        seconds, nanoseconds = stamp.get("sec"), stamp.get("nanosec", stamp.get("nsec", 0))
        if not (isinstance(seconds, int) and isinstance(nanoseconds, int)):
            raise RecordingError(f"{what}: header.stamp: expected integer sec and nanosec")
        stamp_ns = seconds * 1_000_000_000 + nanoseconds or fallback_ns
    return (
        stamp_ns / 1e9,
        float(acceleration["x"]),
        float(acceleration["y"]),
        float(acceleration["z"]),
    )


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _read_bag(path: Path, topic: str | None) -> Recording:
    kind = "ros2 bag" if path.is_dir() else "ros1 bag"
    if path.is_dir() and not (path / BAG_METADATA).is_file():
        raise RecordingError(f"{path}: a folder, but not a ROS 2 bag (no {BAG_METADATA})")
    try:
        with AnyReader([path], default_typestore=_TYPESTORE) as reader:
            imu = sorted({c.topic for c in reader.connections if c.msgtype == ROS_IMU})
            others = {c.topic: c.msgtype for c in reader.connections if c.msgtype != ROS_IMU}
            chosen = _choose(path, topic, imu, others)
            where = f"{path}: topic {chosen}"
            connections = [c for c in reader.connections if c.topic == chosen]
            samples = []
            for index, (connection, log_ns, data) in enumerate(reader.messages(connections)):
                try:
                    message = reader.deserialize(data, connection.msgtype)
                except SerdeError as error:
                    raise RecordingError(
                        f"{where}, message {index}: not a CDR {ROS_IMU} ({error})"
                    ) from None
                samples.append((index, _ros_sample(where, index, message, log_ns)))
    except (AnyReaderError, OSError) as error:
        raise RecordingError(f"{path}: not a readable {kind} ({error})") from None
    return _recording(where, samples, {"format": kind, "topic": chosen})


def _recording(
    where: str,
    samples: Iterable[tuple[int, tuple[float, float, float, float]]],
    metadata: dict[str, str],
) -> Recording:
    """The samples as a recording, each finite and later than the one before."""
    rows: list[tuple[float, float, float, float]] = []
    for index, row in samples:
        if not all(math.isfinite(value) for value in row):
            raise RecordingError(f"{where}, message {index}: not finite: {row}")
        if rows and row[0] <= rows[-1][0]:
            raise RecordingError(
                f"{where}, message {index}: time {row[0]:.6f} s does not follow {rows[-1][0]:.6f} s"
            )
        rows.append(row)
    if not rows:
        raise RecordingError(f"{where}: no samples")
    data = np.asarray(rows)
    return Recording(data[:, 0].copy(), data[:, 1:].copy(), metadata)
