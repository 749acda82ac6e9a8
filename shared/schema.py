"""Typed, validated msgpack messages.

A message type is a class deriving from :class:`Message`, a frozen msgspec ``Struct``. Its
annotations are its schema: ``bool``, ``int`` (64 bits), ``float`` (always finite), ``str``
(at most :data:`MAX_STRING` characters), ``Literal`` of strings, ``list[T]``, ``tuple[T, ...]``
and ``dict[str, T]`` (at most :data:`MAX_ITEMS` items unless :class:`MaxItems` says otherwise),
fixed ``tuple[A, B, C]``, nested messages and unions of these with ``None``, with optional
:class:`Bounds` through ``Annotated`` (on an array or map, they bound every number in it).
When the class is created, these annotations are translated into msgspec's constrained types
(``Annotated[float, Meta(ge=..., le=...)]`` and so on), so the C decoder checks all of it; a
cross-field constraint is the type's :meth:`Message.invariant`.

On the wire a message is a msgpack map of its fields plus ``"v"``, the schema version (nested
messages carry it too). Decoding rejects anything that does not fit the schema exactly
(unknown or missing fields, wrong types, NaN or infinite numbers, oversize arrays or strings,
values out of bounds, another version) with a :class:`MessageError` naming the field: the
receiver is where messages are checked. Encoding only packs (a value msgpack cannot hold is a
:class:`MessageError` naming the field); :meth:`Message.validate` checks a message before it
is sent, as its receivers will.
"""

from __future__ import annotations

import inspect
import re
import sys
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Self, Union, get_args, get_origin

import msgspec
import numpy as np

from tandem.errors import TandemError

__all__ = [
    "MAX_ITEMS",
    "MAX_STRING",
    "SCHEMA_VERSION",
    "VERSION_FIELD",
    "Bounds",
    "MaxItems",
    "Message",
    "MessageError",
    "field",
]

SCHEMA_VERSION = 1
MAX_ITEMS = 4096
MAX_STRING = 4096
VERSION_FIELD = "v"
INT_MIN, INT_MAX = -(2**63), 2**63 - 1
FLOAT_MAX = sys.float_info.max

field = msgspec.field
"""A field with a default factory: ``grippers: dict[str, float] = field(default_factory=dict)``."""


class MessageError(TandemError, ValueError):
    """A payload does not match its message schema.

    Attributes:
        message_type: Name of the expected message type.
        field: Path of the offending field (``objects[2].position[0]``; ``""`` for the payload
            as a whole).
        reason: What is wrong with it.
    """

    def __init__(self, message_type: str, field: str, reason: str) -> None:
        self.message_type = message_type
        self.field = field
        self.reason = reason
        where = f"{message_type}.{field}" if field else message_type
        super().__init__(f"{where}: {reason}")


@dataclass(frozen=True)
class Bounds:
    """Inclusive numeric bounds for a number or for every number of an array or map."""

    low: float = -FLOAT_MAX
    high: float = FLOAT_MAX


@dataclass(frozen=True)
class MaxItems:
    """Maximum number of items of an array or map (default :data:`MAX_ITEMS`)."""

    count: int


# --- the schema vocabulary in msgspec's terms -----------------------------------------------


def _wire_type(annotation: Any, bounds: Bounds | None = None) -> Any:
    """The msgspec type that checks ``annotation`` (with the bounds of an enclosing array)."""
    max_items = MAX_ITEMS
    if get_origin(annotation) is Annotated:
        annotation, *metadata = get_args(annotation)
        for item in metadata:
            if isinstance(item, Bounds):
                bounds = item
            elif isinstance(item, MaxItems):
                max_items = item.count
            else:
                raise TypeError(f"unsupported constraint {item!r}")
    origin, arguments = get_origin(annotation), get_args(annotation)
    low, high = (bounds.low, bounds.high) if bounds else (-FLOAT_MAX, FLOAT_MAX)
    sized = msgspec.Meta(max_length=max_items)
    if annotation is float:  # NaN fails both comparisons, infinities one: finite by bounds
        return Annotated[float, msgspec.Meta(ge=max(low, -FLOAT_MAX), le=min(high, FLOAT_MAX))]
    if annotation is int:
        return Annotated[int, msgspec.Meta(ge=max(int(low), INT_MIN), le=min(int(high), INT_MAX))]
    if annotation is str:
        return Annotated[str, msgspec.Meta(max_length=MAX_STRING)]
    if annotation is bool or annotation is type(None) or origin is Literal:
        return annotation
    if isinstance(annotation, type) and issubclass(annotation, Message):
        return annotation
    if origin in (Union, types.UnionType):
        return Union[tuple(_wire_type(member, bounds) for member in arguments)]  # noqa: UP007
    if origin is tuple and len(arguments) == 2 and arguments[1] is Ellipsis:
        return Annotated[types.GenericAlias(tuple, (_wire_type(arguments[0], bounds), ...)), sized]
    if origin is tuple:
        return types.GenericAlias(
            tuple, tuple(_wire_type(argument, bounds) for argument in arguments)
        )
    if origin is list:
        return Annotated[types.GenericAlias(list, (_wire_type(arguments[0], bounds),)), sized]
    if origin is dict and arguments[0] is str:
        element = _wire_type(arguments[1], bounds)
        return Annotated[types.GenericAlias(dict, (_wire_type(str), element)), sized]
    raise TypeError(f"unsupported field type {annotation}")


def _encode_extra(value: Any) -> Any:
    """Numpy scalars and arrays, which services often hold, as plain numbers and lists."""
    if isinstance(value, np.generic | np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot encode a {type(value).__name__}")


_ENCODER = msgspec.msgpack.Encoder(enc_hook=_encode_extra)


class _OtherVersion(msgspec.Struct, tag_field=VERSION_FIELD, tag=0):
    """Decoded in a union with a message type, so that a payload without ``"v"`` is refused
    (msgspec takes a single tagged type's tag as optional); version 0 never existed."""


_DECODERS: dict[type, Callable[[bytes], Any]] = {}


def _decoder(message_type: type[Message]) -> Callable[[bytes], Any]:
    """The decoding function of a message type: msgspec's decoder, then the invariants."""
    decode_either = msgspec.msgpack.Decoder(Union[message_type, _OtherVersion]).decode  # noqa: UP007
    checked = message_type in _INVARIANT_FIELDS
    name = message_type.__name__

    def decode(payload: bytes) -> Any:
        try:
            message = decode_either(payload)
        except msgspec.DecodeError as error:
            raise _message_error(message_type, error) from None
        if type(message) is not message_type:
            raise MessageError(name, VERSION_FIELD, _other_version("0"))
        if checked:
            message._check()
        return message

    _DECODERS[message_type] = decode
    return decode


_INVARIANT_FIELDS: dict[type, tuple[str, ...]] = {}
"""Message types with an invariant of their own or in a nested message -> those nested fields."""


def _contains_invariants(annotation: Any) -> bool:
    """Whether values of a (translated) annotation may hold a message with an invariant."""
    if isinstance(annotation, type) and issubclass(annotation, Message):
        return annotation in _INVARIANT_FIELDS
    return any(_contains_invariants(argument) for argument in get_args(annotation))


def _check_invariants(message: Message, path: str) -> None:
    """Checks the invariants of ``message`` and of the messages nested in it; raises
    :class:`_Problem`."""
    problem = message.invariant()
    if problem is not None:
        raise _Problem(path + problem[0], problem[1])
    for name in _INVARIANT_FIELDS[type(message)]:
        _check_nested(getattr(message, name), path + name)


def _check_nested(value: Any, path: str) -> None:
    if isinstance(value, Message):
        _check_invariants(value, path + ".")
    elif isinstance(value, tuple | list):
        for index, item in enumerate(value):
            _check_nested(item, f"{path}[{index}]")
    elif isinstance(value, dict):
        for key, item in value.items():
            _check_nested(item, f"{path}[{key!r}]")


class _Problem(Exception):
    """An invariant that does not hold, at a field path."""

    def __init__(self, path: str, reason: str) -> None:
        super().__init__(reason)
        self.path = path
        self.reason = reason


# --- errors ---------------------------------------------------------------------------------

_LOCATION = re.compile(r"^(?P<reason>.*?)(?: - at (?P<key>`key` in )?`\$(?P<path>[^`]*)`)?$", re.S)
_FIELD_NAMED = re.compile(
    r"^Object (?P<what>contains unknown|missing required) field `(?P<name>.*)`$"
)
_FLOAT_BOUND = re.compile(r"^Expected `float` (?P<bound>[<>]= \S+)$")
_FINITE_BOUNDS = (f">= {-FLOAT_MAX!r}", f"<= {FLOAT_MAX!r}")


def _other_version(version: str) -> str:
    return f"schema version {version} is not {SCHEMA_VERSION}"


def _message_error(message_type: type, error: Exception) -> MessageError:
    """A msgspec error as a :class:`MessageError` with a field path and a plain reason."""
    match = _LOCATION.match(str(error))
    assert match is not None  # the pattern matches any text
    reason, path = match["reason"], (match["path"] or "").removeprefix(".")
    if match["key"]:
        reason = f"{reason} (a map key)"
    if named := _FIELD_NAMED.match(reason):
        path = f"{path}.{named['name']}" if path else named["name"]
        reason = "unknown field" if named["what"] == "contains unknown" else "missing"
    elif bounded := _FLOAT_BOUND.match(reason):  # NaN fails every bound, infinities one
        bound = bounded["bound"]
        reason = "must be finite" if bound in _FINITE_BOUNDS else f"must be a finite number {bound}"
    elif path == VERSION_FIELD and reason.startswith("Invalid value "):
        reason = _other_version(reason.removeprefix("Invalid value "))
    elif not isinstance(error, msgspec.ValidationError):
        reason = f"not msgpack ({reason})"
    return MessageError(message_type.__name__, path, reason)


# --- the base class -------------------------------------------------------------------------


class Message(
    msgspec.Struct,
    frozen=True,
    forbid_unknown_fields=True,
    tag_field=VERSION_FIELD,
    tag=SCHEMA_VERSION,
):
    """Base of every message type: a frozen msgspec struct (subclasses say ``frozen=True``
    again, which msgspec implies, so that type checkers know it too).

    Sequences are held as tuples, so messages are immutable and hashable where their fields
    are. The constructor and :meth:`encode` check nothing; :meth:`decode`, :meth:`from_dict`
    and :meth:`validate` check the field types, then the invariants.
    """

    def __init_subclass__(cls, **options: Any) -> None:
        super().__init_subclass__(**options)
        hints = typing.get_type_hints(cls, vars(sys.modules[cls.__module__]), include_extras=True)
        own = inspect.get_annotations(cls)
        try:
            wire = cls.__annotations__ = {name: _wire_type(hints[name]) for name in own}
        except TypeError as error:
            raise TypeError(f"message type {cls.__name__}: {error}") from None
        nested = tuple(name for name, kind in wire.items() if _contains_invariants(kind))
        if nested or cls.invariant is not Message.invariant:
            _INVARIANT_FIELDS[cls] = nested

    def invariant(self) -> tuple[str, str] | None:
        """A constraint across fields that does not hold, as (field, reason); ``None`` if all hold.

        Message types with such constraints (arrays of equal length, ordered stamps) override it.
        """
        return None

    @classmethod
    def decode(cls, payload: bytes) -> Self:
        """Decodes and validates a msgpack payload; raises :class:`MessageError`."""
        return (_DECODERS.get(cls) or _decoder(cls))(payload)

    @classmethod
    def decoder(cls) -> Callable[[bytes], Self]:
        """The function :meth:`decode` calls, for a receiver's hot path (one call less)."""
        return _DECODERS.get(cls) or _decoder(cls)

    def encode(self) -> bytes:
        """Packs the message as msgpack (numpy values as plain numbers), without checking the
        schema (receivers do); raises :class:`MessageError` for a value msgpack cannot hold."""
        try:
            return _ENCODER.encode(self)
        except (TypeError, OverflowError) as error:
            raise self._unencodable(error) from None

    def validate(self) -> None:
        """Checks the message as its receivers will; raises :class:`MessageError`."""
        type(self).decoder()(self.encode())

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Self:
        """Builds a message from plain maps and lists (without version), validating it all."""
        if type(data) is not dict:
            raise MessageError(cls.__name__, "", f"expected a map, got {type(data).__name__}")
        try:
            message = msgspec.convert(data, cls)
        except msgspec.ValidationError as error:
            raise _message_error(cls, error) from None
        if cls in _INVARIANT_FIELDS:
            message._check()
        return message

    def to_dict(self) -> dict[str, Any]:
        """The message as plain maps, lists and scalars (no version field)."""
        return {name: _plain(getattr(self, name)) for name in self.__struct_fields__}

    def _check(self) -> None:
        try:
            _check_invariants(self, "")
        except _Problem as problem:
            raise MessageError(type(self).__name__, problem.path, problem.reason) from None

    def _unencodable(self, error: Exception) -> MessageError:
        """The error of the first field msgpack cannot hold."""
        for name in self.__struct_fields__:
            try:
                _ENCODER.encode(getattr(self, name))
            except (TypeError, OverflowError) as field_error:
                return MessageError(type(self).__name__, name, str(field_error))
        return MessageError(type(self).__name__, "", str(error))


def _plain(value: Any) -> Any:
    if isinstance(value, Message):
        return value.to_dict()
    if isinstance(value, tuple | list):
        return [_plain(item) for item in value]
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    return value
