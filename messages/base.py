"""Typed messages: dataclasses whose fields are checked against their annotations.

A message class is a dataclass deriving from :class:`Message` with a ``SCHEMA`` name and a
``VERSION``. Supported field annotations:

- ``bool``, ``int``, ``float`` (an ``int`` is accepted and widened), ``str``
- ``list[T]`` and ``dict[str, T]`` of the above
- ``X | None`` (``Optional``) of any of these
- a nested :class:`Struct` (a dataclass deriving from :class:`Struct`)
- ``numpy.ndarray`` with ``array_field(dtype, ndim)`` metadata: sent as a raw frame

Field checks are done once, in :func:`from_fields`, which names the offending field.
"""

from __future__ import annotations

import dataclasses
import time
import types
import typing
from collections.abc import Callable
from typing import Any, ClassVar, TypeVar, Union, get_args, get_origin

import numpy as np


class MessageError(ValueError):
    """A message that cannot be decoded or does not match its schema.

    ``topic`` and ``field`` name what was wrong (either may be empty when unknown).
    """

    def __init__(self, reason: str, *, topic: str = "", field: str = ""):
        self.reason = reason
        self.topic = topic
        self.field = field
        where = []
        if topic:
            where.append(f"topic {topic!r}")
        if field:
            where.append(f"field {field!r}")
        super().__init__(f"{', '.join(where)}: {reason}" if where else reason)


class SchemaVersionError(MessageError):
    """The sender speaks a schema version this build does not know."""


class TruncatedMessageError(MessageError):
    """A multipart message lacks frames its header announced, or a frame is too short."""


class FieldTypeError(MessageError):
    """A field is missing, unknown or of the wrong type."""


@dataclasses.dataclass(frozen=True)
class ArraySpec:
    """What a numpy field must be: a dtype (``None`` for any) and a number of dimensions."""

    dtype: str | None
    ndim: int | None = None
    shape_hint: str = ""


def array_field(dtype: str | None, ndim: int | None = None, shape: str = "", **kw: Any) -> Any:
    """Declare a numpy array field; ``shape`` is documentation, e.g. ``"H×W×3"``."""
    return dataclasses.field(metadata={"array": ArraySpec(dtype, ndim, shape)}, **kw)


S = TypeVar("S", bound="Struct")


class Struct:
    """A dataclass nested inside a message (no header of its own)."""

    @classmethod
    def from_fields(cls: type[S], data: Any, *, topic: str = "", path: str = "",
                    ctx: DecodeContext | None = None) -> S:
        """Build from plain data, checking every field (raises :class:`FieldTypeError`)."""
        return _build(cls, data, ctx or DecodeContext(topic), path)

    def validate(self, topic: str = "") -> None:
        """Check every field against its annotation (raises :class:`FieldTypeError`)."""
        ctx = DecodeContext(topic)
        for f in plan(type(self)):
            value = getattr(self, f.name)
            f.check(value, ctx, f.name)
            if isinstance(value, Struct):
                value.validate(topic)


@dataclasses.dataclass
class Header(Struct):
    """Carried by every message.

    stamp: seconds since the Unix epoch at which the data was valid (0 = fill in on publish).
    seq: per-topic sequence number, set by the publisher.
    frame_id: the REP 103 frame the geometry is expressed in (e.g. ``"world"``).
    version: schema version of the message type, checked on decode.
    """

    stamp: float = 0.0
    seq: int = 0
    frame_id: str = "world"
    version: int = 1


class Message(Struct):
    """Base of every message type: a dataclass with a ``header`` field first."""

    SCHEMA: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1
    OLDER_VERSIONS: ClassVar[tuple[int, ...]] = ()
    """Earlier schema versions still decoded: their fields are a subset of this version's,
    and the fields added since take their defaults."""
    UNITS: ClassVar[dict[str, str]] = {}
    """The unit of each field that has one (``"rad"``, ``"m"``, ...), shown beside its value
    by ``cambio topic echo``; a dict or list field's unit is its entries'."""
    header: Header

    def content_error(self) -> str | None:
        """Why the fields, each of the right type, do not fit together (an image whose size
        is not its camera's...); None when they do. Checked on encode and decode."""
        return None

    def stamped(self, seq: int) -> None:
        """Fill in the header fields a publisher owns."""
        self.header.seq = seq
        self.header.version = self.VERSION
        if not self.header.stamp:
            self.header.stamp = time.time()


M = TypeVar("M", bound=Message)
_REGISTRY: dict[str, type[Message]] = {}


def register(cls: type[M]) -> type[M]:
    """Class decorator: make a message type known to decoders by its ``SCHEMA`` name."""
    if not cls.SCHEMA:
        raise TypeError(f"{cls.__name__} has no SCHEMA")
    if cls.SCHEMA in _REGISTRY and _REGISTRY[cls.SCHEMA] is not cls:
        raise TypeError(f"schema {cls.SCHEMA!r} registered twice")
    _REGISTRY[cls.SCHEMA] = cls
    return cls


def message_type(schema: str) -> type[Message]:
    """The message class registered under ``schema`` (raises :class:`MessageError`)."""
    try:
        return _REGISTRY[schema]
    except KeyError:
        raise MessageError(f"unknown message type {schema!r}") from None


def message_types() -> dict[str, type[Message]]:
    return dict(_REGISTRY)


Checker = Callable[[Any, "DecodeContext", str], Any]
"""Checks (and normalises) one value; ``path`` names it in errors."""


@dataclasses.dataclass
class DecodeContext:
    """Where a value comes from: the topic (for errors) and, when decoding, a resolver that
    turns an array reference of the wire format into the array."""

    topic: str = ""
    resolve_array: Callable[[dict, str, ArraySpec | None], np.ndarray] | None = None


@dataclasses.dataclass(frozen=True)
class _FieldPlan:
    name: str
    check: Checker
    required: bool
    kind: str  # how to pack it: "plain", "array", "struct" or "deep"


_PLANS: dict[type, tuple[_FieldPlan, ...]] = {}


def plan(cls: type) -> tuple[_FieldPlan, ...]:
    """The compiled checkers of a Struct class's fields (built once per class)."""
    cached = _PLANS.get(cls)
    if cached is None:
        hints = typing.get_type_hints(cls)
        cached = tuple(
            _FieldPlan(f.name, _compile(hints[f.name], f.metadata.get("array")),
                       f.default is dataclasses.MISSING
                       and f.default_factory is dataclasses.MISSING,
                       _pack_kind(hints[f.name]))
            for f in dataclasses.fields(cls))
        _PLANS[cls] = cached
    return cached


def _pack_kind(hint: Any) -> str:
    inner = _optional_inner(hint)
    if inner is np.ndarray:
        return "array"
    if isinstance(inner, type) and issubclass(inner, Struct):
        return "struct"
    args = get_args(inner)
    if any(a is np.ndarray or (isinstance(a, type) and issubclass(a, Struct)) for a in args):
        return "deep"
    return "plain"


def _optional_inner(hint: Any) -> Any:
    if get_origin(hint) in (Union, types.UnionType):
        inner = [a for a in get_args(hint) if a is not type(None)]
        if len(inner) != 1:
            raise TypeError(f"unsupported union {hint}")
        return inner[0]
    return hint


_MISSING = object()


def _build(cls: type, data: Any, ctx: DecodeContext, path: str) -> Any:
    """An instance of ``cls`` from its fields' plain data. A scalar of a type its check
    returns unchanged is taken as it is; any other value goes through its field's check.
    Whatever is wrong (not a mapping, a field missing or unknown) is found by
    :func:`_build_checked`, which names it."""
    builder = _BUILDERS.get(cls)
    if builder is None:
        builder = _BUILDERS[cls] = _builder(cls)
    fields, required = builder
    if type(data) is not dict:
        return _build_checked(cls, data, ctx, path)
    kwargs = {}
    get = data.get
    for name, check, as_is in fields:
        v = get(name, _MISSING)
        if v is _MISSING:
            continue
        kwargs[name] = v if type(v) in as_is else check(v, ctx, f"{path}.{name}" if path else name)
    if len(kwargs) != len(data) or not required <= kwargs.keys():
        return _build_checked(cls, data, ctx, path)
    return cls(**kwargs)


_Builder = tuple[tuple[tuple[str, "Checker", frozenset[type]], ...], frozenset[str]]
_BUILDERS: dict[type, _Builder] = {}


def _builder(cls: type) -> _Builder:
    """Per field: its name, its check and the types taken as they are; the required names."""
    fields = plan(cls)
    return (tuple((f.name, f.check, _AS_IS.get(f.check, frozenset())) for f in fields),
            frozenset(f.name for f in fields if f.required))


def _build_checked(cls: type, data: Any, ctx: DecodeContext, path: str) -> Any:
    if not isinstance(data, dict):
        raise FieldTypeError(f"expected a mapping for {cls.__name__}, got {type(data).__name__}",
                             topic=ctx.topic, field=path or cls.__name__)
    fields = plan(cls)
    kwargs = {}
    for f in fields:
        if f.name in data:
            kwargs[f.name] = f.check(data[f.name], ctx, _join(path, f.name))
        elif f.required:
            raise FieldTypeError("missing field", topic=ctx.topic, field=_join(path, f.name))
    if len(kwargs) != len(data):
        name = sorted(set(data) - {f.name for f in fields})[0]
        raise FieldTypeError(f"unknown field in {cls.__name__}", topic=ctx.topic,
                             field=_join(path, str(name)))
    return cls(**kwargs)


def _join(path: str, name: str | int) -> str:
    if isinstance(name, int):
        return f"{path}[{name}]"
    return f"{path}.{name}" if path else name


def _compile(hint: Any, spec: ArraySpec | None = None) -> Checker:
    origin = get_origin(hint)
    if origin in (Union, types.UnionType):
        inner = _compile(_optional_inner(hint), spec)

        def check_optional(v: Any, ctx: DecodeContext, path: str) -> Any:
            return None if v is None else inner(v, ctx, path)
        _AS_IS[check_optional] = _AS_IS.get(inner, frozenset()) | {type(None)}
        return check_optional
    if hint is np.ndarray:
        return _array_checker(spec)
    if origin is list:
        item = _compile(get_args(hint)[0])
        items_as_is = _AS_IS.get(item)

        def check_list(v: Any, ctx: DecodeContext, path: str) -> list:
            if not isinstance(v, list | tuple):
                raise _wrong("a list", v, ctx.topic, path)
            if items_as_is is not None and items_as_is.issuperset(map(type, v)):
                return list(v)  # what the item checks would return, without their paths
            return [item(x, ctx, f"{path}[{i}]") for i, x in enumerate(v)]
        return check_list
    if origin is dict:
        item = _compile(get_args(hint)[1])
        values_as_is = _AS_IS.get(item)

        def check_dict(v: Any, ctx: DecodeContext, path: str) -> dict:
            if not isinstance(v, dict):
                raise _wrong("a mapping", v, ctx.topic, path)
            if (values_as_is is not None and _STR_ONLY.issuperset(map(type, v))
                    and values_as_is.issuperset(map(type, v.values()))):
                return dict(v)
            if not all(isinstance(k, str) for k in v):
                raise _wrong("string keys", next(k for k in v if not isinstance(k, str)),
                             ctx.topic, path)
            return {k: item(x, ctx, f"{path}.{k}") for k, x in v.items()}
        return check_dict
    if isinstance(hint, type) and issubclass(hint, Struct):
        def check_struct(v: Any, ctx: DecodeContext, path: str) -> Any:
            return v if isinstance(v, hint) else _build(hint, v, ctx, path)
        return check_struct
    if hint in _SCALARS:
        return _SCALARS[hint]
    if hint is Any:
        return lambda v, ctx, path: v
    raise TypeError(f"unsupported field annotation {hint!r}")


def _scalar(name: str, accept: tuple[type, ...], convert: Callable[[Any], Any]) -> Checker:
    def check(v: Any, ctx: DecodeContext, path: str) -> Any:
        if type(v) in accept:
            return v
        if isinstance(v, bool) or not isinstance(v, accept):
            raise _wrong(name, v, ctx.topic, path)
        return convert(v)
    return check


_INT_RANGE = (-(2**63), 2**64 - 1)  # what msgpack can carry


def _check_int(v: Any, ctx: DecodeContext, path: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int | np.integer):
        raise _wrong("an int", v, ctx.topic, path)
    if not _INT_RANGE[0] <= v <= _INT_RANGE[1]:
        raise FieldTypeError(f"integer {v} does not fit in 64 bits", topic=ctx.topic, field=path)
    return int(v)


_SCALAR_KINDS: dict[Any, tuple[str, tuple[type, ...], Callable[[Any], Any]]] = {
    bool: ("a bool", (bool, np.bool_), bool),
    float: ("a number", (float, int, np.integer, np.floating), float),
    str: ("a string", (str,), str),
}
_SCALARS: dict[Any, Checker] = {
    int: _check_int, **{hint: _scalar(*kind) for hint, kind in _SCALAR_KINDS.items()}}
_AS_IS: dict[Checker, frozenset[type]] = {
    _SCALARS[hint]: frozenset(kind[1]) for hint, kind in _SCALAR_KINDS.items()}
"""Each checker that returns a value of these exact types unchanged (the scalars', and the
optional scalars' with None): a field, list item or dict value of such a type is taken as it
is (long lists of floats, such as a pose, are common)."""
_STR_ONLY = frozenset({str})


def _array_checker(spec: ArraySpec | None) -> Checker:
    dtype = np.dtype(spec.dtype) if spec is not None and spec.dtype is not None else None
    ndim = spec.ndim if spec is not None else None
    hint = spec.shape_hint if spec is not None else ""

    def check_array(v: Any, ctx: DecodeContext, path: str) -> np.ndarray:
        if isinstance(v, dict) and ctx.resolve_array is not None:
            v = ctx.resolve_array(v, path, spec)
        if not isinstance(v, np.ndarray):
            raise _wrong("a numpy array", v, ctx.topic, path)
        if dtype is not None and v.dtype != dtype:
            raise FieldTypeError(f"expected dtype {dtype}, got {v.dtype}", topic=ctx.topic,
                                 field=path)
        if ndim is not None and v.ndim != ndim:
            raise FieldTypeError(f"expected {ndim} dimensions ({hint}), got shape "
                                 f"{v.shape}", topic=ctx.topic, field=path)
        return v
    return check_array


def _wrong(expected: str, value: Any, topic: str, path: str) -> FieldTypeError:
    return FieldTypeError(f"expected {expected}, got {type(value).__name__}", topic=topic, field=path)
