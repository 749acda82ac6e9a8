"""Property tests of every message type: round trips, and rejection of malformed payloads."""

from __future__ import annotations

import math
import re
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import msgpack
import msgspec
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tandem import messages as contracts
from tandem.messages import TOPICS, Gesture, ImuBatch, JointState, Message, MessageError
from tandem.schema import MAX_ITEMS, field
from tandem.schema import _plain as plain  # nested messages as maps, for msgpack-python

MESSAGE_TYPES = [
    value
    for name in contracts.__all__
    if isinstance(value := getattr(contracts, name), type)
    and issubclass(value, Message)
    and value is not Message
]
DOCS = Path(__file__).resolve().parent.parent / "docs" / "messages.md"
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def strategy_for(annotation: Any, limits: tuple[float, float] | None = None) -> st.SearchStrategy:
    """Values of a (translated) schema annotation, within its constraints, small arrays."""
    size = 4
    if get_origin(annotation) is Annotated:
        annotation, *metadata = get_args(annotation)
        for meta in metadata:
            if meta.ge is not None:
                limits = (meta.ge, meta.le)
            if meta.max_length is not None:
                size = min(size, meta.max_length)
    origin, arguments = get_origin(annotation), get_args(annotation)
    low, high = limits or (None, None)
    if annotation is float:
        return st.floats(low, high, allow_nan=False, allow_infinity=False)
    if annotation is int:
        return st.integers(max(int(low), -(2**62)), min(int(high), 2**62))
    if annotation is str:
        return st.text(max_size=min(size, 12))
    if annotation is bool:
        return st.booleans()
    if origin is Literal:
        return st.sampled_from(arguments)
    if origin in (Union, types.UnionType):
        return st.one_of(
            *(st.none() if member is type(None) else strategy_for(member) for member in arguments)
        )
    if origin is tuple:
        if len(arguments) == 2 and arguments[1] is Ellipsis:
            return st.lists(strategy_for(arguments[0]), max_size=size).map(tuple)
        return st.tuples(*(strategy_for(argument) for argument in arguments))
    if origin is dict:
        keys, values = arguments
        return st.dictionaries(strategy_for(keys), strategy_for(values), max_size=min(size, 3))
    if isinstance(annotation, type) and issubclass(annotation, Message):
        return instances(annotation)
    raise TypeError(annotation)


def field_names(message_type: type[Message]) -> list[str]:
    return list(message_type.__struct_fields__)


SAME_LENGTH = {  # types whose invariant wants arrays as long as a leading one
    "JointCommand": ("names", ("velocities",)),
    "JointState": ("names", ("positions", "velocities")),
    "ImuBatch": ("stamps", ("acceleration",)),
}


def _item(annotation: Any) -> Any:
    """The item type of ``tuple[T, ...]``, under any ``Annotated``."""
    if get_origin(annotation) is Annotated:
        annotation = get_args(annotation)[0]
    return get_args(annotation)[0]


@st.composite
def _matched(draw: st.DrawFn, message_type: type[Message], fields: dict[str, Any]) -> Message:
    hints = typing.get_type_hints(message_type, include_extras=True)
    leader, followers = SAME_LENGTH[message_type.__name__]
    values = {name: draw(fields[name]) for name in fields if name not in (leader, *followers)}
    if leader == "stamps":
        lead = sorted(draw(st.lists(st.floats(0, 1e6), max_size=4, unique=True)))
    else:
        lead = draw(st.lists(st.text(max_size=6), max_size=4, unique=True))
    values[leader] = tuple(lead)
    for name in followers:
        item = strategy_for(_item(hints[name]))
        values[name] = tuple(draw(st.lists(item, min_size=len(lead), max_size=len(lead))))
    return message_type(**values)


def instances(message_type: type[Message]) -> st.SearchStrategy[Message]:
    """Valid instances of a message type (those that also satisfy its invariant)."""
    hints = typing.get_type_hints(message_type, include_extras=True)
    fields = {name: strategy_for(hints[name]) for name in field_names(message_type)}
    if message_type.__name__ in SAME_LENGTH:
        return _matched(message_type, fields)
    return st.builds(message_type, **fields).filter(lambda message: message.invariant() is None)


@pytest.mark.parametrize("message_type", MESSAGE_TYPES, ids=lambda cls: cls.__name__)
def test_round_trip(message_type: type[Message]) -> None:
    @FAST
    @given(instances(message_type))
    def check(message: Message) -> None:
        payload = message.encode()
        assert message_type.decode(payload) == message
        assert message_type.from_dict(message.to_dict()) == message

    check()


@pytest.mark.parametrize("message_type", MESSAGE_TYPES, ids=lambda cls: cls.__name__)
def test_random_bytes_are_rejected_cleanly(message_type: type[Message]) -> None:
    @FAST
    @given(st.binary(max_size=64))
    def check(payload: bytes) -> None:
        try:
            message_type.decode(payload)
        except MessageError as error:
            assert error.message_type == message_type.__name__
        else:  # random bytes that happen to be a valid message are fine, but must be one
            assert isinstance(message_type.decode(payload), message_type)

    check()


WRONG_VALUES = st.one_of(
    st.just(float("nan")),
    st.just(float("inf")),
    st.just(-float("inf")),
    st.binary(max_size=4),
    st.lists(st.integers(-9, 9), min_size=MAX_ITEMS + 1, max_size=MAX_ITEMS + 1),
    st.dictionaries(st.integers(-9, 9), st.integers(-9, 9), min_size=1, max_size=2),
    st.text(min_size=5000, max_size=5000),
)


@pytest.mark.parametrize("message_type", MESSAGE_TYPES, ids=lambda cls: cls.__name__)
def test_a_wrong_field_is_rejected_and_named(message_type: type[Message]) -> None:
    @FAST
    @given(instances(message_type), st.sampled_from(field_names(message_type)), WRONG_VALUES)
    def check(message: Message, name: str, wrong: Any) -> None:
        data = message.to_dict() | {"v": 1, name: wrong}
        with pytest.raises(MessageError) as raised:
            message_type.decode(msgpack.packb(data, use_bin_type=True))
        assert raised.value.field.split(".")[0].split("[")[0] == name

    check()


@pytest.mark.parametrize("message_type", MESSAGE_TYPES, ids=lambda cls: cls.__name__)
def test_missing_unknown_and_version_fields_are_rejected(message_type: type[Message]) -> None:
    @FAST
    @given(instances(message_type))
    def check(message: Message) -> None:
        data = message.to_dict() | {"v": 1}
        for broken, culprit in (
            (data | {"surplus": 1}, "surplus"),
            (data | {"v": 2}, "v"),
            ({key: value for key, value in data.items() if key != "v"}, "v"),
        ):
            with pytest.raises(MessageError) as raised:
                message_type.decode(msgpack.packb(broken))
            assert raised.value.field == culprit
        required = [info.name for info in msgspec.structs.fields(message_type) if info.required]
        if required:
            name = required[0]
            with pytest.raises(MessageError, match="missing"):
                message_type.decode(msgpack.packb({k: v for k, v in data.items() if k != name}))

    check()


def test_invariants_across_fields() -> None:
    with pytest.raises(MessageError, match=r"JointState.positions: 1 values for 2 names"):
        JointState(stamp=0.0, names=("a", "b"), positions=(0.0,), velocities=(0.0, 0.0)).validate()
    with pytest.raises(MessageError, match=r"ImuBatch.stamps: must be strictly increasing"):
        ImuBatch(
            wearer="w", rate_hz=50.0, stamps=(0.1, 0.1), acceleration=((0, 0, 9.8),) * 2
        ).validate()
    with pytest.raises(MessageError, match=r"Gesture.t_end: 1.0 is before t_start 2.0"):
        Gesture(label="x", confidence=1.0, t_start=2.0, t_end=1.0, wearer="w", seq=0).validate()


def test_nested_errors_name_the_path() -> None:
    state = JointState(stamp=0.0, names=("a",), positions=(0.0,), velocities=(0.0,))
    data = state.to_dict() | {"v": 1, "positions": [float("nan")]}
    with pytest.raises(MessageError, match=r"JointState.positions\[0\]: must be finite"):
        JointState.decode(msgpack.packb(data))


def test_every_key_and_message_is_documented() -> None:
    text = DOCS.read_text()
    for topic in TOPICS.all():
        assert f"`tandem/{topic.key}`" in text, f"{topic.key} is not in docs/messages.md"
    for message_type in MESSAGE_TYPES:
        assert re.search(rf"^### {message_type.__name__}\b", text, re.M), message_type.__name__
        for name in field_names(message_type):
            assert f"| `{name}` |" in text.split(f"### {message_type.__name__}")[1].split("###")[0]


SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 1.0, 1e308, -1e308, 2**63, 2**63 - 1, -(2**63), -(2**63) - 1]),
    st.text(max_size=5),
    st.just("x" * 5000),
)
ANY_VALUE = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5).map(tuple),
        st.dictionaries(st.text(max_size=3), inner, max_size=3),
    ),
    max_leaves=8,
)


@st.composite
def _near_valid(draw: st.DrawFn, valid: Any) -> Any:
    """A valid value with one item (or the whole) swapped for an arbitrary scalar."""
    if isinstance(valid, tuple) and valid:
        index = draw(st.integers(0, len(valid) - 1))
        return (*valid[:index], draw(SCALARS), *valid[index + 1 :])
    if isinstance(valid, dict) and valid:
        key = draw(st.sampled_from(sorted(valid)))
        return valid | {key: draw(SCALARS)}
    return draw(SCALARS)


def _outcome(call: Any) -> tuple[str, Any]:
    """What a call gave (its repr tells 1 from 1.0 and tuples from lists), or its error."""
    try:
        return "ok", repr(call())
    except MessageError as error:
        return "error", (error.field, error.reason)


@pytest.mark.parametrize("message_type", MESSAGE_TYPES, ids=lambda cls: cls.__name__)
def test_validate_checks_exactly_what_decoding_checks(message_type: type[Message]) -> None:
    """A message with any one field swapped for arbitrary data: its encoding decodes exactly
    when its plain form, packed by another msgpack implementation, does (with an equal
    result), and otherwise names the same field; ``validate`` and ``from_dict`` agree (the
    reasons of ``from_dict`` name Python's types, not msgpack's)."""

    @FAST
    @given(instances(message_type), st.sampled_from(field_names(message_type)), st.data())
    def check(message: Message, name: str, data: st.DataObject) -> None:
        value = data.draw(st.one_of(ANY_VALUE, _near_valid(getattr(message, name))))
        fields = message.to_dict() | {name: plain(value)}
        built = msgspec.structs.replace(message, **{name: value})
        try:
            packed = msgpack.packb(fields | {"v": 1}, use_bin_type=True)
        except (TypeError, ValueError, OverflowError):  # beyond msgpack: 2**64 and up
            assert _outcome(built.encode)[0] == "error"
            return
        encoded = _outcome(lambda: message_type.decode(built.encode()))
        assert encoded == _outcome(lambda: message_type.decode(packed))
        assert _outcome(built.validate) == (("ok", "None") if encoded[0] == "ok" else encoded)
        converted = _outcome(lambda: message_type.from_dict(fields))  # words Python's types
        assert converted[0] == encoded[0]
        if encoded[0] == "ok":
            assert converted[1] == encoded[1]
        else:
            assert converted[1][0] == encoded[1][0]

    check()


@pytest.mark.parametrize(
    ("positions", "problem"),
    [
        ((0.0, math.nan), r"positions\[1\]: must be finite"),
        ((math.inf, 0.0), r"positions\[0\]: must be finite"),
        ((-math.inf, math.inf), r"positions\[0\]: must be finite"),
        ((0.0, True), r"positions\[1\]: Expected `float`, got `bool`"),
        ((0.0, "1"), r"positions\[1\]: Expected `float`, got `str`"),
    ],
)
def test_arrays_of_numbers_reject_every_bad_item(positions: tuple, problem: str) -> None:
    state = JointState(stamp=0.0, names=("a", "b"), positions=positions, velocities=(0.0, 0.0))
    with pytest.raises(MessageError, match=problem):
        state.validate()
    data = {**state.to_dict(), "v": 1}
    with pytest.raises(MessageError, match=problem):
        JointState.decode(msgpack.packb(data))


def test_arrays_whose_sum_overflows_are_still_valid() -> None:
    state = JointState(stamp=0.0, names=("a", "b"), positions=(1e308, 1e308), velocities=(0, 0))
    decoded = JointState.decode(state.encode())
    assert decoded.positions == (1e308, 1e308)
    assert decoded.velocities == (0.0, 0.0) and type(decoded.velocities[0]) is float


class Span(Message):
    start: float
    end: float

    def invariant(self) -> tuple[str, str] | None:
        return ("end", "is before start") if self.end < self.start else None


class Spans(Message):
    spans: tuple[Span, ...]
    named: dict[str, Span | None] = field(default_factory=dict)


def test_invariants_of_nested_messages_are_checked_with_their_path() -> None:
    good, bad = {"v": 1, "start": 0.0, "end": 1.0}, {"v": 1, "start": 1.0, "end": 0.0}
    with pytest.raises(MessageError, match=r"^Spans.spans\[1\].end: is before start$"):
        Spans.decode(msgpack.packb({"v": 1, "spans": [good, bad]}))
    with pytest.raises(MessageError, match=r"^Spans.named\['b'\].end: is before start$"):
        Spans.decode(msgpack.packb({"v": 1, "spans": [], "named": {"a": None, "b": bad}}))
    with pytest.raises(MessageError, match=r"^Spans.spans\[0\].end: is before start$"):
        Spans(spans=(Span(start=1.0, end=0.0),)).validate()  # built in code: checked here
    with pytest.raises(MessageError, match=r"^Spans.spans\[0\].end: is before start$"):
        Spans.from_dict({"spans": [{"start": 1.0, "end": 0.0}]})
    assert Spans.decode(Spans(spans=(Span(start=0.0, end=1.0),)).encode()).spans[0].end == 1.0


def test_an_unsupported_field_type_is_refused_when_the_type_is_defined() -> None:
    with pytest.raises(TypeError, match=r"message type Loose: unsupported field type set\[int\]"):
        type("Loose", (Message,), {"__annotations__": {"items": set[int]}, "__module__": __name__})


def test_numpy_values_are_sent_as_plain_numbers() -> None:
    state = JointState(
        stamp=np.float32(0.5),
        names=("a", "b"),
        positions=np.array([0.25, -1.0]),
        velocities=(np.int64(2), np.float64(0.5)),
    )
    decoded = JointState.decode(state.encode())
    assert decoded.positions == (0.25, -1.0) and decoded.velocities == (2.0, 0.5)
    assert all(type(value) is float for value in (decoded.stamp, *decoded.velocities))
