"""``tandem foxglove``: a live Foxglove WebSocket server (``foxglove-sdk``) bridging the bus,
with the channels of a recording (docs/recording.md): one per key, JSON with its message
type's JSON Schema, and the derived ``foxglove/transforms``, ``foxglove/scene`` and
``foxglove/log`` (protobuf).

The bus decodes and checks each message (an invalid one is counted, as by every service);
Zenoh's callbacks only stamp it with the wall clock and queue it (they never block); one thread
logs it on its channel and the derived ones (the server queues it for each subscribed client,
dropping the oldest for a slow one). Read-only: it publishes nothing on the bus. In a secure
cell it joins as the principal ``foxglove`` (``--secure``).
"""

from __future__ import annotations

import logging
import queue
import signal
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import foxglove
from foxglove.websocket import ChannelView, Client, ServerListener

from tandem.acl import find_principal
from tandem.bus import Bus
from tandem.config import BusConfig
from tandem.mcaplog.channels import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    KeyFilter,
    encode_json,
    json_schema,
)
from tandem.mcaplog.foxglove import ENCODING as FOXGLOVE_ENCODING
from tandem.mcaplog.foxglove import (
    LOG,
    SCENE,
    SCHEMAS,
    TRANSFORMS,
    DerivedMessage,
    FoxgloveChannels,
)
from tandem.mcaplog.robotscene import ROBOT
from tandem.messages import SCHEMA_VERSION, TOPICS
from tandem.schema import Message

SERVER_NAME = "tandem"
PRINCIPAL = "foxglove"
"""Who the bridge is in a secure cell (:mod:`tandem.acl`)."""
DERIVED_SCHEMAS = {
    TRANSFORMS: "foxglove.FrameTransforms",
    SCENE: "foxglove.SceneUpdate",
    ROBOT: "foxglove.SceneUpdate",
    LOG: "foxglove.Log",
}
"""The derived channels and their schemas' names."""

log = logging.getLogger("tandem.mcaplog.live")

Sample = tuple[int, str, Message]
"""(log time [ns, Unix epoch], relative key, message)."""


class FoxgloveBridge:
    """Logs what the bus says on the channels of a ``foxglove`` context.

    Args:
        context: The context the server sends from.
        patterns: Key expressions relative to the prefix (all keys when empty).
        derived: Where the Foxglove channels come from (none without).
    """

    def __init__(
        self,
        context: foxglove.Context,
        patterns: Sequence[str] = (),
        derived: FoxgloveChannels | None = None,
    ) -> None:
        self.context = context
        self.filter = KeyFilter(patterns)
        self.derived = derived
        self.logged: dict[str, int] = {}
        self._channels: dict[str, foxglove.Channel] = {}
        self._queue: queue.SimpleQueue[Sample | str | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="foxglove-bridge", daemon=True)

    def start(self, bus: Bus) -> None:
        """Advertises the channels known beforehand (the selected keys without parameters,
        and the derived ones), so that a client can subscribe before their first message;
        starts the worker, then subscribes to every topic of its principal (``foxglove`` in
        :mod:`tandem.acl`: every published topic of the cell)."""
        for topic in find_principal(PRINCIPAL).subscribes:
            if "{" not in topic.key and self.filter.selects(topic.key):
                self._channel(topic.key, topic.message)
        if self.derived is not None:
            for name, schema in DERIVED_SCHEMAS.items():
                self._derived_channel(DerivedMessage(name, schema, b""))
        self._thread.start()
        put, clock, relative = self._queue.put, time.time_ns, bus.relative
        selects = self.filter.selects

        def on_message(message: Message, key: str) -> None:
            relative_key = relative(key)
            if selects(relative_key):
                put((clock(), relative_key, message))

        bus.subscribe(TOPICS.imu, on_message)
        bus.subscribe(TOPICS.human_hand, on_message)
        bus.subscribe(TOPICS.gesture, on_message)
        bus.subscribe(TOPICS.planner_state, on_message)
        bus.subscribe(TOPICS.suggestion, on_message)
        bus.subscribe(TOPICS.robot_command, on_message)
        bus.subscribe(TOPICS.robot_feedback, on_message)
        bus.subscribe(TOPICS.joint_command, on_message)
        bus.subscribe(TOPICS.joint_state, on_message)
        bus.subscribe(TOPICS.world_objects, on_message)

    def stop(self) -> None:
        """Logs what is still queued, then stops the worker (after the bus is closed)."""
        self._queue.put(None)
        self._thread.join()

    def add(self, key: str, message: Message, log_time_ns: int) -> None:
        """Logs one bus message (valid: the bus checked it) and what the Foxglove channels
        derive from it."""
        self._channel(key, type(message)).log(encode_json(message), log_time=log_time_ns)
        self.logged[key] = self.logged.get(key, 0) + 1
        if self.derived is not None:
            for derived in self.derived.derive(message, log_time_ns):
                self._derived_channel(derived).log(derived.data, log_time=log_time_ns)

    def _channel(self, key: str, message_type: type[Message]) -> foxglove.Channel:
        channel = self._channels.get(key)
        if channel is None:
            schema = foxglove.Schema(
                name=message_type.__name__,
                encoding=SCHEMA_ENCODING,
                data=json_schema(message_type),
            )
            channel = self._channels[key] = foxglove.Channel(
                key,
                schema=schema,
                message_encoding=MESSAGE_ENCODING,
                context=self.context,
                metadata={"schema_version": str(SCHEMA_VERSION)},
            )
        return channel

    def _derived_channel(self, derived: DerivedMessage) -> foxglove.Channel:
        channel = self._channels.get(derived.topic)
        if channel is None:
            schema = foxglove.Schema(
                name=derived.schema, encoding=FOXGLOVE_ENCODING, data=SCHEMAS[derived.schema]
            )
            channel = self._channels[derived.topic] = foxglove.Channel(
                derived.topic,
                schema=schema,
                message_encoding=FOXGLOVE_ENCODING,
                context=self.context,
            )
        return channel

    def send_robot(self) -> None:
        """Logs Baxter's links again (on the worker thread): for a client that subscribed."""
        self._queue.put(ROBOT)

    def _run(self) -> None:
        get = self._queue.get
        while True:
            sample = get()
            if sample is None:
                return
            try:
                if isinstance(sample, str):
                    if self.derived is not None:
                        robot = self.derived.robot
                        self._derived_channel(robot).log(robot.data, log_time=time.time_ns())
                else:
                    self.add(sample[1], sample[2], sample[0])
            except Exception:  # one bad message must not end the bridge
                log.exception(
                    "bridging %s failed", sample if isinstance(sample, str) else sample[1]
                )


class RobotForNewcomers(ServerListener):
    """Has Baxter's links logged again whenever a client subscribes to them, as a recording
    has them from its start (called on a server thread)."""

    def __init__(self, bridge: FoxgloveBridge) -> None:
        self.bridge = bridge

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        if channel.topic == ROBOT:
            self.bridge.send_robot()


def serve(
    config: BusConfig,
    host: str,
    port: int,
    patterns: Sequence[str],
    derived: bool = True,
) -> dict[str, Any]:
    """Serves the bus to Foxglove clients on ``host``:``port`` until SIGINT or SIGTERM;
    returns what it bridged."""
    KeyFilter(patterns)  # bad patterns are refused before anything starts
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    context = foxglove.Context()
    bridge = FoxgloveBridge(context, patterns, FoxgloveChannels() if derived else None)
    server = foxglove.start_server(
        name=SERVER_NAME,
        host=host,
        port=port,
        context=context,
        server_listener=RobotForNewcomers(bridge),
    )
    started = time.monotonic()
    bus = Bus(PRINCIPAL, config)
    try:
        bridge.start(bus)
        selected = " ".join(patterns) or "**"
        print(f"bridging {selected} on ws://{host}:{server.port}", file=sys.stderr, flush=True)
        stop.wait()
    finally:
        bus.close()
        bridge.stop()
        server.stop()
    return {
        "wall_s": time.monotonic() - started,
        "logged": dict(sorted(bridge.logged.items())),
        "invalid": {bus.relative(key): count for key, count in bus.counters.errors.items()},
    }
