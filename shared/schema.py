"""Typed, validated msgpack messages.

A message type is a frozen dataclass deriving from :class:`Message`. Its annotations are
its schema: ``bool``, ``int``, ``float`` (always finite), ``str``, ``Literal`` of strings,
``list[T]``, fixed ``tuple[T, ...]``, ``dict[str, T]``, nested messages and ``T | None``, with
optional constraints through ``Annotated`` (:class:`Bounds`, :class:`MaxItems`).

On the wire a message is a msgpack map of its fields plus ``"v"``, the schema version. Decoding
rejects anything that does not fit the schema exactly (unknown or missing fields, wrong types,
NaN or infinite numbers, oversize arrays or strings, values out of bounds) with a
:class:`MessageError` naming the field, and encoding checks the same, so a malformed message
never leaves a process either.
"""

from __future__ import annotations

import math
import numbers
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Annotated, Any, Literal, Self, Union, get_args, get_origin

import msgpack

SCHEMA_VERSION = 1
MAX_ITEMS = 4096
MAX_STRING = 4096
VERSION_FIELD = "v"
INT_MIN, INT_MAX = -(2**63), 2**63 - 1


class MessageError(ValueError):
    """A payload does not match its message schema.

    Attributes:
        message_type: Name of the expected message type.
        field: Dotted path of the offending field (``""`` for the payload as a whole).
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
    """Inclusive numeric bounds for a number or for every number of an array."""

    low: float = -math.inf
    high: float = math.inf


@dataclass(frozen=True)
class MaxItems:
    """Maximum number of items of a list or map (default :data:`MAX_ITEMS`)."""

    count: int


class _FieldError(Exception):
    def __init__(self, path: str, reason: str) -> None:
        super().__init__(reason)
        self.path = path
        self.reason = reason


Converter = Callable[[Any, str], Any]


def _describe(value: object) -> str:
    text = repr(value)
    return f"{type(value).__name__} {text[:40]}{'...' if len(text) > 40 else ''}"


def _number(kind: type, bounds: Bounds | None) -> Converter:
    low, high = (bounds.low, bounds.high) if bounds else (-math.inf, math.inf)
    bounded = low > -math.inf or high < math.inf
    isfinite = math.isfinite

    def convert_float(value: Any, path: str) -> float:
        if type(value) is not float:
            if not isinstance(value, numbers.Real) or isinstance(value, bool):
                raise _FieldError(path, f"expected a number, got {_describe(value)}")
            value = float(value)  # int, or a numpy scalar on the way out
        if not isfinite(value):
            raise _FieldError(path, f"must be finite, got {value}")
        if bounded and not low <= value <= high:
            raise _FieldError(path, f"{value} is outside [{low}, {high}]")
        return value

    def convert_int(value: Any, path: str) -> int:
        if type(value) is not int:
            if not isinstance(value, numbers.Integral) or isinstance(value, bool):
                raise _FieldError(path, f"expected an integer, got {_describe(value)}")
            value = int(value)  # a numpy integer on the way out
        if not INT_MIN <= value <= INT_MAX:
            raise _FieldError(path, f"{value} does not fit in 64 bits")
        if bounded and not low <= value <= high:
            raise _FieldError(path, f"{value} is outside [{low}, {high}]")
        return value

    return convert_float if kind is float else convert_int


def _string(value: Any, path: str) -> str:
    if type(value) is not str:
        raise _FieldError(path, f"expected a string, got {_describe(value)}")
    if len(value) > MAX_STRING:
        raise _FieldError(path, f"string of {len(value)} characters exceeds {MAX_STRING}")
    return value


def _boolean(value: Any, path: str) -> bool:
    if type(value) is not bool:
        raise _FieldError(path, f"expected true or false, got {_describe(value)}")
    return value


def _literal(choices: tuple[str, ...]) -> Converter:
    allowed = frozenset(choices)

    def convert(value: Any, path: str) -> str:
        if type(value) is not str or value not in allowed:
            raise _FieldError(path, f"expected one of {sorted(allowed)}, got {_describe(value)}")
        return value

    return convert


def _optional(inner: Converter) -> Converter:
    def convert(value: Any, path: str) -> Any:
        return None if value is None else inner(value, path)

    return convert


def _scalar_union(members: tuple[Any, ...]) -> Converter:
    """A union of scalar types (``str | float | bool``), dispatched on the value's type."""
    if not set(members) <= {bool, int, float, str}:
        raise TypeError(f"unsupported union of {members}")
    by_type: dict[type, Converter] = {}
    if str in members:
        by_type[str] = _string
    if bool in members:
        by_type[bool] = _boolean
    if float in members or int in members:
        number = _number(float if float in members else int, None)
        by_type[int] = number
        if float in members:
            by_type[float] = number
    names = " or ".join(member.__name__ for member in members)

    def convert(value: Any, path: str) -> Any:
        converter = by_type.get(type(value))
        if converter is None:
            raise _FieldError(path, f"expected {names}, got {_describe(value)}")
        return converter(value, path)

    return convert


def _sequence(item: Converter, max_items: int) -> Converter:
    def convert(value: Any, path: str) -> tuple[Any, ...]:
        if type(value) is not list and type(value) is not tuple:
            raise _FieldError(path, f"expected an array, got {_describe(value)}")
        if len(value) > max_items:
            raise _FieldError(path, f"array of {len(value)} items exceeds {max_items}")
        return tuple(item(element, f"{path}[{index}]") for index, element in enumerate(value))

    return convert


def _fixed(items: tuple[Converter, ...]) -> Converter:
    def convert(value: Any, path: str) -> tuple[Any, ...]:
        if type(value) is not list and type(value) is not tuple:
            raise _FieldError(path, f"expected an array, got {_describe(value)}")
        if len(value) != len(items):
            raise _FieldError(path, f"expected {len(items)} items, got {len(value)}")
        return tuple(
            item(element, f"{path}[{index}]")
            for index, (item, element) in enumerate(zip(items, value, strict=True))
        )

    return convert


def _mapping(item: Converter, max_items: int) -> Converter:
    def convert(value: Any, path: str) -> dict[str, Any]:
        if type(value) is not dict:
            raise _FieldError(path, f"expected a map, got {_describe(value)}")
        if len(value) > max_items:
            raise _FieldError(path, f"map of {len(value)} entries exceeds {max_items}")
        result = {}
        for key, element in value.items():
            if type(key) is not str:
                raise _FieldError(path, f"map keys must be strings, got {_describe(key)}")
            result[key] = item(element, f"{path}.{key}")
        return result

    return convert


def _nested(message_type: type[Message]) -> Converter:
    def convert(value: Any, path: str) -> Message:
        if isinstance(value, message_type):
            value = value.to_dict()
        if type(value) is not dict:
            raise _FieldError(path, f"expected a map, got {_describe(value)}")
        return message_type._from_map(value, path + ".", versioned=False)

    return convert


def _converter(annotation: Any) -> Converter:
    bounds: Bounds | None = None
    max_items = MAX_ITEMS
    if get_origin(annotation) is Annotated:
        annotation, *metadata = get_args(annotation)
        for item in metadata:
            if isinstance(item, Bounds):
                bounds = item
            elif isinstance(item, MaxItems):
                max_items = item.count
    origin = get_origin(annotation)
    arguments = get_args(annotation)
    if annotation is float or annotation is int:
        return _number(annotation, bounds)
    if annotation is str:
        return _string
    if annotation is bool:
        return _boolean
    if origin is Literal:
        return _literal(arguments)
    if origin in (Union, types.UnionType):
        members = [argument for argument in arguments if argument is not type(None)]
        inner = (
            _converter(_with(members[0], bounds, max_items))
            if len(members) == 1
            else _scalar_union(tuple(members))
        )
        return _optional(inner) if len(members) < len(arguments) else inner
    if origin is tuple:
        if len(arguments) == 2 and arguments[1] is Ellipsis:
            return _sequence(_converter(_with(arguments[0], bounds, None)), max_items)
        return _fixed(tuple(_converter(_with(argument, bounds, None)) for argument in arguments))
    if origin is list:
        return _sequence(_converter(_with(arguments[0], bounds, None)), max_items)
    if origin is dict:
        if arguments[0] is not str:
            raise TypeError(f"map keys must be str in {annotation}")
        return _mapping(_converter(_with(arguments[1], bounds, None)), max_items)
    if isinstance(annotation, type) and issubclass(annotation, Message):
        return _nested(annotation)
    raise TypeError(f"unsupported field type {annotation}")


def _with(annotation: Any, bounds: Bounds | None, max_items: int | None) -> Any:
    """Carries the outer constraints down to the item type."""
    metadata: list[object] = []
    if bounds is not None:
        metadata.append(bounds)
    if max_items is not None:
        metadata.append(MaxItems(max_items))
    return Annotated[annotation, *metadata] if metadata else annotation


def _plain(value: Any) -> Any:
    if isinstance(value, Message):
        return value.to_dict()
    if isinstance(value, tuple | list):
        return [_plain(item) for item in value]
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    return value


def _is_scalar(annotation: Any) -> bool:
    """Whether values of this type go to msgpack as they are (no nested containers)."""
    if get_origin(annotation) is Annotated:
        annotation = get_args(annotation)[0]
    if get_origin(annotation) in (Union, types.UnionType):
        return all(_is_scalar(argument) for argument in get_args(annotation))
    return annotation in (bool, int, float, str, type(None)) or get_origin(annotation) is Literal


@dataclass(frozen=True)
class _Schema:
    """A message type's fields compiled once: (name, converter, needs conversion to plain)."""

    fields: tuple[tuple[str, Converter, bool], ...]
    converters: dict[str, Converter]
    required: frozenset[str]
    has_invariant: bool


_new = object.__new__
_set = object.__setattr__  # frozen dataclasses are filled through object.__setattr__ too


class Message:
    """Base of every message type: subclasses are frozen dataclasses.

    Sequences are held as tuples, so messages are immutable and hashable where their fields
    are.
    """

    @classmethod
    def _schema(cls) -> _Schema:
        schema = cls.__dict__.get("_compiled")
        if schema is None:
            hints = typing.get_type_hints(cls, include_extras=True)
            declared = fields(cls)  # type: ignore[arg-type]
            compiled = tuple(
                (field.name, _converter(hints[field.name]), not _is_scalar(hints[field.name]))
                for field in declared
            )
            schema = _Schema(
                fields=compiled,
                converters={name: converter for name, converter, _ in compiled},
                required=frozenset(
                    field.name
                    for field in declared
                    if field.default is field.default_factory  # both MISSING: no default
                ),
                has_invariant=cls.invariant is not Message.invariant,
            )
            setattr(cls, "_compiled", schema)  # noqa: B010 (slotted dataclasses forbid dot-set)
        return schema

    @classmethod
    def _from_map(cls, data: dict[Any, Any], prefix: str = "", versioned: bool = True) -> Self:
        schema = cls._schema()
        converters = schema.converters
        if versioned:
            version = data.pop(VERSION_FIELD, None)
            if version != SCHEMA_VERSION:
                raise _FieldError(
                    prefix + VERSION_FIELD,
                    f"schema version {version!r} is not {SCHEMA_VERSION}",
                )
        if data.keys() == converters.keys():
            # Every field present (the usual case): fill the instance in place, skipping the
            # keyword handling of __init__, which costs as much as the validation.
            message = _new(cls)
            for name, convert, _ in schema.fields:
                _set(message, name, convert(data[name], prefix + name))
        else:
            values: dict[str, Any] = {}
            for key, raw in data.items():
                converter = converters.get(key) if type(key) is str else None
                if converter is None:
                    raise _FieldError(prefix + str(key), "unknown field")
                values[key] = converter(raw, prefix + key)
            missing = schema.required - values.keys()
            if missing:
                raise _FieldError(prefix + sorted(missing)[0], "missing")
            message = cls(**values)
        if schema.has_invariant:
            problem = message.invariant()
            if problem is not None:
                raise _FieldError(prefix + problem[0], problem[1])
        return message

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Self:
        """Builds a message from a plain map (without version), validating every field."""
        if type(data) is not dict:
            raise MessageError(cls.__name__, "", f"expected a map, got {_describe(data)}")
        try:
            return cls._from_map(dict(data), versioned=False)
        except _FieldError as error:
            raise MessageError(cls.__name__, error.path, error.reason) from None

    @classmethod
    def decode(cls, payload: bytes) -> Self:
        """Decodes and validates a msgpack payload; raises :class:`MessageError`."""
        try:
            data = msgpack.unpackb(payload, raw=False, strict_map_key=False)
        except Exception as error:  # msgpack raises several unrelated types
            raise MessageError(
                cls.__name__, "", f"not msgpack ({type(error).__name__}: {error})"
            ) from None
        if type(data) is not dict:
            raise MessageError(cls.__name__, "", f"expected a map, got {_describe(data)}")
        try:
            return cls._from_map(data)
        except _FieldError as error:
            raise MessageError(cls.__name__, error.path, error.reason) from None

    def invariant(self) -> tuple[str, str] | None:
        """A constraint across fields that does not hold, as (field, reason); ``None`` if all hold.

        Message types with such constraints (arrays of equal length, ordered stamps) override it.
        """
        return None

    def _checked(self, prefix: str) -> dict[str, Any]:
        """The message as plain data, every field checked against the schema."""
        data: dict[str, Any] = {}
        for name, convert, nested in self._schema().fields:
            value = convert(getattr(self, name), prefix + name)
            data[name] = _plain(value) if nested else value
        if self._schema().has_invariant:
            problem = self.invariant()
            if problem is not None:
                raise _FieldError(prefix + problem[0], problem[1])
        return data

    def to_dict(self) -> dict[str, Any]:
        """The message as plain maps, lists and scalars (no version field)."""
        return {
            name: _plain(getattr(self, name)) if nested else getattr(self, name)
            for name, _, nested in self._schema().fields
        }

    def validate(self) -> None:
        """Checks every field against the schema; raises :class:`MessageError`."""
        try:
            self._checked("")
        except _FieldError as error:
            raise MessageError(type(self).__name__, error.path, error.reason) from None

    def encode(self) -> bytes:
        """Validates the message and packs it as msgpack; raises :class:`MessageError`."""
        try:
            data = self._checked("")
        except _FieldError as error:
            raise MessageError(type(self).__name__, error.path, error.reason) from None
        data[VERSION_FIELD] = SCHEMA_VERSION
        return msgpack.packb(data, use_bin_type=True)
