"""The bus against a real router and real processes on loopback."""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from collections.abc import Iterator

import msgpack
import pytest
import zenoh

from support.bus import ECHO, running_service, service_status
from support.router import Router, wait_for
from tandem.bus import Bus, BusError, NoReply
from tandem.config import BusConfig
from tandem.messages import TOPICS, Gesture, ServiceStatus, Suggestion
from tandem.schema import MAX_STRING, MessageError


def gesture(label: str = "pick_up", seq: int = 1) -> Gesture:
    return Gesture(label=label, confidence=0.9, t_start=1.0, t_end=2.0, wearer="w", seq=seq)


@pytest.fixture
def echo(router: Router) -> Iterator[subprocess.Popen[str]]:
    """The echo service running in its own process, once it is alive."""
    with running_service(router, "echo", ECHO, ready_s=15.0) as process:
        yield process


def test_publish_subscribe_across_processes(router: Router, echo) -> None:
    received: list[Suggestion] = []
    with Bus("test", router.config) as bus:
        bus.subscribe(TOPICS.suggestion, lambda message, key: received.append(message))
        publisher = bus.publisher(TOPICS.gesture)
        assert wait_for(publisher.matched)
        for seq, label in enumerate(["pick_up", "put_down", "screwing"], start=1):
            publisher.put(gesture(label, seq))
        assert wait_for(lambda: len(received) == 3)
        assert [message.text for message in received] == ["pick_up", "put_down", "screwing"]
        status = service_status(bus, "echo")
        assert status.health["seen"] == 3
        assert status.received[f"{router.config.prefix}/har/gesture"] == 3
        assert status.errors == {}


def test_bad_payloads_are_counted_and_change_nothing(router: Router, echo) -> None:
    key = f"{router.config.prefix}/har/gesture"
    valid = gesture().to_dict() | {"v": 1}
    bad_payloads = [
        b"\xc1\xff not msgpack",
        msgpack.packb([1, 2, 3]),
        msgpack.packb(valid | {"confidence": float("nan")}),
        msgpack.packb(valid | {"confidence": "high"}),
        msgpack.packb(valid | {"label": "x" * 100_000}),
        msgpack.packb(valid | {"unexpected": 1}),
        msgpack.packb({k: v for k, v in valid.items() if k != "label"}),
        msgpack.packb(valid | {"v": 99}),
    ]
    with Bus("test", router.config) as bus:
        raw = bus.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        assert wait_for(lambda: raw.matching_status.matching)
        for payload in bad_payloads:
            raw.put(payload)
        assert wait_for(
            lambda: sum(service_status(bus, "echo").errors.values()) == len(bad_payloads)
        )
        status = service_status(bus, "echo")
        assert status.health["seen"] == 0
        assert status.errors == {key: len(bad_payloads)}
        assert status.last_error.startswith(f"{key}: Gesture.v:")
        # still serving: a valid message goes through after the bad ones
        bus.publisher(TOPICS.gesture).put(gesture())
        assert wait_for(lambda: service_status(bus, "echo").health["seen"] == 1)
        raw.undeclare()
    assert echo.poll() is None


def test_bad_payload_errors_name_the_field(router: Router, echo) -> None:
    key = f"{router.config.prefix}/har/gesture"
    payload = msgpack.packb(gesture().to_dict() | {"v": 1, "confidence": float("inf")})
    with Bus("test", router.config) as bus:
        raw = bus.session.declare_publisher(key)
        assert wait_for(lambda: raw.matching_status.matching)
        raw.put(payload)
        assert wait_for(lambda: service_status(bus, "echo").last_error != "")
        assert service_status(bus, "echo").last_error == (
            f"{key}: Gesture.confidence: must be a finite number <= 1.0"
        )
        raw.undeclare()
    echo.terminate()
    stderr = echo.communicate(timeout=10)[1]
    assert "Gesture.confidence: must be a finite number <= 1.0" in stderr


def test_an_error_too_long_for_a_status_is_cut_and_the_status_still_answers(
    router: Router, echo
) -> None:
    key = f"{router.config.prefix}/har/gesture"
    field = "x" * (2 * MAX_STRING)
    payload = msgpack.packb(gesture().to_dict() | {"v": 1, field: 1})
    with Bus("test", router.config) as bus:
        raw = bus.session.declare_publisher(key)
        assert wait_for(lambda: raw.matching_status.matching)
        raw.put(payload)
        assert wait_for(lambda: service_status(bus, "echo").errors.get(key) == 1)
        last_error = service_status(bus, "echo").last_error
        assert len(last_error) == MAX_STRING and last_error.endswith("x...")
        assert last_error.startswith(f"{key}: Gesture.xxx")
        raw.undeclare()


def test_an_invalid_message_sent_typed_is_rejected_by_its_receiver(router: Router, echo) -> None:
    invalid = Gesture(label="x", confidence=1.5, t_start=0.0, t_end=1.0, wearer="w", seq=0)
    with pytest.raises(MessageError, match=r"^Gesture.confidence: must be a finite number <="):
        invalid.validate()  # what a sender may check before it publishes
    with Bus("test", router.config) as bus:
        publisher = bus.publisher(TOPICS.gesture)
        assert wait_for(publisher.matched)
        publisher.put(invalid)
        assert wait_for(lambda: service_status(bus, "echo").last_error != "")
        status = service_status(bus, "echo")
        assert status.last_error.endswith("Gesture.confidence: must be a finite number <= 1.0")
        assert status.health["seen"] == 0


def test_query_times_out_without_answer(router: Router) -> None:
    with Bus("test", router.config) as bus:
        started = time.monotonic()
        assert bus.query(TOPICS.status, 0.3, service="nobody") == []
        assert time.monotonic() - started < 2.0


def test_query_one_gives_the_reply_or_says_why_there_is_none(router: Router, echo) -> None:
    with Bus("test", router.config) as bus:
        status = bus.query_one(TOPICS.status, 2.0, service="echo")
        assert isinstance(status, ServiceStatus) and status.service == "echo"
        with pytest.raises(NoReply, match=r"/nobody/status: no valid reply within 0.3 s$"):
            bus.query_one(TOPICS.status, 0.3, service="nobody")
        # a reply that does not decode as the topic's message is no reply, and says why
        key = bus.key(TOPICS.status, service="liar")
        liar = bus.session.declare_queryable(key, lambda query: query.reply(key, b"\x01"))
        with pytest.raises(NoReply, match=r"/liar/status: no valid reply .*ServiceStatus"):
            bus.query_one(TOPICS.status, 1.0, service="liar")
        liar.undeclare()


def watch_the_echo(bus: Bus) -> threading.Event:
    """Watches the echo's liveliness: returns the event set once its token is gone, after the
    watch has seen it (a kill before the watch is in place would go unseen)."""
    seen, gone = threading.Event(), threading.Event()
    bus.watch_alive(lambda name, alive: (seen if alive else gone).set() if name == "echo" else None)
    assert seen.wait(10.0), "the echo's liveliness token was never seen"
    return gone


def test_liveliness_is_lost_on_sigkill(router: Router, echo) -> None:
    with Bus("test", router.config) as bus:
        gone = watch_the_echo(bus)
        echo.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        assert gone.wait(2.0), "liveliness token of a killed process stayed"
        assert time.monotonic() - killed < 1.0
        assert "echo" not in bus.alive(0.5)


def test_frozen_process_is_dropped_within_the_lease(router: Router, echo) -> None:
    with Bus("test", router.config) as bus:
        gone = watch_the_echo(bus)
        echo.send_signal(signal.SIGSTOP)
        frozen = time.monotonic()
        try:
            assert gone.wait(3.0), "a frozen process kept its liveliness token"
            assert time.monotonic() - frozen < 1.5  # lease 1 s, keep-alive every 0.25 s
        finally:
            echo.send_signal(signal.SIGCONT)


def test_sigterm_shuts_down_cleanly(router: Router, echo) -> None:
    echo.send_signal(signal.SIGTERM)
    started = time.monotonic()
    assert echo.wait(timeout=5) == 0
    assert time.monotonic() - started < 3.0
    assert "echo stopped" in echo.communicate()[1]


def test_sigint_shuts_down_cleanly(router: Router, echo) -> None:
    echo.send_signal(signal.SIGINT)
    assert echo.wait(timeout=5) == 0


def test_prefix_separates_work_cells(router: Router, echo) -> None:
    other = BusConfig(connect=router.config.connect, prefix="othercell")
    with Bus("test", other) as bus:
        publisher = bus.publisher(TOPICS.gesture)
        publisher.put(gesture())
        assert bus.alive(0.5) == []
    with Bus("test", router.config) as bus:
        time.sleep(0.2)
        assert service_status(bus, "echo").health["seen"] == 0


def test_publisher_refuses_values_msgpack_cannot_hold(router: Router) -> None:
    with Bus("test", router.config) as bus:
        publisher = bus.publisher(TOPICS.gesture)
        huge = Gesture(label="x", confidence=1, t_start=0, t_end=1, wearer="w", seq=2**64)
        with pytest.raises(MessageError, match=r"^Gesture.seq: can't serialize ints"):
            publisher.put(huge)
        strange = Gesture(label="x", confidence=1, t_start=0, t_end=1, wearer=object(), seq=0)
        with pytest.raises(MessageError, match=r"^Gesture.wearer: cannot encode a object$"):
            publisher.put(strange)
        assert bus.counters.published == {}


def test_client_without_router_fails_clearly() -> None:
    config = BusConfig(connect=("tcp/127.0.0.1:9",))
    with pytest.raises(BusError, match=r"cannot open a client session on tcp/127.0.0.1:9"):
        Bus("test", config, connect_timeout_s=0.2)


def test_zenoh_sessions_use_msgpack_encoding(router: Router) -> None:
    encodings: list[str] = []
    with Bus("test", router.config) as bus:
        raw = bus.session.declare_subscriber(
            bus.key(TOPICS.gesture), lambda sample: encodings.append(str(sample.encoding))
        )
        publisher = bus.publisher(TOPICS.gesture)
        assert wait_for(publisher.matched)
        publisher.put(gesture())
        assert wait_for(lambda: encodings == ["application/msgpack"])
        raw.undeclare()
