"""The one place that talks to Zenoh.

A :class:`Bus` is a Zenoh session opened from a :class:`~tandem.config.BusConfig`, bound to a
key prefix and to the name of the process that owns it. It publishes typed messages as msgpack
(encoding ``application/msgpack``), decodes and validates everything it receives, counts what
went through and what was rejected, and undeclares everything it declared when closed.

Subscriber and queryable handlers run on Zenoh's threads: they must not block. Services hand
the work to their own thread (see :class:`tandem.service.Service`).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import zenoh

from tandem.config import BusConfig
from tandem.errors import TandemError
from tandem.messages import ALIVE_KEY, Topic
from tandem.schema import MAX_STRING, Message, MessageError

ENCODING = zenoh.Encoding("application/msgpack")
M = TypeVar("M", bound=Message)

log = logging.getLogger("tandem.bus")

RETRY_MAX_S = 0.2
"""A client retries a router that does not answer yet at least this often [s]: one started
with its cell joins within this of the router's start, before the services have started."""


class BusError(TandemError, RuntimeError):
    """The bus could not be opened or used."""


class NoReply(BusError):
    """A query got no valid reply in time."""


@dataclass
class BusCounters:
    """Messages accepted, sent and rejected, per key, and the last error."""

    received: dict[str, int] = field(default_factory=dict)
    published: dict[str, int] = field(default_factory=dict)
    errors: dict[str, int] = field(default_factory=dict)
    last_error: str = ""
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _last_logged: dict[str, float] = field(default_factory=dict, repr=False)
    _suppressed: dict[str, int] = field(default_factory=dict, repr=False)

    def count(self, table: dict[str, int], key: str) -> None:
        with self._lock:
            table[key] = table.get(key, 0) + 1

    def error(self, key: str, reason: str) -> None:
        """Counts an error on ``key`` and logs it, at most once per second per key. The line
        kept as the last error is cut to what a status message can carry."""
        line = f"{key}: {reason}"
        if len(line) > MAX_STRING:
            line = line[: MAX_STRING - 3] + "..."
        now = time.monotonic()
        with self._lock:
            self.errors[key] = self.errors.get(key, 0) + 1
            self.last_error = line
            if now - self._last_logged.get(key, -1.0) < 1.0:
                self._suppressed[key] = self._suppressed.get(key, 0) + 1
                return
            self._last_logged[key] = now
            suppressed = self._suppressed.pop(key, 0)
        more = f" ({suppressed} more on this key in the last second)" if suppressed else ""
        log.warning("rejected %s%s", line, more)

    def snapshot(self) -> tuple[dict[str, int], dict[str, int], dict[str, int], str]:
        with self._lock:
            return dict(self.received), dict(self.published), dict(self.errors), self.last_error


class Publisher(Generic[M]):
    """Publishes messages of one type on one key."""

    def __init__(self, bus: Bus, topic: Topic[M], key: str) -> None:
        self._bus = bus
        self._type = topic.message
        self._published = bus.counters.published
        self.key = key
        self._publisher = bus.session.declare_publisher(
            key,
            encoding=ENCODING,
            congestion_control=(
                zenoh.CongestionControl.DROP if topic.lossy else zenoh.CongestionControl.BLOCK
            ),
        )

    def put(self, message: M) -> None:
        """Encodes and publishes ``message``; raises :class:`MessageError` for a value msgpack
        cannot hold. The schema is checked by the receivers (:meth:`Message.validate` checks it
        here)."""
        if type(message) is not self._type:
            raise TypeError(f"{self.key} carries {self._type.__name__}, not {type(message)}")
        self._publisher.put(message.encode())
        self._published[self.key] = self._published.get(self.key, 0) + 1

    def matched(self) -> bool:
        """Whether some subscriber currently matches this key."""
        status = self._publisher.matching_status
        return bool(status.matching)  # type: ignore[attr-defined]  # zenoh's stub types it bool

    def undeclare(self) -> None:
        self._publisher.undeclare()


class Bus:
    """A Zenoh session for one Tandem process.

    Args:
        name: Who owns the session (service name); used in logs and liveliness.
        config: Bus configuration; read from the environment when omitted.
        mode: ``client`` (default) or ``router``.
        connect_timeout_s: How long to keep trying to reach a router [s].
    """

    def __init__(
        self,
        name: str,
        config: BusConfig | None = None,
        *,
        mode: str = "client",
        connect_timeout_s: float = 30.0,
    ) -> None:
        self.name = name
        self.config = config or BusConfig.from_env()
        self.counters = BusCounters()
        self._declared: list[Any] = []
        self.session = _open(self.config, mode, connect_timeout_s)

    # --- keys -----------------------------------------------------------------------------

    def key(self, topic: Topic[Any] | str, **parameters: str) -> str:
        """Full key of a topic (or of a relative key), with the prefix."""
        relative = topic.resolve(**parameters) if isinstance(topic, Topic) else topic
        return f"{self.config.prefix}/{relative}"

    def relative(self, key: str) -> str:
        """A full key without the prefix."""
        return key.removeprefix(self.config.prefix + "/")

    # --- declarations ---------------------------------------------------------------------

    def publisher(self, topic: Topic[M], **parameters: str) -> Publisher[M]:
        """Declares a publisher of ``topic`` (parameters fill the key's ``{name}`` chunks)."""
        publisher = Publisher(self, topic, self.key(topic, **parameters))
        self._declared.append(publisher)
        return publisher

    def subscribe(
        self, topic: Topic[M], handler: Callable[[M, str], None], **parameters: str
    ) -> zenoh.Subscriber:
        """Calls ``handler(message, key)`` for every valid message on ``topic``.

        Invalid payloads are counted and logged with the key and field, and never reach the
        handler. The handler runs on a Zenoh thread: it must return quickly.
        """
        decode = topic.message.decoder()
        subscription_key = self.key(topic, **parameters)
        exact = "*" not in subscription_key
        received = self.counters.received

        def on_sample(sample: zenoh.Sample) -> None:
            key = subscription_key if exact else str(sample.key_expr)
            try:
                message = decode(sample.payload.to_bytes())
            except MessageError as error:
                if sample.kind == zenoh.SampleKind.PUT:  # deletions carry no message
                    self.counters.error(key, str(error))
                return
            received[key] = received.get(key, 0) + 1  # one subscriber's callbacks are serial
            try:
                handler(message, key)
            except Exception as error:  # a handler bug must not kill Zenoh's thread
                log.exception("handler for %s failed", key)
                self.counters.error(key, f"handler failed: {type(error).__name__}: {error}")

        subscriber = self.session.declare_subscriber(subscription_key, on_sample)
        self._declared.append(subscriber)
        return subscriber

    def tap(self, pattern: str, handler: Callable[[str, bytes], None]) -> zenoh.Subscriber:
        """Calls ``handler(relative key, payload)`` for every put on keys matching ``pattern``
        (relative to the prefix, ``**`` for all), undecoded: for recorders, which keep what
        was said as it was said. The handler runs on a Zenoh thread: it must return quickly."""
        prefix = self.config.prefix + "/"

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.PUT:
                handler(str(sample.key_expr).removeprefix(prefix), sample.payload.to_bytes())

        subscriber = self.session.declare_subscriber(self.key(pattern), on_sample)
        self._declared.append(subscriber)
        return subscriber

    def queryable(
        self, topic: Topic[M], answer: Callable[[], M], **parameters: str
    ) -> zenoh.Queryable:
        """Answers queries on ``topic`` with ``answer()``, which must return quickly."""
        key = self.key(topic, **parameters)

        def on_query(query: zenoh.Query) -> None:
            try:
                payload = answer().encode()
            except Exception as error:
                self.counters.error(key, f"query failed: {type(error).__name__}: {error}")
                query.reply_err(f"{type(error).__name__}: {error}".encode())
                return
            query.reply(key, payload, encoding=ENCODING)
            self.counters.count(self.counters.published, key)

        queryable = self.session.declare_queryable(key, on_query)
        self._declared.append(queryable)
        return queryable

    def declare_alive(self) -> None:
        """Declares the liveliness token ``<prefix>/alive/<name>``."""
        token = self.session.liveliness().declare_token(
            self.key(ALIVE_KEY.format(service=self.name))
        )
        self._declared.append(token)

    # --- requests -------------------------------------------------------------------------

    def query(
        self, topic: Topic[M], timeout_s: float = 1.0, **parameters: str
    ) -> list[tuple[str, M | MessageError]]:
        """Queries ``topic``: one (key, message or error) per reply received in time."""
        return self.ask(topic, timeout_s, **parameters)()

    def ask(
        self, topic: Topic[M], timeout_s: float = 1.0, **parameters: str
    ) -> Callable[[], list[tuple[str, M | MessageError]]]:
        """Sends a query on ``topic`` now; the function returned waits for its replies (as
        :meth:`query` does), so that a message put in between follows the query."""
        receiver = self.session.get(self.key(topic, **parameters), timeout=timeout_s)

        def replies() -> list[tuple[str, M | MessageError]]:
            answers: list[tuple[str, M | MessageError]] = []
            for reply in receiver:
                if reply.ok is None:
                    failure = reply.err
                    said = failure.payload.to_bytes() if failure is not None else b"no reply"
                    error = said.decode("utf-8", "replace")
                    answers.append(("", MessageError(topic.message.__name__, "", error)))
                    continue
                key = str(reply.ok.key_expr)
                try:
                    answers.append((key, topic.message.decode(reply.ok.payload.to_bytes())))
                except MessageError as error:
                    self.counters.error(key, str(error))
                    answers.append((key, error))
            return answers

        return replies

    def query_one(self, topic: Topic[M], timeout_s: float = 1.0, **parameters: str) -> M:
        """The first valid reply to a query on ``topic``.

        Raises:
            NoReply: No valid reply came within ``timeout_s`` [s]; the message names the key
                and what the invalid replies said.
        """
        replies = self.query(topic, timeout_s, **parameters)
        return self.first_reply(topic, replies, timeout_s, **parameters)

    def first_reply(
        self,
        topic: Topic[M],
        replies: list[tuple[str, M | MessageError]],
        timeout_s: float,
        **parameters: str,
    ) -> M:
        """The first valid one of a query's ``replies``; raises NoReply naming the key and
        what the invalid replies said."""
        for _, reply in replies:
            if not isinstance(reply, MessageError):
                return reply
        key = self.key(topic, **parameters)
        said = "; ".join(str(reply) for _, reply in replies)
        raise NoReply(
            f"{key}: no valid reply within {timeout_s:g} s" + (f" ({said})" if said else "")
        )

    def alive(self, timeout_s: float = 1.0) -> list[str]:
        """Names of the processes whose liveliness token is visible now, sorted."""
        pattern = self.key(ALIVE_KEY.format(service="*"))
        names = set()
        for reply in self.session.liveliness().get(pattern, timeout=timeout_s):
            if reply.ok is not None:
                names.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
        return sorted(names)

    def watch_alive(self, handler: Callable[[str, bool], None]) -> zenoh.Subscriber:
        """Calls ``handler(name, alive)`` whenever a liveliness token appears or vanishes."""

        def on_sample(sample: zenoh.Sample) -> None:
            name = str(sample.key_expr).rsplit("/", 1)[-1]
            handler(name, sample.kind == zenoh.SampleKind.PUT)

        subscriber = self.session.liveliness().declare_subscriber(
            self.key(ALIVE_KEY.format(service="*")), on_sample, history=True
        )
        self._declared.append(subscriber)
        return subscriber

    # --- lifetime -------------------------------------------------------------------------

    def close(self) -> None:
        """Undeclares everything this bus declared, then closes the session."""
        while self._declared:
            entity = self._declared.pop()
            try:
                entity.undeclare()
            except zenoh.ZError as error:
                log.debug("undeclare failed: %s", error)
        self.session.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def _open(config: BusConfig, mode: str, connect_timeout_s: float) -> zenoh.Session:
    """Opens a session, retrying while no router answers (clients fail at once otherwise)."""
    zenoh_config = config.zenoh_config(mode)
    deadline = time.monotonic() + connect_timeout_s
    delay = 0.05
    while True:
        try:
            return zenoh.open(zenoh_config)
        except zenoh.ZError as error:
            endpoints = ", ".join(config.connect if mode == "client" else config.listen)
            if mode != "client" or time.monotonic() + delay > deadline:
                raise BusError(f"cannot open a {mode} session on {endpoints}: {error}") from error
            log.info("no router on %s yet; retrying", endpoints)
            time.sleep(delay)
            delay = min(delay * 2, RETRY_MAX_S)
            zenoh_config = config.zenoh_config(mode)
