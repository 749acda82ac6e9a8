"""``tandem foxglove`` as a process on a real router with a kinematic backend: a Foxglove
WebSocket client (``websockets``, subprotocol ``foxglove.sdk.v1``) subscribes and
receives joint states, gestures and the derived Foxglove channels, each decoded with the
schema the server advertised."""

from __future__ import annotations

import base64
import json
import re
import signal
import struct
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from google.protobuf import descriptor_pool, message_factory
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from websockets.sync.client import ClientConnection, connect

from support.bus import running_service
from support.router import Router, wait_for
from tandem.launcher import tandem_command
from tandem.mcaplog.channels import decode_json, json_schema
from tandem.messages import Gesture, JointState

SUBPROTOCOL = "foxglove.sdk.v1"
"""What foxglove-sdk 0.30 speaks: the successor of ``foxglove.websocket.v1``, the same
frames; Foxglove opens it as a "Foxglove WebSocket" connection."""
MESSAGE_DATA = 0x01
WANTED = (
    "robot/joint_state",
    "har/gesture",
    "foxglove/transforms",
    "foxglove/log",
    "foxglove/robot",
)


@pytest.fixture
def bridge(router: Router, tmp_path: Path) -> Iterator[str]:
    """``tandem foxglove --port 0`` on the router; yields its address once it says it."""
    errors = tmp_path / "foxglove.stderr"
    process = subprocess.Popen(
        [*tandem_command("foxglove", "--port", "0")],
        env=router.env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=errors.open("w"),
        text=True,
    )
    try:
        assert wait_for(lambda: " on ws://" in errors.read_text(), 60.0), errors.read_text()
        [address] = re.findall(r"ws://\S+", errors.read_text())
        yield address
    finally:
        process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=30)
    assert process.returncode == 0, errors.read_text()
    report = json.loads(out)
    assert report["logged"]["robot/joint_state"] > 0 and report["invalid"] == {}


class Client:
    """A Foxglove WebSocket client that subscribes to the :data:`WANTED` channels as they are
    advertised and keeps what it receives on them."""

    def __init__(self, connection: ClientConnection) -> None:
        self.connection = connection
        self.channels: dict[int, dict[str, Any]] = {}
        self.subscriptions: dict[int, dict[str, Any]] = {}
        self.received: dict[str, list[tuple[int, bytes]]] = {topic: [] for topic in WANTED}
        self.server_info: dict[str, Any] = {}

    def pump(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = self.connection.recv(timeout=left)
            except TimeoutError:
                return
            if isinstance(frame, str):
                self._control(json.loads(frame))
                continue
            assert frame[0] == MESSAGE_DATA, frame[:1]
            subscription, log_time = struct.unpack_from("<IQ", frame, 1)
            channel = self.subscriptions[subscription]
            self.received[channel["topic"]].append((log_time, frame[13:]))

    def _control(self, message: dict[str, Any]) -> None:
        if message["op"] == "serverInfo":
            self.server_info = message
        elif message["op"] == "advertise":
            new = []
            for channel in message["channels"]:
                self.channels[channel["id"]] = channel
                if channel["topic"] in WANTED:
                    subscription = len(self.subscriptions) + 1
                    self.subscriptions[subscription] = channel
                    new.append({"id": subscription, "channelId": channel["id"]})
            if new:
                self.connection.send(json.dumps({"op": "subscribe", "subscriptions": new}))

    def channel(self, topic: str) -> dict[str, Any]:
        return next(c for c in self.channels.values() if c["topic"] == topic)


def protobuf_class(channel: dict[str, Any]) -> Any:
    """The message class of a protobuf channel, from its advertised schema alone (base64 of a
    ``FileDescriptorSet``, as the protocol has it)."""
    files = FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


@pytest.mark.slow
def test_a_foxglove_client_receives_joint_states_and_gestures(router: Router, bridge: str) -> None:
    with (
        running_service(
            router,
            "sim",
            *("-m", "tandem", "run", "sim", "--backend", "kinematic", "--headless"),
            quiet=True,
        ),  # fmt: skip
        connect(bridge, subprotocols=[SUBPROTOCOL], open_timeout=10, max_size=2**26) as connection,  # type: ignore[list-item]
    ):
        assert connection.subprotocol == SUBPROTOCOL
        client = Client(connection)
        client.pump(3.0)
        assert client.server_info["name"] == "tandem"
        labels = ("pick_up", "put_down")
        for label in labels:
            inject = subprocess.run(
                [*tandem_command("inject", "gesture", label, "--wearer", "fox")],
                env=router.env,
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert inject.returncode == 0, inject.stdout + inject.stderr
            client.pump(1.0)
        client.pump(1.0)
    states = client.received["robot/joint_state"]
    assert len(states) > 250, len(states)  # 250 a second, for seconds
    joint_channel = client.channel("robot/joint_state")
    assert (joint_channel["encoding"], joint_channel["schemaEncoding"]) == ("json", "jsonschema")
    assert json.loads(joint_channel["schema"]) == json.loads(json_schema(JointState))
    decoded = [decode_json(JointState, data) for _, data in states]
    stamps = [state.stamp for state in decoded]  # type: ignore[attr-defined]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    assert "left_s0" in decoded[0].names  # type: ignore[attr-defined]
    gestures = [decode_json(Gesture, data) for _, data in client.received["har/gesture"]]
    assert [(g.label, g.wearer, g.source) for g in gestures] == [  # type: ignore[attr-defined]
        (label, "fox", "inject") for label in labels
    ]
    log_class = protobuf_class(client.channel("foxglove/log"))
    entries = [log_class.FromString(data).message for _, data in client.received["foxglove/log"]]
    assert entries == [f"gesture {label} (1.00) by fox" for label in labels]
    transforms_class = protobuf_class(client.channel("foxglove/transforms"))
    links = [
        transforms_class.FromString(data) for _, data in client.received["foxglove/transforms"]
    ]
    frames = {t.child_frame_id for message in links for t in message.transforms}
    assert {"left_gripper", "right_gripper", "torso"} <= frames
    assert len(links) > 50  # 50 a second at most, of Baxter's links, and the objects'
    # Baxter's links with their meshes: on subscribing, and with the first joint state if
    # that came later
    scene_class = protobuf_class(client.channel("foxglove/robot"))
    [robot, *_] = [scene_class.FromString(data) for _, data in client.received["foxglove/robot"]]
    assert len(robot.entities) == 38 and sum(len(e.models) for e in robot.entities) == 28
