"""Property tests of every message type: round trips, and rejection of malformed payloads."""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tandem import messages as contracts
from tandem import schema as schema_module
from tandem.messages import TOPICS, Gesture, ImuBatch, JointState, Message, MessageError
from tandem.schema import MAX_ITEMS, Bounds, MaxItems

MESSAGE_TYPES = [
    value
    for name in contracts.__all__
    if isinstance(value := getattr(contracts, name), type)
    and issubclass(value, Message)
    and value is not Message
]
DOCS = Path(__file__).resolve().parent.parent / "docs" / "messages.md"
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def strategy_for(annotation: Any, bounds: Bounds | None = None) -> st.SearchStrategy[Any]:
    """Values of a schema annotation, within its constraints (small arrays)."""
    limit = 4
    if get_origin(annotation) is Annotated:
        annotation, *metadata = get_args(annotation)
        for item in metadata:
            if isinstance(item, Bounds):
                bounds = item
            elif isinstance(item, MaxItems):
                limit = min(limit, item.count)
    origin, arguments = get_origin(annotation), get_args(annotation)
    low, high = (bounds.low, bounds.high) if bounds else (-math.inf, math.inf)
    if annotation is float:
        return st.floats(
            min_value=None if low == -math.inf else low,
            max_value=None if high == math.inf else high,
            allow_nan=False,
            allow_infinity=False,
        )
    if annotation is int:
        return st.integers(
            min_value=-(2**62) if low == -math.inf else int(low),
            max_value=2**62 if high == math.inf else int(high),
        )
    if annotation is str:
        return st.text(max_size=12)
    if annotation is bool:
        return st.booleans()
    if origin is Literal:
        return st.sampled_from(arguments)
    if origin in (Union, types.UnionType):
        return st.one_of(
            *(
                st.none() if member is type(None) else strategy_for(member, bounds)
                for member in arguments
            )
        )
    if origin is tuple:
        if len(arguments) == 2 and arguments[1] is Ellipsis:
            return st.lists(strategy_for(arguments[0], bounds), max_size=limit).map(tuple)
        return st.tuples(*(strategy_for(argument, bounds) for argument in arguments))
    if origin is dict:
        return st.dictionaries(st.text(max_size=6), strategy_for(arguments[1], bounds), max_size=3)
    if isinstance(annotation, type) and issubclass(annotation, Message):
        return instances(annotation)
    raise TypeError(annotation)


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
    names = [name for name, _, _ in message_type._schema().fields]
    fields = {name: strategy_for(hints[name]) for name in names}
    if message_type.__name__ in SAME_LENGTH:
        built = _matched(message_type, fields)
    else:
        built = st.builds(message_type, **fields)
    return built.filter(lambda message: message.invariant() is None)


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
    names = [name for name, _, _ in message_type._schema().fields]

    @FAST
    @given(instances(message_type), st.sampled_from(names), WRONG_VALUES)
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
        for broken, field in (
            (data | {"surplus": 1}, "surplus"),
            (data | {"v": 2}, "v"),
            ({key: value for key, value in data.items() if key != "v"}, "v"),
        ):
            with pytest.raises(MessageError) as raised:
                message_type.decode(msgpack.packb(broken))
            assert raised.value.field == field
        required = message_type._schema().required
        if required:
            name = sorted(required)[0]
            with pytest.raises(MessageError, match="missing"):
                message_type.decode(msgpack.packb({k: v for k, v in data.items() if k != name}))

    check()


def test_invariants_across_fields() -> None:
    with pytest.raises(MessageError, match=r"JointState.positions: 1 values for 2 names"):
        JointState(stamp=0.0, names=("a", "b"), positions=(0.0,), velocities=(0.0, 0.0)).encode()
    with pytest.raises(MessageError, match=r"ImuBatch.stamps: must be strictly increasing"):
        ImuBatch(
            wearer="w", rate_hz=50.0, stamps=(0.1, 0.1), acceleration=((0, 0, 9.8),) * 2
        ).encode()
    with pytest.raises(MessageError, match=r"Gesture.t_end: 1.0 is before t_start 2.0"):
        Gesture(label="x", confidence=1.0, t_start=2.0, t_end=1.0, wearer="w", seq=0).encode()


def test_nested_errors_name_the_path() -> None:
    state = JointState(stamp=0.0, names=("a",), positions=(0.0,), velocities=(0.0,))
    data = state.to_dict() | {"v": 1, "positions": [float("nan")]}
    with pytest.raises(MessageError, match=r"JointState.positions\[0\]: must be finite, got nan"):
        JointState.decode(msgpack.packb(data))


def test_every_key_and_message_is_documented() -> None:
    text = DOCS.read_text()
    for topic in TOPICS.all():
        assert f"`tandem/{topic.key}`" in text, f"{topic.key} is not in docs/messages.md"
    for message_type in MESSAGE_TYPES:
        assert re.search(rf"^### {message_type.__name__}\b", text, re.M), message_type.__name__
        for name, _, _ in message_type._schema().fields:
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
def test_compiled_codec_agrees_with_the_field_converters(message_type: type[Message]) -> None:
    """The compiled fast path accepts exactly what the converters accept, with equal results,
    and rejects the rest with the converters' error."""
    schema = message_type._schema()
    names = [name for name, _, _ in schema.fields]

    def by_converters(data: dict[str, Any]) -> Message:
        try:
            return schema_module._decode_partial(message_type, dict(data), "")
        except schema_module._FieldError as error:
            raise MessageError(message_type.__name__, error.path, error.reason) from None

    def encoded_by_converters(message: Message) -> dict[str, Any]:
        try:
            data = {
                name: schema_module._plain(convert(getattr(message, name), name))
                for name, convert, _ in schema.fields
            }
        except schema_module._FieldError as error:
            raise MessageError(message_type.__name__, error.path, error.reason) from None
        problem = message.invariant()
        if problem is not None:
            raise MessageError(message_type.__name__, *problem)
        return data

    @FAST
    @given(instances(message_type), st.sampled_from(names), st.data())
    def check(message: Message, name: str, data: st.DataObject) -> None:
        valid = getattr(message, name)
        value = data.draw(st.one_of(ANY_VALUE, _near_valid(valid)))
        fields = message.to_dict() | {name: value}
        decoded = _outcome(lambda: message_type.from_dict(fields))
        assert decoded == _outcome(lambda: by_converters(fields))
        if decoded[0] == "ok":
            rebuilt = message_type.from_dict(fields)
            assert repr(message_type.decode(rebuilt.encode())) == repr(rebuilt)
        built = dataclasses.replace(message, **{name: value})
        assert _outcome(built.encode) == _outcome(
            lambda: msgpack.packb(encoded_by_converters(built) | {"v": 1}, use_bin_type=True)
        )

    check()


@pytest.mark.parametrize(
    ("positions", "problem"),
    [
        ((0.0, math.nan), r"positions\[1\]: must be finite"),
        ((math.inf, 0.0), r"positions\[0\]: must be finite"),
        ((-math.inf, math.inf), r"positions\[0\]: must be finite"),
        ((0.0, True), r"positions\[1\]: expected a number"),
        ((0.0, "1"), r"positions\[1\]: expected a number"),
    ],
)
def test_arrays_of_numbers_reject_every_bad_item(positions: tuple, problem: str) -> None:
    state = JointState(stamp=0.0, names=("a", "b"), positions=positions, velocities=(0.0, 0.0))
    with pytest.raises(MessageError, match=problem):
        state.encode()
    data = {**state.to_dict(), "v": 1}
    with pytest.raises(MessageError, match=problem):
        JointState.decode(msgpack.packb(data))


def test_arrays_whose_sum_overflows_are_still_valid() -> None:
    state = JointState(stamp=0.0, names=("a", "b"), positions=(1e308, 1e308), velocities=(0, 0))
    decoded = JointState.decode(state.encode())
    assert decoded.positions == (1e308, 1e308)
    assert decoded.velocities == (0.0, 0.0) and type(decoded.velocities[0]) is float
