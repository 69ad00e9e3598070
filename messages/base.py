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
import math
import time
import types
import typing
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


class Struct:
    """A dataclass nested inside a message (no header of its own)."""

    def to_fields(self) -> dict[str, Any]:
        return {f.name: _to_wire(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_fields(cls, data: Any, *, topic: str = "", path: str = "") -> Struct:
        return _build(cls, data, topic=topic, path=path)

    def validate(self, topic: str = "") -> None:
        """Check every field against its annotation (raises :class:`FieldTypeError`)."""
        hints = _hints(type(self))
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            _check(hints[f.name], value, f.metadata.get("array"), topic=topic, path=f.name)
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
    header: Header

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


def _to_wire(value: Any) -> Any:
    if isinstance(value, Struct):
        return value.to_fields()
    if isinstance(value, list | tuple):
        return [_to_wire(v) for v in value]
    if isinstance(value, dict):
        return {k: _to_wire(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        return value.item()
    return value


_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _build(cls: type, data: Any, *, topic: str, path: str) -> Any:
    if not isinstance(data, dict):
        raise FieldTypeError(f"expected a mapping for {cls.__name__}, got {type(data).__name__}",
                             topic=topic, field=path or cls.__name__)
    hints = _hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(known)
    if unknown:
        name = sorted(unknown)[0]
        raise FieldTypeError(f"unknown field in {cls.__name__}", topic=topic, field=_join(path, name))
    kwargs = {}
    for name, f in known.items():
        fpath = _join(path, name)
        if name not in data:
            if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
                continue
            raise FieldTypeError("missing field", topic=topic, field=fpath)
        spec = f.metadata.get("array")
        kwargs[name] = _check(hints[name], data[name], spec, topic=topic, path=fpath)
    return cls(**kwargs)


def _join(path: str, name: str | int) -> str:
    if isinstance(name, int):
        return f"{path}[{name}]"
    return f"{path}.{name}" if path else name


def _check(hint: Any, value: Any, spec: ArraySpec | None, *, topic: str, path: str) -> Any:
    origin = get_origin(hint)
    if origin in (Union, types.UnionType):
        args = get_args(hint)
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        if len(inner) != 1:
            raise TypeError(f"unsupported union {hint} at {path}")
        return _check(inner[0], value, spec, topic=topic, path=path)
    if hint is np.ndarray:
        return _check_array(value, spec, topic=topic, path=path)
    if origin is list:
        (item,) = get_args(hint)
        if not isinstance(value, list | tuple):
            raise _wrong("a list", value, topic, path)
        return [_check(item, v, None, topic=topic, path=_join(path, i)) for i, v in enumerate(value)]
    if origin is dict:
        _, item = get_args(hint)
        if not isinstance(value, dict):
            raise _wrong("a mapping", value, topic, path)
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise _wrong("string keys", k, topic, path)
            out[k] = _check(item, v, None, topic=topic, path=_join(path, k))
        return out
    if isinstance(hint, type) and issubclass(hint, Struct):
        if isinstance(value, hint):
            return value
        return _build(hint, value, topic=topic, path=path)
    if hint is Any:
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise _wrong("a bool", value, topic, path)
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise _wrong("an int", value, topic, path)
        return int(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise _wrong("a number", value, topic, path)
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise _wrong("a string", value, topic, path)
        return value
    raise TypeError(f"unsupported field annotation {hint!r} at {path}")


def _check_array(value: Any, spec: ArraySpec | None, *, topic: str, path: str) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise _wrong("a numpy array", value, topic, path)
    if spec is not None:
        if spec.dtype is not None and value.dtype != np.dtype(spec.dtype):
            raise FieldTypeError(f"expected dtype {spec.dtype}, got {value.dtype}", topic=topic, field=path)
        if spec.ndim is not None and value.ndim != spec.ndim:
            raise FieldTypeError(f"expected {spec.ndim} dimensions ({spec.shape_hint}), got shape "
                                 f"{value.shape}", topic=topic, field=path)
    return value


def _wrong(expected: str, value: Any, topic: str, path: str) -> FieldTypeError:
    return FieldTypeError(f"expected {expected}, got {type(value).__name__}", topic=topic, field=path)


def finite(values: Any) -> bool:
    """True when every number in ``values`` (scalar or sequence) is finite."""
    if isinstance(values, int | float):
        return math.isfinite(values)
    return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))
