"""Typed, validated msgpack messages.

A message type is a class deriving from :class:`Message` and decorated with :func:`message`
(a frozen, slotted dataclass with a faster constructor). Its annotations are its schema:
``bool``, ``int``, ``float`` (always finite), ``str``, ``Literal`` of strings, ``list[T]``,
fixed ``tuple[T, ...]``, ``dict[str, T]``, nested messages and ``T | None``, with optional
constraints through ``Annotated`` (:class:`Bounds`, :class:`MaxItems`).

On the wire a message is a msgpack map of its fields plus ``"v"``, the schema version. Decoding
rejects anything that does not fit the schema exactly (unknown or missing fields, wrong types,
NaN or infinite numbers, oversize arrays or strings, values out of bounds) with a
:class:`MessageError` naming the field, and encoding checks the same, so a malformed message
never leaves a process either.

Each message type's codec is compiled once, on first use, into two plain functions (one that
checks and reads a decoded map, one that checks and writes a message): the common case (every
field present, of the exact type and in range) is a few inline comparisons per field and C
loops over arrays; anything else takes the field's full converter, which coerces what may be
coerced (numpy scalars, ints for floats) and names the offending field.
"""

from __future__ import annotations

import functools
import math
import numbers
import sys
import threading
import types
import typing
from collections.abc import Callable, Iterable
from dataclasses import MISSING, dataclass, fields
from typing import (
    Annotated,
    Any,
    Literal,
    Self,
    TypeVar,
    Union,
    dataclass_transform,
    get_args,
    get_origin,
)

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


def _unwrap(annotation: Any) -> tuple[Any, Bounds | None, int]:
    """An annotation without ``Annotated``: (type, bounds, maximum number of items)."""
    bounds: Bounds | None = None
    max_items = MAX_ITEMS
    if get_origin(annotation) is Annotated:
        annotation, *metadata = get_args(annotation)
        for item in metadata:
            if isinstance(item, Bounds):
                bounds = item
            elif isinstance(item, MaxItems):
                max_items = item.count
    return annotation, bounds, max_items


def _converter(annotation: Any) -> Converter:
    annotation, bounds, max_items = _unwrap(annotation)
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
    annotation = _unwrap(annotation)[0]
    if get_origin(annotation) in (Union, types.UnionType):
        return all(_is_scalar(argument) for argument in get_args(annotation))
    return annotation in (bool, int, float, str, type(None)) or get_origin(annotation) is Literal


# --- the fast path: checks that accept a valid value as it is ---------------------------------

_FLOAT_MAX = sys.float_info.max
_ONLY_FLOATS = {float}
_ONLY_INTS = {int}
_ONLY_STRINGS = {str}


def _floats_within(values: Iterable[Any], low: float, high: float) -> bool:
    """Whether every value is a finite float in [low, high]; C loops only."""
    if not values:
        return True
    if set(map(type, values)) != _ONLY_FLOATS:
        return False
    total = sum(values)  # NaN or an infinity anywhere makes it non-finite
    if not -_FLOAT_MAX <= total <= _FLOAT_MAX:  # (an overflow goes the slow way, which decides)
        return False
    return low <= min(values) and max(values) <= high


def _ints_within(values: Iterable[Any], low: float, high: float) -> bool:
    """Whether every value is an int (not a bool) in [low, high]; C loops only."""
    if not values:
        return True
    return set(map(type, values)) == _ONLY_INTS and low <= min(values) and max(values) <= high


def _strings_within(values: Iterable[Any], low: float, high: float) -> bool:
    """Whether every value is a string of at most MAX_STRING characters (bounds unused)."""
    if not values:
        return True
    return set(map(type, values)) == _ONLY_STRINGS and max(map(len, values)) <= MAX_STRING


_ARRAY_CHECKS = {float: _floats_within, int: _ints_within, str: _strings_within}


def _range(kind: type, bounds: Bounds | None) -> tuple[float, float]:
    """Inclusive range of a number, infinities excluded: comparisons then reject NaN too."""
    low, high = (bounds.low, bounds.high) if bounds else (-math.inf, math.inf)
    if kind is int:
        return max(low, INT_MIN), min(high, INT_MAX)
    return max(low, -_FLOAT_MAX), min(high, _FLOAT_MAX)


class _Constants:
    """Names for the values a compiled codec refers to (equal values share one name)."""

    def __init__(self) -> None:
        self.namespace: dict[str, Any] = {}
        self._names: dict[tuple[type, Any], str] = {}

    def __call__(self, value: Any) -> str:
        try:
            key = (type(value), value)
            hash(key)
        except TypeError:
            key = (type(value), id(value))  # kept alive by the namespace
        name = self._names.get(key)
        if name is None:
            name = self._names[key] = f"_k{len(self._names)}"
            self.namespace[name] = value
        return name


def _fast_check(annotation: Any, constant: _Constants, decoding: bool) -> str | None:
    """A Python expression over ``{x}`` true when the value is valid as it is (so the field's
    converter need not run), or ``None`` when every value must go through the converter.

    Decoded arrays must already be tuples (the decoder asks msgpack for them); on the way out
    lists are fine too.
    """
    annotation, bounds, max_items = _unwrap(annotation)
    origin = get_origin(annotation)
    arguments = get_args(annotation)
    if annotation is float or annotation is int:
        low, high = _range(annotation, bounds)
        kind = annotation.__name__
        return f"type({{x}}) is {kind} and {constant(low)} <= {{x}} <= {constant(high)}"
    if annotation is str:
        return f"type({{x}}) is str and len({{x}}) <= {MAX_STRING}"
    if annotation is bool:
        return "type({x}) is bool"
    if origin is Literal:
        return f"type({{x}}) is str and {{x}} in {constant(frozenset(arguments))}"
    if origin in (Union, types.UnionType):
        members = [argument for argument in arguments if argument is not type(None)]
        if len(members) != 1 or len(members) == len(arguments):
            return None
        inner = _fast_check(_with(members[0], bounds, max_items), constant, decoding)
        return None if inner is None else f"({{x}} is None or {inner})"
    if origin is tuple or origin is list:
        sequence = origin is list or (len(arguments) == 2 and arguments[1] is Ellipsis)
        items = {arguments[0]} if sequence else set(arguments)
        within = _items_within(items.pop(), bounds, constant) if len(items) == 1 else None
        if within is None:
            return None
        size = f"len({{x}}) <= {max_items}" if sequence else f"len({{x}}) == {len(arguments)}"
        arrays = "type({x}) is tuple" if decoding else "type({x}) in (tuple, list)"
        return f"{arrays} and {size} and {within.format(x='{x}')}"
    if origin is dict:
        within = _items_within(arguments[1], bounds, constant)
        if within is None:
            return None
        return (
            f"type({{x}}) is dict and len({{x}}) <= {max_items} "
            f"and _strings_within({{x}}, 0, 0) and {within.format(x='{x}.values()')}"
        )
    return None


def _items_within(item: Any, bounds: Bounds | None, constant: _Constants) -> str | None:
    """The check of every item of an array of numbers or strings, over ``{x}``."""
    item, item_bounds, _ = _unwrap(item)
    if item not in _ARRAY_CHECKS:
        return None
    low, high = _range(item, item_bounds or bounds) if item is not str else (0, 0)
    return f"{constant(_ARRAY_CHECKS[item])}({{x}}, {constant(low)}, {constant(high)})"


# --- compiled codecs ------------------------------------------------------------------------


@dataclass(frozen=True)
class _Schema:
    """A message type's codec, compiled once.

    Attributes:
        fields: (name, converter, needs conversion to plain data) per field, in order.
        required: Fields without a default.
        decode: ``decode(data, prefix, versioned)``: checks a decoded map (with its version
            field if ``versioned``) and builds the message; raises :class:`_FieldError`.
        encode: ``encode(message, prefix)``: checks a message and returns its fields as plain
            data, with the version; raises :class:`_FieldError`.
        source: The Python source of both, for whoever wonders what they do.
    """

    fields: tuple[tuple[str, Converter, bool], ...]
    required: frozenset[str]
    decode: Callable[[dict[Any, Any], str, bool], Any]
    encode: Callable[[Any, str], dict[str, Any]]
    source: str


def _setter(cls: type, name: str) -> Callable[[Any, Any], None]:
    """Sets a field of a new instance, bypassing the frozen ``__setattr__``."""
    slot = cls.__dict__.get(name)
    if type(slot).__name__ == "member_descriptor":
        return slot.__set__
    return lambda message, value: object.__setattr__(message, name, value)


def _compile(cls: type[Message]) -> _Schema:
    hints = typing.get_type_hints(cls, include_extras=True)
    declared = fields(cls)  # type: ignore[arg-type]
    constant = _Constants()
    converters = {field.name: _converter(hints[field.name]) for field in declared}
    nested = {field.name: not _is_scalar(hints[field.name]) for field in declared}
    required = frozenset(
        field.name
        for field in declared
        if field.default is field.default_factory  # both MISSING: no default
    )
    invariant = cls.invariant is not Message.invariant
    check_invariant = [
        "    problem = message.invariant()",
        "    if problem is not None:",
        "        raise _FieldError(prefix + problem[0], problem[1])",
    ]
    slow = constant(functools.partial(_decode_slowly, cls))
    fetch = "; ".join(f"value{index} = data[{name!r}]" for index, name in enumerate(converters))
    decode = [
        "def decode(data, prefix, versioned):",
        f"    if len(data) != {len(converters)} + versioned:",
        f"        return {slow}(data, prefix, versioned)",
        "    try:",  # the size is right: every field present means no other key
        f"        {fetch}",
        f"        if versioned and data[{VERSION_FIELD!r}] != {SCHEMA_VERSION}:",
        f"            return {slow}(data, prefix, versioned)",
        "    except KeyError:",
        f"        return {slow}(data, prefix, versioned)",
        f"    message = _new({constant(cls)})",
    ]
    encode = ["def encode(message, prefix):"]
    for index, (name, convert) in enumerate(converters.items()):
        variable = f"value{index}"
        convert_slowly = f"{constant(convert)}({variable}, prefix + {name!r})"
        encode.append(f"    {variable} = message.{name}")
        for lines, decoding in ((decode, True), (encode, False)):
            fast = _fast_check(hints[name], constant, decoding)
            if nested[name] and not decoding and fast is None:
                lines.append(f"    {variable} = _plain({convert_slowly})")
            elif fast is None:
                lines.append(f"    {variable} = {convert_slowly}")
            else:
                lines.append(f"    if not ({fast.format(x=variable)}):")
                lines.append(f"        {variable} = {convert_slowly}")
                if nested[name] and not decoding:
                    lines.append(f"        {variable} = _plain({variable})")
        decode.append(f"    {constant(_setter(cls, name))}(message, {variable})")
    if invariant:
        decode += check_invariant
        encode += check_invariant
    decode.append("    return message")
    items = [f"{name!r}: value{index}" for index, name in enumerate(converters)]
    items.append(f"{VERSION_FIELD!r}: {SCHEMA_VERSION}")
    encode.append(f"    return {{{', '.join(items)}}}")
    source = "\n".join(decode) + "\n\n\n" + "\n".join(encode) + "\n"
    namespace = constant.namespace | {
        "_new": object.__new__,
        "_plain": _plain,
        "_FieldError": _FieldError,
        "_strings_within": _strings_within,
    }
    exec(compile(source, f"<codec of {cls.__qualname__}>", "exec"), namespace)
    return _Schema(
        fields=tuple((name, converters[name], nested[name]) for name in converters),
        required=required,
        decode=namespace["decode"],
        encode=namespace["encode"],
        source=source,
    )


def _decode_slowly(
    cls: type[Message], data: dict[Any, Any], prefix: str, versioned: bool
) -> Message:
    """Decodes a map the compiled codec does not take as it is: a wrong version, fields left
    to their defaults, unknown ones."""
    if versioned:
        version = data.pop(VERSION_FIELD, None)
        if version != SCHEMA_VERSION:
            raise _FieldError(
                prefix + VERSION_FIELD, f"schema version {version!r} is not {SCHEMA_VERSION}"
            )
    return _decode_partial(cls, data, prefix)


def _decode_partial(cls: type[Message], data: dict[Any, Any], prefix: str) -> Message:
    """Decodes a map that lacks fields with defaults, or has unknown ones."""
    converters = {name: convert for name, convert, _ in cls._schema().fields}
    values: dict[str, Any] = {}
    for key, raw in data.items():
        converter = converters.get(key) if type(key) is str else None
        if converter is None:
            raise _FieldError(prefix + str(key), "unknown field")
        values[key] = converter(raw, prefix + key)
    missing = cls._schema().required - values.keys()
    if missing:
        raise _FieldError(prefix + sorted(missing)[0], "missing")
    message = cls(**values)
    problem = message.invariant()
    if problem is not None:
        raise _FieldError(prefix + problem[0], problem[1])
    return message


class _Factory:
    """Stands for a default built by a factory in a compiled constructor's signature."""

    def __repr__(self) -> str:
        return "<factory>"


def _compile_init(cls: type) -> Callable[..., None]:
    """A constructor equivalent to the frozen dataclass's, that sets the slots directly."""
    constant = _Constants()
    parameters, body = ["self"], []
    for field in fields(cls):
        name, setter = field.name, constant(_setter(cls, field.name))
        if field.default is not MISSING:
            parameters.append(f"{name}={constant(field.default)}")
            body.append(f"    {setter}(self, {name})")
        elif field.default_factory is not MISSING:
            factory, marker = constant(field.default_factory), constant(_Factory())
            parameters.append(f"{name}={marker}")
            body.append(f"    {setter}(self, {factory}() if {name} is {marker} else {name})")
        else:
            parameters.append(name)
            body.append(f"    {setter}(self, {name})")
    source = f"def __init__({', '.join(parameters)}):\n" + "\n".join(body or ["    pass"]) + "\n"
    namespace = constant.namespace
    exec(compile(source, f"<constructor of {cls.__qualname__}>", "exec"), namespace)
    constructor = namespace["__init__"]
    constructor.__qualname__ = f"{cls.__qualname__}.__init__"
    constructor.__doc__ = cls.__init__.__doc__
    return constructor


MessageType = TypeVar("MessageType", bound=type)


@dataclass_transform(frozen_default=True)
def message(cls: MessageType) -> MessageType:
    """Makes a message type of a :class:`Message` subclass: a frozen dataclass with slots, whose
    constructor sets the slots directly (the dataclass one spends most of its time in frozen
    ``object.__setattr__`` calls)."""
    if not issubclass(cls, Message):
        raise TypeError(f"{cls.__name__} must derive from Message")
    built = dataclass(frozen=True, slots=True)(cls)
    built.__init__ = _compile_init(built)  # type: ignore[misc]
    return built


class _Packers(threading.local):
    """One reusable msgpack packer per thread (a packer is not thread-safe)."""

    def __init__(self) -> None:
        self.packer = msgpack.Packer(use_bin_type=True)


_packers = _Packers()


class Message:
    """Base of every message type: subclasses are frozen dataclasses.

    Sequences are held as tuples, so messages are immutable and hashable where their fields
    are.
    """

    @classmethod
    def _schema(cls) -> _Schema:
        schema = cls.__dict__.get("_compiled")
        if schema is None:
            schema = _compile(cls)
            setattr(cls, "_compiled", schema)  # noqa: B010 (slotted dataclasses forbid dot-set)
        return schema

    @classmethod
    def _from_map(cls, data: dict[Any, Any], prefix: str = "", versioned: bool = True) -> Self:
        schema = cls.__dict__.get("_compiled") or cls._schema()
        return schema.decode(data, prefix, versioned)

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
            data = msgpack.unpackb(payload, raw=False, strict_map_key=False, use_list=False)
        except Exception as error:  # msgpack raises several unrelated types
            raise MessageError(
                cls.__name__, "", f"not msgpack ({type(error).__name__}: {error})"
            ) from None
        if type(data) is not dict:
            raise MessageError(cls.__name__, "", f"expected a map, got {_describe(data)}")
        try:
            return (cls.__dict__.get("_compiled") or cls._schema()).decode(data, "", True)
        except _FieldError as error:
            raise MessageError(cls.__name__, error.path, error.reason) from None

    def invariant(self) -> tuple[str, str] | None:
        """A constraint across fields that does not hold, as (field, reason); ``None`` if all hold.

        Message types with such constraints (arrays of equal length, ordered stamps) override it.
        """
        return None

    def to_dict(self) -> dict[str, Any]:
        """The message as plain maps, lists and scalars (no version field)."""
        return {
            name: _plain(getattr(self, name)) if nested else getattr(self, name)
            for name, _, nested in self._schema().fields
        }

    def validate(self) -> None:
        """Checks every field against the schema; raises :class:`MessageError`."""
        self._checked()

    def encode(self) -> bytes:
        """Validates the message and packs it as msgpack; raises :class:`MessageError`."""
        return _packers.packer.pack(self._checked())

    def _checked(self) -> dict[str, Any]:
        """The message as plain data with its version, every field checked."""
        schema = type(self).__dict__.get("_compiled") or self._schema()
        try:
            return schema.encode(self, "")
        except _FieldError as error:
            raise MessageError(type(self).__name__, error.path, error.reason) from None
