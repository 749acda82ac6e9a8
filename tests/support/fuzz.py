"""Malformed payloads for a message type: what a fuzzed subscriber must reject and survive;
and a raw publisher to send them."""

from __future__ import annotations

import random
from collections.abc import Iterator

import msgpack
from zenoh import CongestionControl

from tandem.bus import Bus
from tandem.schema import MAX_ITEMS, VERSION_FIELD, Message, MessageError

WRONG_VALUES: tuple[object, ...] = (
    float("nan"),
    float("inf"),
    -float("inf"),
    "text",
    b"\x00\x01",
    None,
    True,
    2**64 - 1,
    -1,
    [],
    {},
    [float("nan")] * 3,
    list(range(MAX_ITEMS + 1)),
    "x" * 100_000,
    {"nested": {"deeper": [1, 2, {"x": float("nan")}]}},
)


def _random_structure(rng: random.Random, depth: int = 0) -> object:
    kind = rng.randrange(6 if depth < 3 else 3)
    if kind == 0:
        return rng.randint(-(2**40), 2**40)
    if kind == 1:
        return rng.choice(["", "v", "label", "id", "\u00e9\u00e8", "x" * rng.randrange(50)])
    if kind == 2:
        return rng.choice([rng.random(), float("nan"), float("inf")])
    if kind == 3:
        return [_random_structure(rng, depth + 1) for _ in range(rng.randrange(5))]
    if kind == 4:
        return {str(rng.randrange(9)): _random_structure(rng, depth + 1) for _ in range(3)}
    return {VERSION_FIELD: 1, "id": _random_structure(rng, depth + 1)}


def _candidates(valid: Message, rng: random.Random, random_count: int) -> Iterator[bytes]:
    for _ in range(random_count):
        yield bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
        yield msgpack.packb(_random_structure(rng), use_bin_type=True)
    data = valid.to_dict() | {VERSION_FIELD: 1}
    for name in valid.to_dict():
        for wrong in WRONG_VALUES:
            yield msgpack.packb(data | {name: wrong}, use_bin_type=True)
        yield msgpack.packb({k: v for k, v in data.items() if k != name}, use_bin_type=True)
    yield msgpack.packb(data | {"surplus": 1})
    yield msgpack.packb(data | {VERSION_FIELD: 0})
    yield b""
    yield bytes(rng.randrange(256) for _ in range(1 << 20))


def bad_payloads(valid: Message, seed: int = 0, random_count: int = 40) -> list[bytes]:
    """Payloads that ``type(valid).decode`` rejects: random bytes, msgpack of the wrong shape,
    and ``valid`` with each field in turn replaced by each wrong value, missing, with an
    unknown field or another schema version. Decoding must fail with MessageError only."""
    message_type = type(valid)
    message_type.decode(valid.encode())  # the base itself is valid
    rejected = []
    for payload in _candidates(valid, random.Random(seed), random_count):
        try:
            message_type.decode(payload)
        except MessageError:
            rejected.append(payload)
    return rejected


def send_raw(bus: Bus, key: str, payloads: list[bytes]) -> None:
    """Publishes ``payloads`` as they are on ``key`` (full key), waiting under congestion."""
    publisher = bus.session.declare_publisher(key, congestion_control=CongestionControl.BLOCK)
    try:
        for payload in payloads:
            publisher.put(payload)
    finally:
        publisher.undeclare()
